#pragma once
/// @file corotational_hex.hpp
/// The 8-node trilinear hexahedron with 2×2×2 Gauss quadrature, and its co-rotational
/// linear-elastic force and stiffness (paper §II; DESIGN.md §2).
///
/// Sign convention: "stiffness" K⁺ means −∂f/∂x (symmetric positive semidefinite at rest), so
/// the paper's K = ∂f/∂x is −K⁺. Element vectors are 24-long, node-major: [x0 y0 z0 x1 ...].
///
/// Co-rotation: the element rotation R comes from the current shape relative to the rest shape.
///  - polar: R = polar factor of F = E·E₀⁻¹, E and E₀ the current and rest mean-edge matrices
///    (columns: the mean of the four edges along ξ, η, ζ), i.e. F at the element centre;
///  - large: Gram-Schmidt frames of the ξ and η mean edges, R = R(E)·R(E₀)ᵀ (cheaper).
/// Force f_e = −R K_e (Rᵀ x_e − X_e). The tangent used by the solvers is K⁺_e ≈ R K_e Rᵀ: the
/// ∂R/∂x term is dropped (as SOFA does) because it is non-symmetric and would forbid CHOLMOD's
/// LLᵀ. corotational_stiffness_exact() keeps it (polar only) and the tests check it against
/// finite differences; at undeformed (rigidly moved) states both coincide.

#include "hyplan/core/types.hpp"
#include "hyplan/fem/material.hpp"

namespace hyplan {

using Matrix24d = Eigen::Matrix<double, 24, 24>;
using Vector24d = Eigen::Matrix<double, 24, 1>;
using Matrix83d = Eigen::Matrix<double, 8, 3>;  ///< 8 node positions, one per row
using Matrix8d = Eigen::Matrix<double, 8, 8>;

enum class RotationMethod { polar, large };
const char* to_string(RotationMethod m);

/// Element data that depend only on the rest shape up to a translation (shared between
/// identical elements).
struct HexRestData {
  Matrix24d K;     ///< rest stiffness K_e [N/m] (2×2×2 Gauss)
  Matrix8d M;      ///< consistent scalar mass ρ∫N_a N_b [kg] (×I₃ per node pair)
  Mat3 E0;         ///< rest mean-edge matrix
  Mat3 E0_inv;     ///< its inverse
  Mat3 R0_large;   ///< Gram-Schmidt frame of the rest shape (for RotationMethod::large)
  double volume;   ///< [m³]
};

/// Shape-function gradients dN/dξ (8×3) at natural point (ξ,η,ζ).
Matrix83d hex_shape_gradients(double xi, double eta, double zeta);
/// Jacobian determinants of the map ξ → X at the 8 Gauss points and at the centre (9 values).
Eigen::Matrix<double, 9, 1> hex_jacobian_determinants(const Matrix83d& X);

/// Rest data of an element with rest node positions X. Throws InputError if the element is
/// inverted or degenerate.
HexRestData hex_rest_data(const Matrix83d& X, const Material& material);

/// Mean-edge matrix E of node positions x (columns along ξ, η, ζ).
Mat3 hex_mean_edges(const Matrix83d& x);
/// Element rotation of the current positions x.
Mat3 hex_rotation(const HexRestData& rest, const Matrix83d& x, RotationMethod method);
/// The rotation R of the polar decomposition F = R S (det F > 0: Higham's scaled Newton iteration;
/// otherwise, or if it stalls, from the SVD, always a proper rotation).
Mat3 polar_rotation(const Mat3& F);
/// R[e] = polar_rotation(F[e]) for e < count, the same bits, four at a time with AVX2 where the
/// processor has it.
void polar_rotations(const Mat3* F, int count, Mat3* R);
/// Element rotation from the centre deformation gradient F = E·E₀⁻¹ (polar: polar factor of F;
/// large: Gram-Schmidt frame of E = F·E₀ against the rest frame R₀ = HexRestData::R0_large).
/// hex_rotation() is this with F taken from node positions.
Mat3 rotation_from_gradient(const Mat3& F, const Mat3& E0, const Mat3& R0_large, RotationMethod method);
/// Internal force f_e = −R K_e (Rᵀ x − X) [N]; X the rest positions.
Vector24d corotational_force(const HexRestData& rest, const Matrix83d& X, const Matrix83d& x,
                             const Mat3& R);
/// Solver tangent K⁺_e = R K_e Rᵀ (drops ∂R/∂x; symmetric PSD).
Matrix24d corotational_stiffness(const HexRestData& rest, const Mat3& R);
/// Exact −∂f_e/∂x including the ∂R/∂x term of the polar rotation (non-symmetric in general).
Matrix24d corotational_stiffness_exact(const HexRestData& rest, const Matrix83d& X,
                                       const Matrix83d& x);
/// Co-rotational strain energy ½ uᵀ K_e u with u = Rᵀx − X [J].
double corotational_energy(const HexRestData& rest, const Matrix83d& X, const Matrix83d& x,
                           const Mat3& R);

}  // namespace hyplan
