#pragma once
/// @file triangle_bvh.hpp
/// Axis-aligned bounding-box hierarchy over a triangle mesh whose vertices move every frame:
/// build once (the topology), refit(V) per frame in O(#V + #F), exact closest-triangle queries.

#include <utility>
#include <vector>

#include "hyplan/collision/closest_point.hpp"
#include "hyplan/core/types.hpp"
#include "hyplan/io/triangle_mesh.hpp"

namespace hyplan {

/// One triangle found by a query.
struct TriangleHit {
  int triangle = -1;              ///< row of F
  double squared_distance = 0.0;  ///< [m²]
  Vec3 point = Vec3::Zero();      ///< closest point on the triangle [m]
  Vec3 bary = Vec3::Zero();       ///< its barycentric coordinates on (F(t,0), F(t,1), F(t,2))
  TriangleRegion region = TriangleRegion::kFace;  ///< where on the triangle the point lies
  /// The order of TriangleBvh::within: nearer first, ties by the smaller triangle index.
  static bool nearer(const TriangleHit& x, const TriangleHit& y) {
    return x.squared_distance < y.squared_distance ||
           (x.squared_distance == y.squared_distance && x.triangle < y.triangle);
  }
};

/// Work done by queries (accumulated, for profiling).
struct BvhQueryStats {
  long long nodes_visited = 0;
  long long triangles_tested = 0;
};

class TriangleBvh {
 public:
  TriangleBvh() = default;

  /// Builds the hierarchy (median splits of face centroids along the widest axis; leaves of at
  /// most `leaf_size` faces). Deterministic for given V, F.
  /// @param V  #V×3 vertex positions [m]
  /// @param F  #F×3 faces
  /// @throws InputError on out-of-range indices, NaN, no faces, leaf_size < 1.
  void build(ConstRef<MatX3> V, const MatX3i& F, int leaf_size = 4);

  /// New vertex positions (same #V, same topology); copies V and recomputes every box bottom-up.
  /// No allocation. @throws InputError if #V changed or V is not finite.
  void refit(ConstRef<MatX3> V);

  /// Closest triangle to p whose distance is ≤ max_distance [m]. Ties in distance go to the
  /// smaller triangle index, whatever the tree layout. Returns false (hit untouched) if none.
  bool closest(const Vec3& p, double max_distance, TriangleHit& hit,
               BvhQueryStats* stats = nullptr) const;

  /// Scratch of nearest_sides() (kept by the caller: its capacity is reused, so repeated queries
  /// do not allocate).
  struct SideScratch {
    std::vector<std::pair<double, int>> leaves;  // the leaves within reach: (bound, node)
    std::vector<double> dist;                    // per place of the leaves' order: a distance²
    std::vector<unsigned> computed;              // per node: == current when dist holds its leaf's
    unsigned current = 0;
    std::vector<Vec3> normals;  // the sides taken: unit normals (face normal × sign)
    std::vector<int> triangles;  // and triangles
  };
  /// The wall points a probe sample is in contact with, one per side (detect_contacts): the
  /// closest triangle within max_distance of p, then the closest triangle none of those taken
  /// whose normal n (face normal × sign) has n·m < cos_side with every normal m taken, and so on,
  /// up to max_sides; `out` gets their hits in that order. These are the sides that a visit of
  /// the hits in within()'s order (distance, then index) would take when it takes each hit that
  /// faces that far from all it took: its k-th side is the first hit to pass the test against the
  /// k − 1 before, the k-th answer here. Each leaf within reach is computed at most once, and only
  /// as far as the nearest still unknown side requires (leaves by their box bound; leaves whose
  /// normals all fail the test, see Node, are passed over). Each side is one pass over the leaves
  /// within reach: the cost grows with max_sides × those leaves, fine for the few sides of a
  /// probe (side angles of tens of degrees), slow for hundreds.
  void nearest_sides(const Vec3& p, double max_distance, int max_sides, double cos_side, double sign,
                     SideScratch& scratch, std::vector<TriangleHit>& out, BvhQueryStats* stats = nullptr) const;

  /// out[t] := the squared distance from p to triangle t, for every triangle, as nearest_sides
  /// computes them (the AVX2 kernel when on): the bits of closest_point_on_triangle's.
  void squared_distances(const Vec3& p, std::vector<double>& out) const;

  /// Use the AVX2 leaf kernels of nearest_sides when the processor has AVX2 (default true; the
  /// results are the same bits either way).
  void use_simd(bool on) { simd_ = on && cpu_avx2_; }

  /// Every triangle within max_distance of p, sorted by (distance, triangle index)
  /// (TriangleHit::nearer). `out` is cleared first (its capacity is reused).
  void within(const Vec3& p, double max_distance, std::vector<TriangleHit>& out) const;

  /// Scratch of nearest_first() (kept by the caller: its capacity is reused, so repeated
  /// queries do not allocate).
  struct NearestQueue {
    struct Entry {
      double d2;  // box bound (node) or triangle distance (hit) [m²]
      int tag;    // ≥ 0: node id; < 0: hit, its place in `order` is −1 − tag
    };
    std::vector<Entry> heap;
    std::vector<TriangleHit> hits;  // each opened leaf's hits, in the leaf's order
    std::vector<int> order;         // per leaf, its hits' indices sorted (TriangleHit::nearer), one run
    std::vector<int> run_end;       // per place in `order`: the end of its run
    /// Triangles to pass over without computing their distance: those whose unit normal (face
    /// normal × normal_sign) has a dot product ≥ exclude_cos with one of these unit vectors; whole
    /// subtrees whose normals all do are not opened (each node bounds its normals by a ball,
    /// see Node). The visit may add to the list as it goes; it is read as nodes are reached. For
    /// a visit that turns such triangles down anyway (and whose criterion only tightens), the
    /// hits it accepts are the same as without the list. Empty by default; start_nearest does not
    /// clear it.
    std::vector<Vec3> exclude;
    double exclude_cos = 1.0;
    double normal_sign = 1.0;
    long passed_over = 0;  ///< nodes and triangles skipped by the exclusion (since start_nearest)
    double chord = 0.0;    ///< √(2 − 2 exclude_cos), set by start_nearest
  };
  /// The triangles within max_distance of p one at a time, in within()'s order (distance, then
  /// triangle index; exactly, ties at rounding level included: boxes are ordered by a bound that
  /// allows for the rounding of the triangle distances), by a best-first traversal that computes
  /// triangle distances only as far as the visit goes: visit(hit) returns false to stop. For
  /// callers that want the first few.
  template <class Visit>
  void nearest_first(const Vec3& p, double max_distance, NearestQueue& queue, Visit&& visit) const {
    start_nearest(p, max_distance, queue);
    const TriangleHit* hit;
    while ((hit = next_nearest(p, max_distance, queue)) != nullptr)
      if (!visit(*hit)) return;
  }

  /// Unit face normal (V_j − V_i) × (V_k − V_i) / ‖·‖ at the current positions (zero if
  /// degenerate); computed by build/refit.
  Vec3 face_normal(int triangle) const {
    return soa_normal(size_t(place_[size_t(triangle)]));
  }

  int num_faces() const { return static_cast<int>(F_.rows()); }
  int num_nodes() const { return static_cast<int>(nodes_.size()); }
  const MatX3i& faces() const { return F_; }
  /// The positions of the last build/refit.
  const MatX3& vertices() const { return V_; }

 private:
  struct Node {
    Vec3 lo, hi;
    double abs_max = 0.0;  // max |coordinate| of the box (the traversals' rounding margin)
    // the unit normals below lie within `normal_radius` of `normal_centre` (Euclidean, in R³;
    // infinite when a triangle below has collapsed, or its normal is off unit length by more than
    // 1e-14 — a cross product in the subnormal range): by the triangle inequality the subtree is
    // skipped when |centre − m| + radius ≤ the chord of the exclusion angle
    Vec3 normal_centre = Vec3::Zero();
    double normal_radius = 0.0;
    int first = 0, count = 0;   // faces order_[first, first + count) under this node
    int left = -1, right = -1;  // children (both -1 for a leaf); always > this node's index
  };
  int build_node(int first, int count, const MatX3& centroids, int leaf_size);
  void start_nearest(const Vec3& p, double max_distance, NearestQueue& queue) const;
  const TriangleHit* next_nearest(const Vec3& p, double max_distance, NearestQueue& queue) const;
  void leaf_box(Node& n) const;
  bool excluded(const Node& n, const NearestQueue& queue) const;
  // the queries' leaf steps: dist[0, count) := the distances of the triangles at places
  // [first, first + count), and the smallest (d2, t) among leaf n's (dist by place) that passes the
  // test against the first nk sides and comes before (bd, bt)
  void leaf_distances(int first, int count, const Vec3& p, double* dist) const;
  void leaf_min(const Node& n, const double* dist, const SideScratch& s, size_t nk, double cos_side, double sign,
                double& bd, int& bt) const;

  MatX3 V_;
  MatX3i F_;
  std::vector<Node> nodes_;
  std::vector<int> order_;
  // per place i of order_ (a leaf's triangles are contiguous): its triangle's vertices a, b, c
  // and unit normal, coordinate by coordinate, and its index, in 13 rows of soa_stride_ values
  // (the rows padded so a 4-wide load from a leaf's last place stays inside)
  std::vector<double> soa_;
  size_t soa_stride_ = 0;
  std::vector<int> place_;  // per triangle, its place in order_
  Vec3 soa_normal(size_t i) const {
    return Vec3(soa_[9 * soa_stride_ + i], soa_[10 * soa_stride_ + i], soa_[11 * soa_stride_ + i]);
  }
  bool cpu_avx2_ = false, simd_ = false;
};

/// Brute-force reference: closest triangle over all faces (same tie rule). For tests.
bool closest_triangle_brute_force(ConstRef<MatX3> V, const MatX3i& F, const Vec3& p,
                                  double max_distance, TriangleHit& hit);

}  // namespace hyplan
