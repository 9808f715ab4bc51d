#pragma once
/// @file closest_point.hpp
/// Exact closest points on segments and triangles, with barycentric coordinates.

#include <cstdint>

#include "hyplan/core/types.hpp"

namespace hyplan {

/// Which Voronoi region of the triangle (a, b, c) the query point projects into.
enum class TriangleRegion : std::uint8_t {
  kFace,
  kEdgeAB,
  kEdgeBC,
  kEdgeCA,
  kVertexA,
  kVertexB,
  kVertexC
};

struct ClosestPoint {
  Vec3 point = Vec3::Zero();  ///< closest point on the triangle [m]
  Vec3 bary = Vec3::Zero();   ///< point = bary[0]·a + bary[1]·b + bary[2]·c, bary ≥ 0, Σ = 1
  double squared_distance = 0.0;  ///< ‖p − point‖² [m²]
  TriangleRegion region = TriangleRegion::kFace;
};

/// Closest point on triangle (a, b, c) to p: region tests on the vertex, edge and face Voronoi
/// regions (no iteration). A degenerate (zero-area) triangle is handled as its three segments.
ClosestPoint closest_point_on_triangle(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c);

/// Closest point on the segment [a, b] to p; returns t ∈ [0, 1] with point = a + t (b − a).
double closest_point_on_segment(const Vec3& p, const Vec3& a, const Vec3& b, Vec3& point);

/// Squared distance from p to the axis-aligned box [lo, hi] (0 inside) [m²].
inline double point_box_squared_distance(const Vec3& p, const Vec3& lo, const Vec3& hi) {
  return (lo - p).cwiseMax(0.0).cwiseMax(p - hi).squaredNorm();
}

}  // namespace hyplan
