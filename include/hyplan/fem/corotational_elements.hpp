#pragma once
/// @file corotational_elements.hpp
/// One frame's co-rotational forces and tangent of a set of hexahedra — the elements of a FEM body
/// on its own nodes, and organ elements embedded in a grid through constant trilinear weights
/// (paper eq. 10) — computed element by element without gathering node positions or multiplying
/// by the 24×24 rest stiffness.
///
/// With x = X + d (d the nodal displacements from rest) the element force f_e = −R K_e (Rᵀx − X)
/// splits exactly into
///     f_e = −(R K_e Rᵀ) d_e + R K_e (X̄ − Rᵀ X̄),
/// X̄ the rest positions about the element centroid (K_e annihilates translations). Summed over
/// elements the first term is −K⁺ d with K⁺ = Σ R K_e Rᵀ, the tangent that is assembled anyway;
/// the second is linear in the entries of I − Rᵀ: K_e (X̄ − RᵀX̄) = M_e vec(I − Rᵀ) with the
/// 24×9 matrix M_e(:, r + 3c) = K_e z_rc, (z_rc)_b = X̄_b,c e_r, formed once; as K_e also
/// annihilates infinitesimal rotations (z_rc − z_cr), only the symmetric part of I − R counts:
/// six columns. The centre deformation
/// gradient F = E E₀⁻¹ is likewise linear in d: F = I + Σ_i d_i h_iᵀ with h_i = Σ_a W_ai E₀⁻ᵀ g_a
/// (g_a the mean-edge weights of node a, W the element-node → mesh-node weights, the identity for
/// a body's own hexahedra). Per element and frame this costs 9g (F), the rotation, 27g (the force
/// term) and the block rotations of RotatedBlockAssembler, against 8·24·3 (gather) + 24² (K_e u) +
/// 8·24·3 (scatter) for the direct formula; the whole force is then
///     f = Σ_e R_e M̃_e sym(I − R_e) − K⁺ d        (M̃_e = Wᵀ M_e for embedded elements),
/// one sparse product with the assembled tangent, which also carries any spring terms written into
/// it. At rest (d = 0, hence F = I and R = I for both rotation methods) both terms are exactly zero. The results equal the direct formula to
/// rounding (the tests compare them on rotated, stretched and embedded elements).

#include <vector>

#include "hyplan/core/types.hpp"
#include "hyplan/fem/corotational_hex.hpp"
#include "hyplan/fem/rotated_blocks.hpp"

namespace hyplan {

struct FemModel;

class CorotationalElements {
 public:
  CorotationalElements() = default;
  /// pattern: the square pattern of the tangent (both triangles, 3 rows per node), as for
  /// RotatedBlockAssembler.
  explicit CorotationalElements(const SpMat& pattern);

  /// Registers every hexahedron of `fem` on its own nodes (mesh node n = pattern node n), in mesh
  /// order, with the model's rotation method. Returns the index of the first.
  int add_hexes(const FemModel& fem);
  /// Registers element e of `fem` embedded in the pattern's nodes: element node a sits at
  /// Σ_i W(a, i) p_{nodes[i]} (W: 8 × g weights, nodes: g distinct pattern nodes). Its tangent is
  /// (W ⊗ I₃)ᵀ K_e (W ⊗ I₃), rotated as a whole. Returns the element's index. InputError on sizes,
  /// non-finite weights or nodes outside the pattern.
  int add_embedded(const FemModel& fem, int e, ConstRef<MatX> W, const std::vector<int>& nodes);

  int elements() const { return static_cast<int>(offset_.size()) - 1; }
  size_t accumulator_size() const { return blocks_.accumulator_size(); }
  /// acc := zeros (allocates only when acc was not sized yet).
  void clear(std::vector<double>& acc) const { blocks_.clear(acc); }

  /// For nodal displacements d (3 × pattern nodes, node-major): every element's rotation R_e,
  /// acc += R_e K_e R_eᵀ (node blocks, see RotatedBlockAssembler) and f += R_e M̃_e sym(I − R_e).
  /// The caller completes the force with f −= K⁺ d once the tangent is written. R (optional):
  /// elements() rotations out.
  void evaluate(const double* d, double* acc, double* f, Mat3* R = nullptr) const;
  /// values := the accumulated tangent on the pattern (upper triangle mirrored).
  void write(const double* acc, double* values) const { blocks_.write(acc, values); }
  /// write()'s map: per pattern value, its accumulator entry (for callers that fuse the copy).
  const std::vector<int>& value_sources() const { return blocks_.value_sources(); }

  /// Use the AVX2 block kernel when the processor has one (default true).
  void use_simd(bool on) { blocks_.use_simd(on); }

 private:
  int add(const HexRestData& rest, RotationMethod method, const Matrix83d& X, ConstRef<MatX> W,
          const std::vector<int>& nodes, ConstRef<MatX> K);

  RotatedBlockAssembler blocks_;
  std::vector<int> offset_{0};  // element e's node entries: [offset_[e], offset_[e+1])
  std::vector<int> node_;       // per node entry: 3 × pattern node
  std::vector<double> h_;       // per node entry: h_i (3)
  std::vector<double> m_;       // per node entry: M̃_i, 3 × 6 column-major (18)
  struct Frame {
    Mat3 E0, R0;  // rest mean edges and Gram-Schmidt frame (RotationMethod::large)
    RotationMethod method;
  };
  std::vector<Frame> frame_;  // per element
};

}  // namespace hyplan
