#pragma once
/// @file barycentric_mapping.hpp
/// Barycentric (trilinear) embedding of points in a regular hexahedral grid (DESIGN.md §2
/// "Tissue": organ surfaces, prostate volume and targets mapped onto the tissue grid, x = B p).
///
/// Grid nodes: position origin + (i hx, j hy, k hz), index g = i + nx (j + ny k). Node and point
/// vectors are flattened node-major (x0, y0, z0, x1, ...). B is constant: 3P × 3G, block (point,
/// node) = w · I₃ with w the trilinear weight of the node in the point's cell.

#include "hyplan/core/types.hpp"

namespace hyplan::mapping {

struct RegularGrid {
  Vec3 origin = Vec3::Zero();   ///< position of node (0,0,0) [m]
  Vec3 spacing = Vec3::Ones();  ///< (hx, hy, hz) > 0 [m]
  int nx = 2, ny = 2, nz = 2;   ///< node counts per axis, each >= 2

  int num_nodes() const { return nx * ny * nz; }
  int node(int i, int j, int k) const { return i + nx * (j + ny * k); }
  Vec3 node_position(int g) const;
  /// #G×3 node positions.
  MatX3 node_positions() const;
  /// Throws InputError unless the spacing is positive and finite and each count >= 2.
  void validate() const;
};

class BarycentricMapping {
 public:
  /// Embeds the points p_W (#P×3, in the grid's frame) in `grid`. A point outside the grid by more
  /// than tol · spacing (per axis) is an InputError naming its index and coordinates; points within
  /// that tolerance are projected onto the boundary cell's weights (clamped to [0, 1]).
  BarycentricMapping(const RegularGrid& grid, ConstRef<MatX3> p_W, double tol = 1e-9);

  const RegularGrid& grid() const { return grid_; }
  int num_points() const { return static_cast<int>(W_.rows()); }
  /// P×G scalar weights (8 per point, rows sum to 1).
  const SpMat& weights() const { return W_; }
  /// 3P×3G Jacobian B (constant).
  const SpMat& jacobian() const { return B_; }
  /// x = B p for node positions/displacements p (3G) → 3P.
  VecX apply(ConstRef<VecX> p) const;
  /// Bᵀ f for point forces f (3P) → 3G.
  VecX apply_jt(ConstRef<VecX> f) const;

 private:
  RegularGrid grid_;
  SpMat W_;
  SpMat B_;
};

}  // namespace hyplan::mapping
