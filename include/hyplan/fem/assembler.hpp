#pragma once
/// @file assembler.hpp
/// Fixed-pattern assembly of element matrices: the sparsity pattern is computed once, each
/// assembly only refills values through a precomputed element-entry → value-slot map (no
/// allocation, no search). Global dofs are numbered node-major (3·node + component); a dof map
/// sends each global dof to a row of the assembled system, or −1 to leave it out (Dirichlet or
/// rigidified dofs).

#include <vector>

#include "hyplan/core/types.hpp"
#include "hyplan/fem/corotational_hex.hpp"

namespace hyplan {

class HexAssembler {
 public:
  HexAssembler() = default;
  /// @param hexes    #H×8 connectivity
  /// @param dof_map  size 3·#N: system row of each global dof, or −1
  /// @param num_rows size of the assembled system (max(dof_map)+1 at least)
  HexAssembler(const MatX8i& hexes, const std::vector<int>& dof_map, int num_rows);

  /// A matrix with the pattern (both triangles stored) and zero values.
  const SpMat& pattern() const { return pattern_; }
  /// Sets all values of A (which must have this pattern) to zero.
  static void set_zero(SpMat& A);
  /// A += scale · Ke for element e (entries of left-out dofs are skipped).
  void add(SpMat& A, int e, const Matrix24d& Ke, double scale = 1.0) const;
  /// v += fe for element e, on system rows.
  void add_vector(Ref<VecX> v, int e, const Vector24d& fe) const;
  const std::vector<int>& dof_map() const { return dof_map_; }
  int num_rows() const { return num_rows_; }

 private:
  SpMat pattern_;
  std::vector<int> dof_map_;
  std::vector<int> slots_;  // 576 per element: value index of entry (i, j), −1 if left out
  MatX8i hexes_;
  int num_rows_ = 0;
};

/// Identity dof map for N nodes (all 3N dofs assembled).
std::vector<int> all_dofs(int num_nodes);
/// Dof map that leaves out the listed global dofs; returns the number of rows through num_rows.
std::vector<int> dof_map_excluding(int num_nodes, const std::vector<int>& excluded_dofs,
                                   int* num_rows);

}  // namespace hyplan
