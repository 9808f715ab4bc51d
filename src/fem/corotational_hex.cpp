#include "hyplan/fem/corotational_hex.hpp"

#include <algorithm>
#include <limits>
#include <Eigen/Dense>
#include <Eigen/SVD>
#include <cmath>

#if defined(__x86_64__)
#include <immintrin.h>
#endif

#include "hyplan/core/check.hpp"
#include "hyplan/core/cpu.hpp"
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
namespace {
constexpr double kEps = std::numeric_limits<double>::epsilon();

// The scaled Newton iteration on 3 × 3 matrices as plain arithmetic in a fixed order (column-major
// a[r + 3c]), so that the four-lane AVX2 version below (polar_rotations) computes each lane with
// the same operations in the same order and gets the same bits. This file is compiled with
// -ffp-contract=off (CMakeLists.txt), so that no multiply-add is ever fused in either.
struct Polar3 {
  // signed cofactor (i, j) = a(i+1, j+1) a(i+2, j+2) − a(i+1, j+2) a(i+2, j+1), indices mod 3
  static double cof(const double* a, int i, int j) {
    const int i1 = (i + 1) % 3, i2 = (i + 2) % 3, j1 = (j + 1) % 3, j2 = (j + 2) % 3;
    return a[i1 + 3 * j1] * a[i2 + 3 * j2] - a[i1 + 3 * j2] * a[i2 + 3 * j1];
  }
  static double det(const double* a) {
    return a[0] * cof(a, 0, 0) + a[3] * cof(a, 0, 1) + a[6] * cof(a, 0, 2);
  }
  static double sqnorm(const double* a) {
    double s = 0;
    for (int k = 0; k < 9; ++k) s += a[k] * a[k];
    return s;
  }
};

// The iteration from R = F (det F > 0); false when it has not converged in 20 steps.
bool polar_newton(const double* F, double* R) {
  for (int k = 0; k < 9; ++k) R[k] = F[k];
  for (int it = 0; it < 20; ++it) {
    // R⁻ᵀ = cofactor matrix / det
    double C[9];
    for (int j = 0; j < 3; ++j)
      for (int i = 0; i < 3; ++i) C[i + 3 * j] = Polar3::cof(R, i, j);
    const double inv_det = 1.0 / (R[0] * C[0] + R[3] * C[3] + R[6] * C[6]);
    for (int k = 0; k < 9; ++k) C[k] *= inv_det;
    const double inv2 = Polar3::sqnorm(C);  // ‖R⁻¹‖²_F
    const double zeta = it < 6 ? std::sqrt(std::sqrt(inv2 / Polar3::sqnorm(R))) : 1.0;
    double change = 0;
    for (int k = 0; k < 9; ++k) {
      const double rn = 0.5 * (zeta * R[k] + C[k] / zeta);
      const double x = std::abs(rn - R[k]);
      if (std::isnan(x) || x > change) change = x;  // the largest step, NaN once any step is NaN
      R[k] = rn;
    }
    if (change <= 4 * kEps || 4.5 * std::sqrt(inv2) * change * change <= kEps) return true;
  }
  return false;
}

Mat3 polar_by_svd(const Mat3& F) {
  // a non-finite F has no rotation: NaN, which the callers' finiteness checks then report (Eigen's
  // SVD leaves U and V unset for such input: reading them would return whatever was in memory)
  if (!F.allFinite()) return Mat3::Constant(std::numeric_limits<double>::quiet_NaN());
  Eigen::JacobiSVD<Mat3> svd(F, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Mat3 U = svd.matrixU();
  const Mat3 V = svd.matrixV();
  if ((U * V.transpose()).determinant() < 0) U.col(2) = -U.col(2);  // proper rotation
  return U * V.transpose();
}

// det F > 1e-6 ‖F‖³_F: the iteration's domain
bool newton_domain(const double* F) {
  const double fn = std::sqrt(Polar3::sqnorm(F));
  return Polar3::det(F) > 1e-6 * fn * fn * fn;
}

#if defined(__x86_64__)
// Four polar rotations at once, lane l the matrix F[l]: exactly polar_newton's operations per
// lane (AVX2 without FMA). A lane that has converged keeps its R while the others go on. Returns
// the mask of lanes that converged (bit l).
__attribute__((target("avx2"))) int polar_newton4(const double* const F[4], double* const R[4]) {
  __m256d r[9];
  for (int k = 0; k < 9; ++k) r[k] = _mm256_setr_pd(F[0][k], F[1][k], F[2][k], F[3][k]);
  const __m256d half = _mm256_set1_pd(0.5), one = _mm256_set1_pd(1.0), four_eps = _mm256_set1_pd(4 * kEps),
                eps = _mm256_set1_pd(kEps), c45 = _mm256_set1_pd(4.5);
  const __m256d abs_mask = _mm256_castsi256_pd(_mm256_set1_epi64x(0x7fffffffffffffffLL));
  __m256d done = _mm256_setzero_pd();  // all-ones in converged lanes
  for (int it = 0; it < 20; ++it) {
    __m256d c[9];
    for (int j = 0; j < 3; ++j)
      for (int i = 0; i < 3; ++i) {
        const int i1 = (i + 1) % 3, i2 = (i + 2) % 3, j1 = (j + 1) % 3, j2 = (j + 2) % 3;
        c[i + 3 * j] = _mm256_sub_pd(_mm256_mul_pd(r[i1 + 3 * j1], r[i2 + 3 * j2]),
                                     _mm256_mul_pd(r[i1 + 3 * j2], r[i2 + 3 * j1]));
      }
    const __m256d det = _mm256_add_pd(_mm256_add_pd(_mm256_mul_pd(r[0], c[0]), _mm256_mul_pd(r[3], c[3])),
                                      _mm256_mul_pd(r[6], c[6]));
    const __m256d inv_det = _mm256_div_pd(one, det);
    __m256d inv2 = _mm256_setzero_pd(), rr = _mm256_setzero_pd();
    for (int k = 0; k < 9; ++k) {
      c[k] = _mm256_mul_pd(c[k], inv_det);
      inv2 = _mm256_add_pd(inv2, _mm256_mul_pd(c[k], c[k]));
    }
    for (int k = 0; k < 9; ++k) rr = _mm256_add_pd(rr, _mm256_mul_pd(r[k], r[k]));
    const __m256d zeta = it < 6 ? _mm256_sqrt_pd(_mm256_sqrt_pd(_mm256_div_pd(inv2, rr))) : one;
    __m256d change = _mm256_setzero_pd();
    for (int k = 0; k < 9; ++k) {
      const __m256d rn = _mm256_mul_pd(half, _mm256_add_pd(_mm256_mul_pd(zeta, r[k]), _mm256_div_pd(c[k], zeta)));
      // change = x where x is NaN or x > change (polar_newton's update: a NaN sticks)
      const __m256d x = _mm256_and_pd(_mm256_sub_pd(rn, r[k]), abs_mask);
      change = _mm256_blendv_pd(change, x, _mm256_or_pd(_mm256_cmp_pd(x, x, _CMP_UNORD_Q), _mm256_cmp_pd(x, change, _CMP_GT_OQ)));
      r[k] = _mm256_blendv_pd(rn, r[k], done);
    }
    const __m256d quad = _mm256_mul_pd(_mm256_mul_pd(_mm256_mul_pd(c45, _mm256_sqrt_pd(inv2)), change), change);
    const __m256d conv = _mm256_or_pd(_mm256_cmp_pd(change, four_eps, _CMP_LE_OQ), _mm256_cmp_pd(quad, eps, _CMP_LE_OQ));
    done = _mm256_or_pd(done, conv);
    if (_mm256_movemask_pd(done) == 0xF) break;
  }
  alignas(32) double out[4];
  for (int k = 0; k < 9; ++k) {
    _mm256_store_pd(out, r[k]);
    for (int l = 0; l < 4; ++l) R[l][k] = out[l];
  }
  return _mm256_movemask_pd(done);
}
#endif
}  // namespace

Mat3 polar_rotation(const Mat3& F) {
  if (F == Mat3::Identity()) return F;
  if (newton_domain(F.data())) {
    Mat3 R;
    if (polar_newton(F.data(), R.data())) return R;
  }
  return polar_by_svd(F);
}

void polar_rotations(const Mat3* F, int count, Mat3* R) {
  int e = 0;
#if defined(__x86_64__)
  if (cpu_has_avx2_fma()) {
    // lanes of four matrices that are all in the iteration's domain and not the identity; any
    // other matrix, and a lane that did not converge, takes the scalar path (the same answer)
    int lane[4], n = 0;
    auto flush = [&] {
      const double* Fp[4];
      double* Rp[4];
      for (int l = 0; l < 4; ++l) {
        Fp[l] = F[lane[l < n ? l : 0]].data();
        Rp[l] = R[lane[l < n ? l : 0]].data();
      }
      // a short lane set repeats its first matrix: written twice with the same values
      const int ok = polar_newton4(Fp, Rp);
      for (int l = 0; l < n; ++l)
        if (!(ok >> l & 1)) R[lane[l]] = polar_by_svd(F[lane[l]]);
      n = 0;
    };
    for (; e < count; ++e) {
      if (F[e] == Mat3::Identity()) {
        R[e] = F[e];
      } else if (!newton_domain(F[e].data())) {
        R[e] = polar_by_svd(F[e]);
      } else {
        lane[n++] = e;
        if (n == 4) flush();
      }
    }
    if (n > 0) flush();
    return;
  }
#endif
  for (; e < count; ++e) R[e] = polar_rotation(F[e]);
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
