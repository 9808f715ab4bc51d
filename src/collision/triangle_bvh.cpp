#include "hyplan/collision/triangle_bvh.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numeric>
#include <utility>

#include "hyplan/core/check.hpp"

namespace hyplan {

namespace {

// a better candidate: strictly nearer, or as near with a smaller index (layout-independent ties)
inline bool better(double d2, int t, double best_d2, int best_t) {
  return best_t < 0 || d2 < best_d2 || (d2 == best_d2 && t < best_t);
}

template <typename Positions>
inline ClosestPoint triangle_query(const Positions& V, const MatX3i& F, int t, const Vec3& p) {
  return closest_point_on_triangle(p, V.row(F(t, 0)).transpose(), V.row(F(t, 1)).transpose(),
                                   V.row(F(t, 2)).transpose());
}

// traversal stack: median splits keep the depth ≤ log2(#F) + 1
constexpr int kStackSize = 96;

// A lower bound of the squared distance that any triangle inside the box [lo, hi] can be *computed*
// to have: the box distance less a margin for the rounding of the closest-point arithmetic (its
// point can land a few ulps outside the box). The traversals prune and order by it, so that they
// agree exactly with a brute-force scan (the same triangles, the same order) even at
// rounding-level ties.
// p_abs = max |p_i|, box_abs = max over the box's corners of |x_i| (kept per node by refit).
inline double box_bound(const Vec3& p, double p_abs, const Vec3& lo, const Vec3& hi, double box_abs) {
  const double d2 = point_box_squared_distance(p, lo, hi);
  if (d2 == 0.0) return 0.0;
  const double scale = p_abs + box_abs;
  const double d = std::sqrt(d2) - 64.0 * std::numeric_limits<double>::epsilon() * scale;
  return d > 0.0 ? d * d : 0.0;
}

}  // namespace

void TriangleBvh::build(ConstRef<MatX3> V, const MatX3i& F, int leaf_size) {
  HYPLAN_THROW_UNLESS(leaf_size >= 1,
                      "TriangleBvh::build: leaf_size: expected ≥ 1, got " << leaf_size);
  HYPLAN_THROW_UNLESS(F.rows() > 0, "TriangleBvh::build: expected at least one face");
  TriangleMesh check{V, F};
  validate_triangle_mesh(check, "TriangleBvh::build");
  V_ = V;
  F_ = F;
  const int nf = static_cast<int>(F.rows());
  MatX3 centroids(nf, 3);
  for (int t = 0; t < nf; ++t)
    centroids.row(t) = (V.row(F(t, 0)) + V.row(F(t, 1)) + V.row(F(t, 2))) / 3.0;
  order_.resize(static_cast<size_t>(nf));
  std::iota(order_.begin(), order_.end(), 0);
  nodes_.clear();
  nodes_.reserve(static_cast<size_t>(2 * (nf / leaf_size + 1)));
  build_node(0, nf, centroids, leaf_size);
  refit(V);
}

int TriangleBvh::build_node(int first, int count, const MatX3& centroids, int leaf_size) {
  const int id = static_cast<int>(nodes_.size());
  nodes_.emplace_back();
  nodes_[size_t(id)].first = first;
  nodes_[size_t(id)].count = count;
  if (count <= leaf_size) return id;

  // split at the median centroid along the widest centroid extent
  Vec3 lo = Vec3::Constant(std::numeric_limits<double>::infinity()), hi = -lo;
  for (int i = first; i < first + count; ++i) {
    const Vec3 c = centroids.row(order_[size_t(i)]).transpose();
    lo = lo.cwiseMin(c);
    hi = hi.cwiseMax(c);
  }
  int axis = 0;
  (hi - lo).maxCoeff(&axis);
  const int half = count / 2;
  auto b = order_.begin() + first;
  std::nth_element(b, b + half, b + count, [&](int x, int y) {
    const double cx = centroids(x, axis), cy = centroids(y, axis);
    return cx < cy || (cx == cy && x < y);
  });
  const int left = build_node(first, half, centroids, leaf_size);
  const int right = build_node(first + half, count - half, centroids, leaf_size);
  nodes_[size_t(id)].left = left;
  nodes_[size_t(id)].right = right;
  return id;
}

void TriangleBvh::leaf_box(Node& n) const {
  n.lo = Vec3::Constant(std::numeric_limits<double>::infinity());
  n.hi = -n.lo;
  // the normal ball: centre the mean normal, radius the farthest normal (∞ with a zero normal)
  Vec3 c = Vec3::Zero();
  bool collapsed = false;
  for (int i = n.first; i < n.first + n.count; ++i) {
    const Vec3 nt = N_.row(order_[size_t(i)]).transpose();
    collapsed = collapsed || nt.squaredNorm() == 0.0;
    c += nt;
  }
  n.normal_centre = c / n.count;
  n.normal_radius = 0.0;
  for (int i = n.first; i < n.first + n.count; ++i)
    n.normal_radius = std::max(n.normal_radius, (N_.row(order_[size_t(i)]).transpose() - n.normal_centre).norm());
  if (collapsed) n.normal_radius = std::numeric_limits<double>::infinity();
  for (int i = n.first; i < n.first + n.count; ++i) {
    const int t = order_[size_t(i)];
    for (int k = 0; k < 3; ++k) {
      const Vec3 v = V_.row(F_(t, k)).transpose();
      n.lo = n.lo.cwiseMin(v);
      n.hi = n.hi.cwiseMax(v);
    }
  }
  n.abs_max = std::max(n.lo.cwiseAbs().maxCoeff(), n.hi.cwiseAbs().maxCoeff());
}

void TriangleBvh::refit(ConstRef<MatX3> V) {
  HYPLAN_THROW_UNLESS(V.rows() == V_.rows(),
                      "TriangleBvh::refit: expected "
                          << V_.rows() << " vertices (the built topology), got " << V.rows());
  HYPLAN_THROW_UNLESS(V.allFinite(), "TriangleBvh::refit: expected finite vertex positions");
  V_ = V;
  N_.resize(F_.rows(), 3);
  for (Eigen::Index t = 0; t < F_.rows(); ++t) {
    const Vec3 a = V_.row(F_(t, 0)).transpose();
    const Vec3 n = (V_.row(F_(t, 1)).transpose() - a).cross(V_.row(F_(t, 2)).transpose() - a);
    const double len = n.norm();
    const Vec3 u = len > 0.0 ? Vec3(n / len) : Vec3::Zero();
    N_.row(t) = u.transpose();
  }
  // children have larger indices than their parent: a reverse sweep is bottom-up
  for (int i = static_cast<int>(nodes_.size()) - 1; i >= 0; --i) {
    Node& n = nodes_[size_t(i)];
    if (n.left < 0) {
      leaf_box(n);
    } else {
      const Node& l = nodes_[size_t(n.left)];
      const Node& r = nodes_[size_t(n.right)];
      n.lo = l.lo.cwiseMin(r.lo);
      n.hi = l.hi.cwiseMax(r.hi);
      n.abs_max = std::max(l.abs_max, r.abs_max);
      n.normal_centre = 0.5 * (l.normal_centre + r.normal_centre);
      n.normal_radius = std::max((l.normal_centre - n.normal_centre).norm() + l.normal_radius,
                                 (r.normal_centre - n.normal_centre).norm() + r.normal_radius);
    }
  }
}

bool TriangleBvh::closest(const Vec3& p, double max_distance, TriangleHit& hit,
                          BvhQueryStats* stats) const {
  const double p_abs = p.cwiseAbs().maxCoeff();
  if (nodes_.empty() || !(max_distance >= 0.0)) return false;
  double best_d2 = max_distance * max_distance;
  int best_t = -1;
  ClosestPoint best_cp;
  // (node, its box distance computed when pushed)
  std::array<std::pair<int, double>, kStackSize> stack;
  int top = 0;
  stack[size_t(top++)] = {0, box_bound(p, p_abs, nodes_[0].lo, nodes_[0].hi, nodes_[0].abs_max)};
  while (top > 0) {
    const auto [id, box_d2] = stack[size_t(--top)];
    // strict test keeps boxes that may hold an equally near triangle of smaller index
    if (box_d2 > best_d2) continue;
    const Node& n = nodes_[size_t(id)];
    if (stats) ++stats->nodes_visited;
    if (n.left < 0) {
      for (int i = n.first; i < n.first + n.count; ++i) {
        const int t = order_[size_t(i)];
        const ClosestPoint cp = triangle_query(V_, F_, t, p);
        if (stats) ++stats->triangles_tested;
        if (cp.squared_distance <= best_d2 && better(cp.squared_distance, t, best_d2, best_t)) {
          best_d2 = cp.squared_distance;
          best_t = t;
          best_cp = cp;
        }
      }
      continue;
    }
    // visit the nearer child first (pushed last)
    const Node& l = nodes_[size_t(n.left)];
    const Node& r = nodes_[size_t(n.right)];
    const double dl = box_bound(p, p_abs, l.lo, l.hi, l.abs_max);
    const double dr = box_bound(p, p_abs, r.lo, r.hi, r.abs_max);
    HYPLAN_DEMAND(top + 2 <= kStackSize);
    if (dl <= dr) {
      stack[size_t(top++)] = {n.right, dr};
      stack[size_t(top++)] = {n.left, dl};
    } else {
      stack[size_t(top++)] = {n.left, dl};
      stack[size_t(top++)] = {n.right, dr};
    }
  }
  if (best_t < 0) return false;
  hit.triangle = best_t;
  hit.squared_distance = best_d2;
  hit.point = best_cp.point;
  hit.bary = best_cp.bary;
  hit.region = best_cp.region;
  return true;
}

void TriangleBvh::within(const Vec3& p, double max_distance, std::vector<TriangleHit>& out) const {
  const double p_abs = p.cwiseAbs().maxCoeff();
  out.clear();
  if (nodes_.empty() || !(max_distance >= 0.0)) return;
  const double r2 = max_distance * max_distance;
  std::array<int, kStackSize> stack;
  int top = 0;
  stack[size_t(top++)] = 0;
  while (top > 0) {
    const Node& n = nodes_[size_t(stack[size_t(--top)])];
    if (box_bound(p, p_abs, n.lo, n.hi, n.abs_max) > r2) continue;
    if (n.left < 0) {
      for (int i = n.first; i < n.first + n.count; ++i) {
        const int t = order_[size_t(i)];
        const ClosestPoint cp = triangle_query(V_, F_, t, p);
        if (cp.squared_distance <= r2)
          out.push_back({t, cp.squared_distance, cp.point, cp.bary, cp.region});
      }
      continue;
    }
    HYPLAN_DEMAND(top + 2 <= kStackSize);
    stack[size_t(top++)] = n.left;
    stack[size_t(top++)] = n.right;
  }
  std::sort(out.begin(), out.end(), TriangleHit::nearer);
}

namespace {
// Min-heap order of the best-first queue: nearer first; at equal distance nodes before hits (a
// node may still hold an equally near triangle of smaller index), nodes by id, hits by triangle
// index (looked up only on exact ties).
inline bool queue_after(const TriangleBvh::NearestQueue::Entry& a, const TriangleBvh::NearestQueue::Entry& b,
                        const TriangleBvh::NearestQueue& q) {
  if (a.d2 != b.d2) return a.d2 > b.d2;
  const bool ha = a.tag < 0, hb = b.tag < 0;
  if (ha != hb) return ha;
  if (!ha) return a.tag > b.tag;
  return q.hits[size_t(q.order[size_t(-1 - a.tag)])].triangle > q.hits[size_t(q.order[size_t(-1 - b.tag)])].triangle;
}
}  // namespace

// For unit n, m: n·m ≥ cos ⇔ |n − m| ≤ chord = √(2 − 2 cos). Every normal of the node is within
// radius of its centre, so |n − m| ≤ |centre − m| + radius. The margin keeps the test on the safe
// side of the rounding: 1e-9 for the sums, and 4e-15/chord because |n − m|² = 2 − 2n·m holds only
// to the normals' rounding (|n|² − 1 ~ 1e-16; m is accepted with |m|² − 1 ≤ 1e-14), which matters
// for tiny angles.
bool TriangleBvh::excluded(const Node& n, const NearestQueue& queue) const {
  if (queue.exclude.empty() || !(n.normal_radius < 2.0) || !(queue.chord > 0.0)) return false;
  const double room = queue.chord - n.normal_radius - 1e-9 - 4e-15 / queue.chord;
  if (room <= 0.0) return false;
  const Vec3 c = queue.normal_sign * n.normal_centre;
  for (const Vec3& m : queue.exclude)  // the chord test needs |m| = 1: others act per triangle only
    if (std::abs(m.squaredNorm() - 1.0) <= 1e-14 && (c - m).squaredNorm() <= room * room) return true;
  return false;
}

void TriangleBvh::start_nearest(const Vec3& p, double max_distance, NearestQueue& queue) const {
  const double p_abs = p.cwiseAbs().maxCoeff();
  queue.heap.clear();
  queue.hits.clear();
  queue.order.clear();
  queue.run_end.clear();
  queue.passed_over = 0;
  queue.chord = std::sqrt(std::max(0.0, 2.0 - 2.0 * queue.exclude_cos));
  if (nodes_.empty() || !(max_distance >= 0.0)) return;
  const double d2 = box_bound(p, p_abs, nodes_[0].lo, nodes_[0].hi, nodes_[0].abs_max);
  if (d2 <= max_distance * max_distance) queue.heap.push_back({d2, 0});
}

const TriangleHit* TriangleBvh::next_nearest(const Vec3& p, double max_distance, NearestQueue& queue) const {
  const double p_abs = p.cwiseAbs().maxCoeff();
  const double r2 = max_distance * max_distance;
  const auto after = [&queue](const NearestQueue::Entry& a, const NearestQueue::Entry& b) {
    return queue_after(a, b, queue);
  };
  auto push = [&](const NearestQueue::Entry& e) {
    queue.heap.push_back(e);
    std::push_heap(queue.heap.begin(), queue.heap.end(), after);
  };
  while (!queue.heap.empty()) {
    std::pop_heap(queue.heap.begin(), queue.heap.end(), after);
    const NearestQueue::Entry e = queue.heap.back();
    queue.heap.pop_back();
    if (e.tag < 0) {
      // a leaf's hits wait in the heap one at a time, nearest first: the next of its run goes in
      // (`order` holds one place per hit, so places and hits are counted alike)
      const size_t slot = size_t(-1 - e.tag);
      if (slot + 1 < size_t(queue.run_end[slot]))
        push({queue.hits[size_t(queue.order[slot + 1])].squared_distance, e.tag - 1});
      return &queue.hits[size_t(queue.order[slot])];
    }
    const Node& n = nodes_[size_t(e.tag)];
    if (excluded(n, queue)) {
      ++queue.passed_over;
      continue;
    }
    if (n.left < 0) {
      const size_t run = queue.hits.size();
      for (int i = n.first; i < n.first + n.count; ++i) {
        const int t = order_[size_t(i)];
        if (!queue.exclude.empty()) {
          const Vec3 nt = queue.normal_sign * N_.row(t).transpose();
          bool excluded = false;
          for (const Vec3& m : queue.exclude) excluded = excluded || nt.dot(m) >= queue.exclude_cos;
          if (excluded) {
            ++queue.passed_over;
            continue;
          }
        }
        const ClosestPoint cp = triangle_query(V_, F_, t, p);
        if (cp.squared_distance > r2) continue;
        queue.hits.push_back({t, cp.squared_distance, cp.point, cp.bary, cp.region});
      }
      if (queue.hits.size() == run) continue;
      // sorted by index (a hit is 72 bytes: moving the hits themselves was a fifth of the query)
      const int end = static_cast<int>(queue.hits.size());
      for (int k = static_cast<int>(run); k < end; ++k) queue.order.push_back(k);
      std::sort(queue.order.begin() + static_cast<long>(run), queue.order.end(), [&queue](int x, int y) {
        return TriangleHit::nearer(queue.hits[size_t(x)], queue.hits[size_t(y)]);
      });
      queue.run_end.resize(queue.hits.size(), end);
      push({queue.hits[size_t(queue.order[run])].squared_distance, -1 - static_cast<int>(run)});
      continue;
    }
    for (int c : {n.left, n.right}) {
      const Node& ch = nodes_[size_t(c)];
      const double d2 = box_bound(p, p_abs, ch.lo, ch.hi, ch.abs_max);
      if (d2 > r2) continue;
      if (excluded(ch, queue)) {
        ++queue.passed_over;
        continue;
      }
      push({d2, c});
    }
  }
  return nullptr;
}

bool closest_triangle_brute_force(ConstRef<MatX3> V, const MatX3i& F, const Vec3& p,
                                  double max_distance, TriangleHit& hit) {
  double best_d2 = max_distance * max_distance;
  int best_t = -1;
  ClosestPoint best_cp;
  for (int t = 0; t < F.rows(); ++t) {
    const ClosestPoint cp = triangle_query(V, F, t, p);
    if (cp.squared_distance <= best_d2 && better(cp.squared_distance, t, best_d2, best_t)) {
      best_d2 = cp.squared_distance;
      best_t = t;
      best_cp = cp;
    }
  }
  if (best_t < 0) return false;
  hit = {best_t, best_d2, best_cp.point, best_cp.bary, best_cp.region};
  return true;
}

}  // namespace hyplan
