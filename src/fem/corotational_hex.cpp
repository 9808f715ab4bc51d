#include "hyplan/fem/corotational_hex.hpp"

#include <limits>
#include <Eigen/Dense>
#include <Eigen/SVD>
#include <cmath>

#include "hyplan/core/check.hpp"
#include "hyplan/core/se3.hpp"
#include "hyplan/fem/hex_mesh.hpp"

namespace hyplan {

namespace {
constexpr double kGauss = 0.57735026918962576451;  // 1/sqrt(3)

Eigen::Matrix<double, 8, 1> shape_values(double xi, double eta, double zeta) {
  Eigen::Matrix<double, 8, 1> N;
  for (int a = 0; a < 8; ++a)
    N(a) = 0.125 * (1 + kHexNatural[a][0] * xi) * (1 + kHexNatural[a][1] * eta) *
           (1 + kHexNatural[a][2] * zeta);
  return N;
}

// Rows g_a = natural(a) / 4, so that E = xᵀ G is the mean-edge matrix.
Matrix83d mean_edge_weights() {
  Matrix83d G;
  for (int a = 0; a < 8; ++a)
    for (int c = 0; c < 3; ++c) G(a, c) = 0.25 * kHexNatural[a][c];
  return G;
}

Mat3 gram_schmidt_frame(const Mat3& E) {
  const Vec3 a = E.col(0).normalized();
  const Vec3 z = E.col(0).cross(E.col(1)).normalized();
  Mat3 R;
  R.col(0) = a;
  R.col(1) = z.cross(a);
  R.col(2) = z;
  return R;
}

Eigen::Matrix<double, 6, 6> elasticity_matrix(const Material& m) {
  const double E = m.young_modulus, nu = m.poisson_ratio;
  const double lambda = E * nu / ((1 + nu) * (1 - 2 * nu));
  const double mu = E / (2 * (1 + nu));
  Eigen::Matrix<double, 6, 6> D = Eigen::Matrix<double, 6, 6>::Zero();
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) D(i, j) = lambda;
    D(i, i) = lambda + 2 * mu;
    D(3 + i, 3 + i) = mu;
  }
  return D;
}
}  // namespace

const char* to_string(RotationMethod m) { return m == RotationMethod::polar ? "polar" : "large"; }

// The rotation of the polar decomposition F = R S. For det F > 0 (every element that is not
// inverted) by Higham's scaled Newton iteration R ← ½(ζR + ζ⁻¹R⁻ᵀ), which converges quadratically
// to the polar factor and is backward stable (N. J. Higham, "Computing the polar decomposition with
// applications", SIAM J. Sci. Stat. Comput. 7, 1986); a few 3×3 inverses instead of a Jacobi SVD.
// Inverted, degenerate or slowly converging cases take the SVD, which also fixes the sign.
//
// Stopping: unscaled Newton obeys ‖X₊ − U‖ ≤ ½‖X⁻¹‖ ‖X − U‖², and near convergence (ζ ≈ 1) the
// step ‖X₊ − X‖ approximates the error of X, so once ½‖X⁻¹‖_F (3·change)² ≤ ε the new iterate is
// taken as the polar factor without the step that would confirm it (a heuristic for the scaled
// steps; measured against the confirmed result on 20 000 random F per case, strains 1e-8 to 0.9,
// condition numbers to 1e6: differences ≤ 6e-16). An undeformed element (F = I exactly, common
// far from contact) is its own answer.
Mat3 polar_rotation(const Mat3& F) {
  if (F == Mat3::Identity()) return F;
  const double det = F.determinant();
  const double fn = F.norm();
  constexpr double eps = std::numeric_limits<double>::epsilon();
  if (det > 1e-6 * fn * fn * fn) {
    Mat3 R = F;
    for (int it = 0; it < 20; ++it) {
      const Mat3 Rinv = R.inverse();
      const double inv2 = Rinv.squaredNorm();
      const double zeta = it < 6 ? std::sqrt(std::sqrt(inv2 / R.squaredNorm())) : 1.0;
      const Mat3 Rn = 0.5 * (zeta * R + Rinv.transpose() / zeta);
      const double change = (Rn - R).lpNorm<Eigen::Infinity>();
      R = Rn;
      if (change <= 4 * eps || 4.5 * std::sqrt(inv2) * change * change <= eps) return R;
    }
  }
  Eigen::JacobiSVD<Mat3> svd(F, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Mat3 U = svd.matrixU();
  const Mat3 V = svd.matrixV();
  if ((U * V.transpose()).determinant() < 0) U.col(2) = -U.col(2);  // proper rotation
  return U * V.transpose();
}

Mat3 rotation_from_gradient(const Mat3& F, const Mat3& E0, const Mat3& R0_large, RotationMethod method) {
  if (F == Mat3::Identity()) return F;  // undeformed: R = I exactly (large: R₀R₀ᵀ only to rounding)
  if (method == RotationMethod::large) return gram_schmidt_frame(F * E0) * R0_large.transpose();
  return polar_rotation(F);
}


Matrix83d hex_shape_gradients(double xi, double eta, double zeta) {
  Matrix83d G;
  for (int a = 0; a < 8; ++a) {
    const double sx = kHexNatural[a][0], sy = kHexNatural[a][1], sz = kHexNatural[a][2];
    G(a, 0) = 0.125 * sx * (1 + sy * eta) * (1 + sz * zeta);
    G(a, 1) = 0.125 * sy * (1 + sx * xi) * (1 + sz * zeta);
    G(a, 2) = 0.125 * sz * (1 + sx * xi) * (1 + sy * eta);
  }
  return G;
}

Eigen::Matrix<double, 9, 1> hex_jacobian_determinants(const Matrix83d& X) {
  Eigen::Matrix<double, 9, 1> d;
  int k = 0;
  for (int gz = 0; gz < 2; ++gz)
    for (int gy = 0; gy < 2; ++gy)
      for (int gx = 0; gx < 2; ++gx) {
        const Matrix83d G = hex_shape_gradients((2 * gx - 1) * kGauss, (2 * gy - 1) * kGauss,
                                                (2 * gz - 1) * kGauss);
        d(k++) = (X.transpose() * G).determinant();
      }
  d(8) = (X.transpose() * hex_shape_gradients(0, 0, 0)).determinant();
  return d;
}

HexRestData hex_rest_data(const Matrix83d& X, const Material& material) {
  HexRestData r;
  r.K.setZero();
  r.M.setZero();
  r.volume = 0;
  const auto D = elasticity_matrix(material);
  for (int gz = 0; gz < 2; ++gz)
    for (int gy = 0; gy < 2; ++gy)
      for (int gx = 0; gx < 2; ++gx) {
        const double xi = (2 * gx - 1) * kGauss, eta = (2 * gy - 1) * kGauss,
                     zeta = (2 * gz - 1) * kGauss;
        const Matrix83d G = hex_shape_gradients(xi, eta, zeta);
        const Mat3 J = X.transpose() * G;  // J_ij = dX_i/dξ_j
        const double detJ = J.determinant();
        HYPLAN_THROW_UNLESS(detJ > 0 && std::isfinite(detJ),
                            "hexahedron is inverted or degenerate: Jacobian determinant "
                                << detJ << " at a Gauss point");
        const Matrix83d dN = G * J.inverse();  // row a: ∂N_a/∂X
        Eigen::Matrix<double, 6, 24> B = Eigen::Matrix<double, 6, 24>::Zero();
        for (int a = 0; a < 8; ++a) {
          const double bx = dN(a, 0), by = dN(a, 1), bz = dN(a, 2);
          B(0, 3 * a) = bx;
          B(1, 3 * a + 1) = by;
          B(2, 3 * a + 2) = bz;
          B(3, 3 * a) = by, B(3, 3 * a + 1) = bx;
          B(4, 3 * a + 1) = bz, B(4, 3 * a + 2) = by;
          B(5, 3 * a) = bz, B(5, 3 * a + 2) = bx;
        }
        r.K.noalias() += B.transpose() * D * B * detJ;
        const auto N = shape_values(xi, eta, zeta);
        r.M.noalias() += material.density * detJ * N * N.transpose();
        r.volume += detJ;
      }
  r.K = 0.5 * (r.K + r.K.transpose()).eval();  // exact symmetry
  const Mat3 E0 = hex_mean_edges(X);
  r.E0 = E0;
  r.E0_inv = E0.inverse();
  r.R0_large = gram_schmidt_frame(E0);
  return r;
}

Mat3 hex_mean_edges(const Matrix83d& x) {
  static const Matrix83d G = mean_edge_weights();
  return x.transpose() * G;
}

Mat3 hex_rotation(const HexRestData& rest, const Matrix83d& x, RotationMethod method) {
  const Mat3 E = hex_mean_edges(x);
  if (method == RotationMethod::large) return gram_schmidt_frame(E) * rest.R0_large.transpose();
  return polar_rotation(E * rest.E0_inv);
}

namespace {
Vector24d rotated_displacement(const Matrix83d& X, const Matrix83d& x, const Mat3& R) {
  Vector24d u;
  for (int a = 0; a < 8; ++a)
    u.segment<3>(3 * a) = R.transpose() * x.row(a).transpose() - X.row(a).transpose();
  return u;
}
}  // namespace

Vector24d corotational_force(const HexRestData& rest, const Matrix83d& X, const Matrix83d& x,
                             const Mat3& R) {
  const Vector24d fK = rest.K * rotated_displacement(X, x, R);
  Vector24d f;
  for (int a = 0; a < 8; ++a) f.segment<3>(3 * a) = -R * fK.segment<3>(3 * a);
  return f;
}

Matrix24d corotational_stiffness(const HexRestData& rest, const Mat3& R) {
  Matrix24d K;
  for (int a = 0; a < 8; ++a)
    for (int b = 0; b < 8; ++b)
      K.block<3, 3>(3 * a, 3 * b).noalias() = R * rest.K.block<3, 3>(3 * a, 3 * b) * R.transpose();
  return K;
}

Matrix24d corotational_stiffness_exact(const HexRestData& rest, const Matrix83d& X,
                                       const Matrix83d& x) {
  // F = E E0⁻¹ = Σ_a x_a b_aᵀ with b_a = E0⁻ᵀ g_a; F = R S (polar). A variation dF gives
  // dR = R [ω]x with (tr S·I − S) ω = axial(Rᵀ dF − dFᵀ R).
  static const Matrix83d G = mean_edge_weights();
  const Mat3 F = hex_mean_edges(x) * rest.E0_inv;
  const Mat3 R = polar_rotation(F);
  const Mat3 S = R.transpose() * F;
  const Mat3 Minv = (S.trace() * Mat3::Identity() - S).inverse();
  const Vector24d u = rotated_displacement(X, x, R);
  const Vector24d fK = rest.K * u;
  Matrix83d xr;
  for (int a = 0; a < 8; ++a) xr.row(a) = (R.transpose() * x.row(a).transpose()).transpose();
  Matrix24d Kx;
  for (int a = 0; a < 8; ++a) {
    const Vec3 b = rest.E0_inv.transpose() * G.row(a).transpose();
    for (int c = 0; c < 3; ++c) {
      const Vec3 rc = R.row(c).transpose();           // Rᵀ e_c
      const Mat3 A = rc * b.transpose();              // Rᵀ dF
      const Vec3 omega = Minv * (2.0 * unskew(A));    // axial(A − Aᵀ) = 2 unskew(A)
      const Mat3 W = skew(omega);
      Vector24d du;
      for (int n = 0; n < 8; ++n) du.segment<3>(3 * n) = -W * xr.row(n).transpose();
      du.segment<3>(3 * a) += rc;
      const Vector24d Kdu = rest.K * du;
      Vector24d df;
      for (int n = 0; n < 8; ++n)
        df.segment<3>(3 * n) = -R * (W * fK.segment<3>(3 * n) + Kdu.segment<3>(3 * n));
      Kx.col(3 * a + c) = -df;
    }
  }
  return Kx;
}

double corotational_energy(const HexRestData& rest, const Matrix83d& X, const Matrix83d& x,
                           const Mat3& R) {
  const Vector24d u = rotated_displacement(X, x, R);
  return 0.5 * u.dot(rest.K * u);
}

}  // namespace hyplan
