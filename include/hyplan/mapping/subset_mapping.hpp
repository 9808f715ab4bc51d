#pragma once
/// @file subset_mapping.hpp
/// Subset (selection) and identity mappings of 3D nodes (DESIGN.md §2: the free nodes q_n of the
/// soft cylinder among all its nodes). Vectors are flattened node-major (x0, y0, z0, x1, ...).
///   y_a = x_{idx[a]},   a = 0..m-1,   J = S (3m × 3n, one 1 per row),   Jᵀ f scatters-adds.

#include <vector>

#include "hyplan/core/types.hpp"

namespace hyplan::mapping {

class SubsetMapping {
 public:
  /// Selects `indices` (each in [0, num_nodes), no repeats: InputError otherwise) of num_nodes.
  SubsetMapping(int num_nodes, std::vector<int> indices);
  /// The identity on num_nodes nodes.
  static SubsetMapping identity(int num_nodes);

  int in_nodes() const { return num_nodes_; }
  int out_nodes() const { return static_cast<int>(indices_.size()); }
  const std::vector<int>& indices() const { return indices_; }

  /// x (3n) → y (3m).
  VecX apply(ConstRef<VecX> x) const;
  /// 3m×3n selection matrix.
  const SpMat& jacobian() const { return S_; }
  /// Sᵀ f (3n) for f (3m): zero on unselected nodes.
  VecX apply_jt(ConstRef<VecX> f) const;

 private:
  int num_nodes_ = 0;
  std::vector<int> indices_;
  SpMat S_;
};

}  // namespace hyplan::mapping
