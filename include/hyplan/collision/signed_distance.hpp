#pragma once
/// @file signed_distance.hpp
/// Signed distance and inside tests against a closed manifold triangle mesh whose vertices move
/// (organ surfaces: prostate voxelization, targets inside organs). The sign comes from the
/// angle-weighted pseudo-normal at the closest point (face, edge or vertex normal, after Bærentzen
/// & Aanæs, "Signed distance computation using the angle weighted pseudonormal", 2005), which is
/// exact for closed manifold meshes.

#include <array>
#include <string>
#include <vector>

#include "hyplan/collision/triangle_bvh.hpp"

namespace hyplan {

class MeshSignedDistance {
 public:
  /// @param what  names the mesh in error messages (e.g. the file)
  /// @throws InputError unless the mesh is closed, manifold and consistently oriented
  ///         (require_closed_manifold). Either global orientation is accepted: the distance is
  ///         negative inside the enclosed volume.
  void build(ConstRef<MatX3> V, const MatX3i& F, const std::string& what = "mesh");

  /// New vertex positions, same topology: refits the BVH and recomputes the pseudo-normals, O(#F),
  /// no allocation. The orientation found at build is kept.
  void refit(ConstRef<MatX3> V);

  /// Signed distance [m], negative inside, if the surface is within max_distance of p; false
  /// otherwise (sd untouched). `hit`, if given, receives the closest point.
  bool signed_distance(const Vec3& p, double max_distance, double& sd,
                       TriangleHit* hit = nullptr) const;

  /// Signed distance [m], negative inside (no distance limit).
  double signed_distance(const Vec3& p) const;

  /// p strictly inside the enclosed volume.
  bool inside(const Vec3& p) const { return signed_distance(p) < 0.0; }

  const TriangleBvh& bvh() const { return bvh_; }

 private:
  void update_normals();

  TriangleBvh bvh_;
  std::vector<std::array<int, 3>> face_edges_;  // edge ids of (v0 v1), (v1 v2), (v2 v0)
  MatX3 face_n_, edge_n_, vertex_n_;
  double orientation_ = 1.0;  // −1 for an inward-oriented mesh
};

/// Generalized winding number of a closed mesh at p: Σ solid angles / 4π (≈ 1 inside, 0 outside
/// for an outward mesh). O(#F), robust; a reference for tests.
double winding_number(ConstRef<MatX3> V, const MatX3i& F, const Vec3& p);

}  // namespace hyplan
