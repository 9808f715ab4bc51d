#include "hyplan/collision/triangle_bvh.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numeric>
#include <utility>

#include "hyplan/core/check.hpp"
#include "hyplan/core/cpu.hpp"

#if defined(__x86_64__) || defined(_M_X64)
#include <immintrin.h>
#endif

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
// closest()'s buffer of leaf distances (larger leaves go in parts of this many)
constexpr int kLeafBuffer = 64;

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
  cpu_avx2_ = cpu_has_avx2_fma();
  simd_ = cpu_avx2_;
  const int nf = static_cast<int>(F.rows());
  MatX3 centroids(nf, 3);
  for (int t = 0; t < nf; ++t)
    centroids.row(t) = (V.row(F(t, 0)) + V.row(F(t, 1)) + V.row(F(t, 2))) / 3.0;
  order_.resize(static_cast<size_t>(nf));
  std::iota(order_.begin(), order_.end(), 0);
  nodes_.clear();
  nodes_.reserve(static_cast<size_t>(2 * (nf / leaf_size + 1)));
  build_node(0, nf, centroids, leaf_size);
  // refit's copy of the triangles in the leaves' order: 13 rows (vertices a, b, c and the unit
  // normal, coordinate by coordinate, then the index), each padded by 4 for the 4-wide kernels
  soa_stride_ = order_.size() + 4;
  soa_.assign(13 * soa_stride_, 0.0);
  place_.resize(order_.size());
  for (size_t i = 0; i < order_.size(); ++i) {
    soa_[12 * soa_stride_ + i] = double(order_[i]);
    place_[size_t(order_[i])] = static_cast<int>(i);
  }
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
  // from refit's copy of the leaf's triangles (places [first, first + count))
  const size_t s = soa_stride_;
  const double* row = soa_.data();
  n.lo = Vec3::Constant(std::numeric_limits<double>::infinity());
  n.hi = -n.lo;
  // the normal ball: centre the mean normal, radius the farthest normal. The exclusion's chord
  // test needs unit normals: a zero normal (collapsed triangle), or one that n / |n| left off unit
  // length (a cross product in the subnormal range; found by review), makes the radius ∞
  Vec3 c = Vec3::Zero();
  bool collapsed = false;
  for (int i = n.first; i < n.first + n.count; ++i) {
    const Vec3 nt(row[9 * s + size_t(i)], row[10 * s + size_t(i)], row[11 * s + size_t(i)]);
    collapsed = collapsed || !(std::abs(nt.squaredNorm() - 1.0) <= 1e-14);
    c += nt;
    for (int k = 0; k < 3; ++k) {
      const Vec3 v(row[size_t(3 * k) * s + size_t(i)], row[size_t(3 * k + 1) * s + size_t(i)],
                   row[size_t(3 * k + 2) * s + size_t(i)]);
      n.lo = n.lo.cwiseMin(v);
      n.hi = n.hi.cwiseMax(v);
    }
  }
  n.normal_centre = c / n.count;
  double r2 = 0.0;  // the largest squared distance (√ is monotone: one root for the radius)
  for (int i = n.first; i < n.first + n.count; ++i) {
    const Vec3 nt(row[9 * s + size_t(i)], row[10 * s + size_t(i)], row[11 * s + size_t(i)]);
    r2 = std::max(r2, (nt - n.normal_centre).squaredNorm());
  }
  n.normal_radius = collapsed ? std::numeric_limits<double>::infinity() : std::sqrt(r2);
  n.abs_max = std::max(n.lo.cwiseAbs().maxCoeff(), n.hi.cwiseAbs().maxCoeff());
}

void TriangleBvh::refit(ConstRef<MatX3> V) {
  HYPLAN_THROW_UNLESS(V.rows() == V_.rows(),
                      "TriangleBvh::refit: expected "
                          << V_.rows() << " vertices (the built topology), got " << V.rows());
  HYPLAN_THROW_UNLESS(V.allFinite(), "TriangleBvh::refit: expected finite vertex positions");
  V_ = V;
  // the triangles and their unit normals in the leaves' order (rows 0–11 of soa_; build() wrote
  // row 12, the indices, and the padding)
  const size_t s = soa_stride_;
  double* row = soa_.data();
  for (size_t i = 0; i < order_.size(); ++i) {
    const int t = order_[i];
    const Vec3 a = V_.row(F_(t, 0)).transpose(), b = V_.row(F_(t, 1)).transpose(), c = V_.row(F_(t, 2)).transpose();
    const Vec3 n = (b - a).cross(c - a);
    const double len = n.norm();
    const Vec3 u = len > 0.0 ? Vec3(n / len) : Vec3::Zero();
    for (int k = 0; k < 3; ++k) {
      row[size_t(k) * s + i] = a[k];
      row[size_t(3 + k) * s + i] = b[k];
      row[size_t(6 + k) * s + i] = c[k];
      row[size_t(9 + k) * s + i] = u[k];
    }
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
      if (stats) stats->triangles_tested += n.count;
      // the leaf's distances by the leaf kernel (closest_point_on_triangle's bits), up to
      // kLeafBuffer places at a time; the winner's point after the traversal
      double dist[kLeafBuffer];
      for (int first = n.first; first < n.first + n.count; first += kLeafBuffer) {
        const int count = std::min(kLeafBuffer, n.first + n.count - first);
        leaf_distances(first, count, p, dist);
        for (int i = first; i < first + count; ++i) {
          const int t = order_[size_t(i)];
          const double d2 = dist[i - first];
          if (d2 <= best_d2 && better(d2, t, best_d2, best_t)) {
            best_d2 = d2;
            best_t = t;
          }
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
  const ClosestPoint cp = triangle_query(V_, F_, best_t, p);
  HYPLAN_DEMAND(cp.squared_distance == best_d2);
  hit.triangle = best_t;
  hit.squared_distance = best_d2;
  hit.point = cp.point;
  hit.bary = cp.bary;
  hit.region = cp.region;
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
namespace {
// Whether every unit normal within `radius` of `centre` (× sign) is within the chord of one of the
// unit vectors m[0, count)
bool ball_excluded(const Vec3& centre, double radius, const Vec3* m, size_t count, double chord, double sign) {
  if (count == 0 || !(radius < 2.0) || !(chord > 0.0)) return false;
  const double room = chord - radius - 1e-9 - 4e-15 / chord;
  if (room <= 0.0) return false;
  const Vec3 c = sign * centre;
  for (size_t k = 0; k < count; ++k)  // the chord test needs |m| = 1: others act per triangle only
    if (std::abs(m[k].squaredNorm() - 1.0) <= 1e-14 && (c - m[k]).squaredNorm() <= room * room) return true;
  return false;
}
}  // namespace

bool TriangleBvh::excluded(const Node& n, const NearestQueue& queue) const {
  return ball_excluded(n.normal_centre, n.normal_radius, queue.exclude.data(), queue.exclude.size(), queue.chord,
                       queue.normal_sign);
}

namespace {
#if defined(__x86_64__) || defined(_M_X64)
#define HYPLAN_AVX2 __attribute__((target("avx2"), always_inline)) inline
HYPLAN_AVX2 __m256d dot3(__m256d x0, __m256d y0, __m256d x1, __m256d y1, __m256d x2, __m256d y2) {
  return _mm256_add_pd(_mm256_add_pd(_mm256_mul_pd(x0, y0), _mm256_mul_pd(x1, y1)), _mm256_mul_pd(x2, y2));
}
HYPLAN_AVX2 __m256d le(__m256d x, __m256d y) { return _mm256_cmp_pd(x, y, _CMP_LE_OQ); }
HYPLAN_AVX2 __m256d ge(__m256d x, __m256d y) { return _mm256_cmp_pd(x, y, _CMP_GE_OQ); }
HYPLAN_AVX2 __m256d both(__m256d x, __m256d y) { return _mm256_and_pd(x, y); }
HYPLAN_AVX2 __m256d not_positive(__m256d x) { return _mm256_cmp_pd(x, _mm256_setzero_pd(), _CMP_NGT_UQ); }
// the lanes of `in` among those `left`, which loses them
HYPLAN_AVX2 __m256d take_lanes(__m256d in, __m256d& left) {
  const __m256d r = _mm256_and_pd(in, left);
  left = _mm256_andnot_pd(in, left);
  return r;
}
HYPLAN_AVX2 __m256d barycentric_sum(__m256d u, __m256d a, __m256d v, __m256d b, __m256d w, __m256d c) {
  return _mm256_add_pd(_mm256_add_pd(_mm256_mul_pd(u, a), _mm256_mul_pd(v, b)), _mm256_mul_pd(w, c));
}
#undef HYPLAN_AVX2

// The squared distances from p of the triangles at places [first, first + count) of the layout
// (a leaf's, or part of one) into dist[0, count), four at a time: all of
// closest_point_on_triangle's Voronoi regions computed, the one it takes selected without a
// branch (its region tests are what a frame's query mispredicts most). Every product and sum is
// that function's, in its order and unfused (this file and closest_point.cpp are compiled without
// contraction), so each distance has its bits; the triangles it treats as degenerate (a collapsed
// edge or face on the path it takes) are handed to it.
__attribute__((target("avx2"))) void leaf_distances_avx2(const double* soa, size_t stride, int first, int count,
                                                        const Vec3& p, double* dist) {
  const double* row[9];
  for (int k = 0; k < 9; ++k) row[k] = soa + size_t(k) * stride;
  const __m256d px = _mm256_set1_pd(p.x()), py = _mm256_set1_pd(p.y()), pz = _mm256_set1_pd(p.z());
  const __m256d zero = _mm256_setzero_pd(), one = _mm256_set1_pd(1.0), lane = _mm256_set_pd(3, 2, 1, 0);
  for (int i = first; i < first + count; i += 4) {
    const __m256d ax = _mm256_loadu_pd(row[0] + i), ay = _mm256_loadu_pd(row[1] + i), az = _mm256_loadu_pd(row[2] + i);
    const __m256d bx = _mm256_loadu_pd(row[3] + i), by = _mm256_loadu_pd(row[4] + i), bz = _mm256_loadu_pd(row[5] + i);
    const __m256d cx = _mm256_loadu_pd(row[6] + i), cy = _mm256_loadu_pd(row[7] + i), cz = _mm256_loadu_pd(row[8] + i);
    const __m256d abx = _mm256_sub_pd(bx, ax), aby = _mm256_sub_pd(by, ay), abz = _mm256_sub_pd(bz, az);
    const __m256d acx = _mm256_sub_pd(cx, ax), acy = _mm256_sub_pd(cy, ay), acz = _mm256_sub_pd(cz, az);
    const __m256d apx = _mm256_sub_pd(px, ax), apy = _mm256_sub_pd(py, ay), apz = _mm256_sub_pd(pz, az);
    const __m256d d1 = dot3(abx, apx, aby, apy, abz, apz), d2 = dot3(acx, apx, acy, apy, acz, apz);
    const __m256d bpx = _mm256_sub_pd(px, bx), bpy = _mm256_sub_pd(py, by), bpz = _mm256_sub_pd(pz, bz);
    const __m256d d3 = dot3(abx, bpx, aby, bpy, abz, bpz), d4 = dot3(acx, bpx, acy, bpy, acz, bpz);
    const __m256d cpx = _mm256_sub_pd(px, cx), cpy = _mm256_sub_pd(py, cy), cpz = _mm256_sub_pd(pz, cz);
    const __m256d d5 = dot3(abx, cpx, aby, cpy, abz, cpz), d6 = dot3(acx, cpx, acy, cpy, acz, cpz);
    const __m256d vc = _mm256_sub_pd(_mm256_mul_pd(d1, d4), _mm256_mul_pd(d3, d2));
    const __m256d vb = _mm256_sub_pd(_mm256_mul_pd(d5, d2), _mm256_mul_pd(d1, d6));
    const __m256d va = _mm256_sub_pd(_mm256_mul_pd(d3, d6), _mm256_mul_pd(d5, d4));
    const __m256d d43 = _mm256_sub_pd(d4, d3), d56 = _mm256_sub_pd(d5, d6);
    // the regions in closest_point_on_triangle's order, each taking the lanes left by those before
    __m256d left = _mm256_castsi256_pd(_mm256_set1_epi64x(-1));
    const __m256d rA = take_lanes(both(le(d1, zero), le(d2, zero)), left);
    const __m256d rB = take_lanes(both(ge(d3, zero), le(d4, d3)), left);
    const __m256d rAB = take_lanes(both(both(le(vc, zero), ge(d1, zero)), le(d3, zero)), left);
    const __m256d rC = take_lanes(both(ge(d6, zero), le(d5, d6)), left);
    const __m256d rCA = take_lanes(both(both(le(vb, zero), ge(d2, zero)), le(d6, zero)), left);
    const __m256d rBC = take_lanes(both(both(le(va, zero), ge(d43, zero)), ge(d56, zero)), left);
    const __m256d rF = left;
    // an edge's parameter t = num / den, the face's v = vb / sum and w = vc / sum: two divisions,
    // the first one shared (a lane is in one region)
    const __m256d den_ab = _mm256_sub_pd(d1, d3), den_ca = _mm256_sub_pd(d2, d6), den_bc = _mm256_add_pd(d43, d56);
    const __m256d sum = _mm256_add_pd(_mm256_add_pd(va, vb), vc);
    __m256d num = _mm256_blendv_pd(vb, d1, rAB), den = _mm256_blendv_pd(sum, den_ab, rAB);
    num = _mm256_blendv_pd(num, d2, rCA);
    den = _mm256_blendv_pd(den, den_ca, rCA);
    num = _mm256_blendv_pd(num, d43, rBC);
    den = _mm256_blendv_pd(den, den_bc, rBC);
    const __m256d q = _mm256_div_pd(num, den), w_f = _mm256_div_pd(vc, sum);
    const __m256d degenerate = both(not_positive(den), _mm256_or_pd(_mm256_or_pd(rAB, rCA), _mm256_or_pd(rBC, rF)));
    // (u, v, w) of the region (the face's, then each other region's over it)
    const __m256d one_q = _mm256_sub_pd(one, q);
    __m256d u = _mm256_sub_pd(one_q, w_f), v = q, w = w_f;
    const __m256d regions[6] = {rBC, rCA, rC, rAB, rB, rA};
    const __m256d us[6] = {zero, one_q, zero, one_q, zero, one};
    const __m256d vs[6] = {one_q, zero, zero, q, one, zero};
    const __m256d ws[6] = {q, q, one, zero, zero, zero};
    for (int k = 0; k < 6; ++k) {
      u = _mm256_blendv_pd(u, us[k], regions[k]);
      v = _mm256_blendv_pd(v, vs[k], regions[k]);
      w = _mm256_blendv_pd(w, ws[k], regions[k]);
    }
    const __m256d ex = _mm256_sub_pd(px, barycentric_sum(u, ax, v, bx, w, cx));
    const __m256d ey = _mm256_sub_pd(py, barycentric_sum(u, ay, v, by, w, cy));
    const __m256d ez = _mm256_sub_pd(pz, barycentric_sum(u, az, v, bz, w, cz));
    // only the leaf's lanes: the places after it belong to other leaves, perhaps computed already
    const __m256i mine = _mm256_castpd_si256(_mm256_cmp_pd(lane, _mm256_set1_pd(double(first + count - i)), _CMP_LT_OQ));
    _mm256_maskstore_pd(dist + (i - first), mine, dot3(ex, ex, ey, ey, ez, ez));
    const int odd = _mm256_movemask_pd(degenerate);
    if (odd != 0)
      for (int l = 0; l < 4; ++l)
        if ((odd & (1 << l)) && i + l < first + count) {
          const int k = i + l;
          dist[k - first] = closest_point_on_triangle(p, Vec3(row[0][k], row[1][k], row[2][k]),
                                              Vec3(row[3][k], row[4][k], row[5][k]),
                                              Vec3(row[6][k], row[7][k], row[8][k]))
                        .squared_distance;
        }
  }
}

// The smallest (d2, t) among a leaf's triangles (distances `dist`, by place) that pass the side
// test against the first nk sides and come before (bd, bt), four at a time without branches
__attribute__((target("avx2"))) void leaf_min_avx2(const double* soa, size_t stride, int first, int count,
                                                  const double* dist, const Vec3* normals, const int* triangles,
                                                  size_t nk, double cos_side, double sign, double& bd, int& bt) {
  const double *nxr = soa + 9 * stride, *nyr = soa + 10 * stride, *nzr = soa + 11 * stride, *tr = soa + 12 * stride;
  const __m256d lane = _mm256_set_pd(3, 2, 1, 0), sg = _mm256_set1_pd(sign), cs = _mm256_set1_pd(cos_side);
  __m256d vbd = _mm256_set1_pd(bd), vbt = _mm256_set1_pd(double(bt));
  for (int i = first; i < first + count; i += 4) {
    const __m256d tri = _mm256_loadu_pd(tr + i), d = _mm256_loadu_pd(dist + i);
    __m256d pass = _mm256_cmp_pd(lane, _mm256_set1_pd(double(first + count - i)), _CMP_LT_OQ);
    if (nk > 0) {
      const __m256d nx = _mm256_mul_pd(sg, _mm256_loadu_pd(nxr + i));
      const __m256d ny = _mm256_mul_pd(sg, _mm256_loadu_pd(nyr + i));
      const __m256d nz = _mm256_mul_pd(sg, _mm256_loadu_pd(nzr + i));
      for (size_t k = 0; k < nk; ++k) {
        const Vec3& m = normals[k];
        const __m256d c = dot3(nx, _mm256_set1_pd(m.x()), ny, _mm256_set1_pd(m.y()), nz, _mm256_set1_pd(m.z()));
        pass = both(pass, _mm256_cmp_pd(c, cs, _CMP_LT_OQ));
        pass = both(pass, _mm256_cmp_pd(tri, _mm256_set1_pd(double(triangles[k])), _CMP_NEQ_OQ));
      }
    }
    const __m256d before = _mm256_or_pd(_mm256_cmp_pd(d, vbd, _CMP_LT_OQ),
                                        both(_mm256_cmp_pd(d, vbd, _CMP_EQ_OQ), _mm256_cmp_pd(tri, vbt, _CMP_LT_OQ)));
    const __m256d take = both(pass, before);
    vbd = _mm256_blendv_pd(vbd, d, take);
    vbt = _mm256_blendv_pd(vbt, tri, take);
  }
  alignas(32) double ld[4], lt[4];
  _mm256_store_pd(ld, vbd);
  _mm256_store_pd(lt, vbt);
  for (int l = 0; l < 4; ++l) {
    const int t = static_cast<int>(lt[l]);
    if (ld[l] < bd || (ld[l] == bd && t < bt)) {
      bd = ld[l];
      bt = t;
    }
  }
}
#endif
}  // namespace

void TriangleBvh::leaf_distances(int first, int count, const Vec3& p, double* dist) const {
#if defined(__x86_64__) || defined(_M_X64)
  if (simd_) return leaf_distances_avx2(soa_.data(), soa_stride_, first, count, p, dist);
#endif
  for (int i = first; i < first + count; ++i) dist[i - first] = triangle_query(V_, F_, order_[size_t(i)], p).squared_distance;
}

void TriangleBvh::leaf_min(const Node& n, const double* dist, const SideScratch& s, size_t nk, double cos_side,
                           double sign, double& bd, int& bt) const {
#if defined(__x86_64__) || defined(_M_X64)
  if (simd_)
    return leaf_min_avx2(soa_.data(), soa_stride_, n.first, n.count, dist, s.normals.data(), s.triangles.data(), nk,
                         cos_side, sign, bd, bt);
#endif
  for (int i = n.first; i < n.first + n.count; ++i) {
    const int t = order_[size_t(i)];
    bool pass = true;
    if (nk > 0) {
      const Vec3 nt = sign * soa_normal(size_t(i));
      for (size_t k = 0; k < nk; ++k) pass = pass && t != s.triangles[k] && nt.dot(s.normals[k]) < cos_side;
    }
    const double d2 = dist[i];
    if (pass && (d2 < bd || (d2 == bd && t < bt))) {
      bd = d2;
      bt = t;
    }
  }
}

void TriangleBvh::squared_distances(const Vec3& p, std::vector<double>& out) const {
  out.assign(order_.size(), 0.0);
  std::vector<double> dist(order_.size() + 4);
  for (const Node& n : nodes_)
    if (n.left < 0) leaf_distances(n.first, n.count, p, dist.data() + n.first);
  for (size_t i = 0; i < order_.size(); ++i) out[size_t(order_[i])] = dist[i];
}

void TriangleBvh::nearest_sides(const Vec3& p, double max_distance, int max_sides, double cos_side, double sign,
                                SideScratch& s, std::vector<TriangleHit>& out, BvhQueryStats* stats) const {
  out.clear();
  s.normals.clear();
  s.triangles.clear();
  if (nodes_.empty() || !(max_distance >= 0.0) || max_sides < 1) return;
  const double p_abs = p.cwiseAbs().maxCoeff();
  const double r2 = max_distance * max_distance;
  // the leaves within reach, by (bound, id)
  s.leaves.clear();
  std::array<int, kStackSize> stack;
  int top = 0;
  stack[size_t(top++)] = 0;
  while (top > 0) {
    const int id = stack[size_t(--top)];
    const Node& n = nodes_[size_t(id)];
    const double d2 = box_bound(p, p_abs, n.lo, n.hi, n.abs_max);
    if (d2 > r2) continue;
    if (stats) ++stats->nodes_visited;
    if (n.left < 0) {
      s.leaves.emplace_back(d2, id);
      continue;
    }
    HYPLAN_DEMAND(top + 2 <= kStackSize);
    stack[size_t(top++)] = n.right;
    stack[size_t(top++)] = n.left;
  }
  std::sort(s.leaves.begin(), s.leaves.end());
  // each leaf's distances once for all sides: computed[id] == s.current when dist holds them
  if (s.computed.size() != nodes_.size()) {
    s.computed.assign(nodes_.size(), 0u);
    s.current = 0;
  }
  if (++s.current == 0) {
    std::fill(s.computed.begin(), s.computed.end(), 0u);
    s.current = 1;
  }
  s.dist.resize(order_.size() + 4);
  const double chord = std::sqrt(std::max(0.0, 2.0 - 2.0 * cos_side));
  for (int side = 0; side < max_sides; ++side) {
    const size_t nk = size_t(side);
    // the best so far, smallest in (distance, index) order; none yet: the reach and an index above
    // all, so that the first triangle within reach is taken
    double best_d2 = r2;
    int best_t = std::numeric_limits<int>::max();
    for (const auto& [bound, id] : s.leaves) {
      if (bound > best_d2) break;  // and so are all after it (ties kept: a smaller index may wait)
      const Node& n = nodes_[size_t(id)];
      if (ball_excluded(n.normal_centre, n.normal_radius, s.normals.data(), nk, chord, sign)) continue;
      if (s.computed[size_t(id)] != s.current) {
        leaf_distances(n.first, n.count, p, s.dist.data() + n.first);
        s.computed[size_t(id)] = s.current;
        if (stats) stats->triangles_tested += n.count;
      }
      leaf_min(n, s.dist.data(), s, nk, cos_side, sign, best_d2, best_t);
    }
    if (best_t == std::numeric_limits<int>::max()) return;
    // the winner's point and barycentric coordinates (its distance is the same computation's)
    const ClosestPoint cp = triangle_query(V_, F_, best_t, p);
    HYPLAN_DEMAND(cp.squared_distance == best_d2);
    out.push_back({best_t, cp.squared_distance, cp.point, cp.bary, cp.region});
    s.normals.push_back(sign * face_normal(best_t));
    s.triangles.push_back(best_t);
  }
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
          const Vec3 nt = queue.normal_sign * soa_normal(size_t(i));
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
