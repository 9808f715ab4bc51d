#pragma once
/// @file rotated_blocks.hpp
/// Per-frame assembly of Σ_e R_e K_e R_eᵀ for elements that each rotate with one rotation R_e
/// (co-rotational hexahedra, organ voxels embedded in the grid): the tangent of the co-rotational
/// formulation with the rotation held fixed (DESIGN.md §2, the paper's eq. 8–10).
///
/// Each element's symmetric rest stiffness K_e over its g nodes is kept as its g(g+1)/2 distinct
/// 3×3 node blocks, oriented so that every block belongs to the lower triangle of the global
/// matrix, in structure-of-arrays layout: the rotation R K_b Rᵀ runs over many blocks at once
/// (vectorized; AVX2 + FMA where the processor has them, AVX-512 where its 512-bit FMAs run at full
/// width, see core/cpu.hpp). The rotated blocks are
/// summed in a node-block accumulator (9 contiguous values per lower node pair of the pattern), and
/// write() turns it into the pattern's values in one pass, upper triangle mirrored from the lower
/// one (so the matrix is exactly symmetric). Against rotating the full 3g × 3g matrix and adding
/// it entry by entry into the sparse values this halves the arithmetic and replaces nine
/// scattered writes per block by one contiguous 3×3 add. Elements whose oriented blocks are equal
/// bit for bit (the cells of a regular grid, the rings of an extruded cylinder) share one stored
/// copy, so the per-frame stream of rest blocks is that of the distinct ones. No allocation after
/// construction.

#include <cstdint>
#include <unordered_map>
#include <vector>

#include "hyplan/core/types.hpp"

namespace hyplan {

class RotatedBlockAssembler {
 public:
  RotatedBlockAssembler() = default;
  /// pattern: the square sparsity pattern (both triangles stored, symmetric) the values belong to;
  /// rows 3·node + c.
  explicit RotatedBlockAssembler(const SpMat& pattern);

  /// Registers an element: its rest stiffness K (3g × 3g, symmetric: its lower node blocks are
  /// read) on the g distinct nodes `nodes`. Returns the element's index. InputError when a block
  /// entry is not in the pattern, a node is repeated or outside it, or the sizes disagree.
  int add_element(ConstRef<MatX> K, const std::vector<int>& nodes);

  /// Size of the accumulator add() and write() work on.
  size_t accumulator_size() const { return 9 * num_pairs_; }
  /// acc := zeros of accumulator_size() (allocates only when acc was not sized yet).
  void clear(std::vector<double>& acc) const;
  /// acc += R K_e Rᵀ of element e (acc: accumulator_size() values, zero at the start of a frame).
  void add(int e, const Mat3& R, double* acc) const;
  /// values := the accumulated matrix on the pattern (every entry, the upper triangle mirrored).
  void write(const double* acc, double* values) const;

  /// Per pattern value (CSC order): the index of the accumulator entry it is copied from by write().
  const std::vector<int>& value_sources() const { return src_; }

  int elements() const { return static_cast<int>(offset_.size()) - 1; }
  /// Blocks stored for the elements' rest stiffnesses: each distinct (bit for bit) oriented block
  /// set once. At most the total block count, Σ_e g_e(g_e+1)/2.
  long stored_blocks() const { return static_cast<long>(K_.size() / 9); }
  /// Use the AVX2 kernel when the processor has one (default true); false: the portable loop.
  void use_simd(bool on);
  /// With use_simd, eight blocks per step in 512-bit vectors where the processor has AVX-512F
  /// (default: cpu_wide_fma_pays()). The same bits either way.
  void use_wide(bool on);
  bool uses_wide() const { return simd_ && wide_; }

 private:
  int pair_index(int rn, int cn) const;  // −1: not a lower node pair of the pattern

  int n_ = 0;
  size_t num_pairs_ = 0;
  std::vector<int> outer_, inner_;   // the pattern
  std::vector<int> pair_outer_, pair_inner_;  // lower node pairs (rn ≥ cn), CSC by node: their index
  std::vector<long> offset_{0};      // element e's blocks: [offset_[e], offset_[e+1])
  std::vector<double> K_;            // 9 entries per block, entry-major within an element's set
  std::vector<long> k_offset_;       // element e's rest blocks: K_ from k_offset_[e] (shared sets)
  struct StoredSet {
    long offset, blocks;  // where in K_, and of how many blocks (only equal sizes are compared)
  };
  std::unordered_multimap<std::uint64_t, StoredSet> k_sets_;  // hash of a stored set → the set
  std::vector<int> pair_;            // accumulator offset (9 · pair index) of each block
  std::vector<int> src_;             // per pattern entry: accumulator index of its value
  bool simd_ = false;
  bool wide_ = false;
};

}  // namespace hyplan
