// Element-level checks of the co-rotational hexahedron: finite differences, rigid-motion
// invariance, the patch test, mass and rest-stiffness properties.
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <Eigen/SVD>
#include <random>

#include "hyplan/core/check.hpp"
#include "hyplan/core/se3.hpp"
#include "hyplan/fem/corotational_hex.hpp"
#include "hyplan/fem/hex_mesh.hpp"

using namespace hyplan;

namespace {
// A general (non-box) hexahedron: a unit-ish brick with every node jittered.
Matrix83d random_hex(std::mt19937& g, double size = 0.01) {
  std::uniform_real_distribution<double> u(-0.15, 0.15);
  Matrix83d X;
  for (int a = 0; a < 8; ++a)
    for (int c = 0; c < 3; ++c) X(a, c) = size * (0.5 * (kHexNatural[a][c] + 1) + u(g));
  return X;
}

Matrix83d deform(const Matrix83d& X, const Mat3& R, const Vec3& t, double strain, std::mt19937& g) {
  std::uniform_real_distribution<double> u(-1, 1);
  const double size = (X.colwise().maxCoeff() - X.colwise().minCoeff()).maxCoeff();
  Matrix83d x;
  for (int a = 0; a < 8; ++a) {
    const Vec3 d(u(g), u(g), u(g));
    x.row(a) = (R * (X.row(a).transpose() + strain * size * d) + t).transpose();
  }
  return x;
}

Vector24d flat(const Matrix83d& x) {
  Vector24d v;
  for (int a = 0; a < 8; ++a) v.segment<3>(3 * a) = x.row(a).transpose();
  return v;
}

Vector24d force_at(const HexRestData& r, const Matrix83d& X, const Matrix83d& x, RotationMethod m) {
  return corotational_force(r, X, x, hex_rotation(r, x, m));
}

const Material kMat{1e6, 0.3, 1000.0};
}  // namespace

TEST(CorotationalHex, ExactTangentMatchesFiniteDifferences) {
  std::mt19937 g(11);
  std::uniform_real_distribution<double> u(-1, 1);
  double worst = 0;
  for (int trial = 0; trial < 40; ++trial) {
    const Matrix83d X = random_hex(g);
    const HexRestData r = hex_rest_data(X, kMat);
    // small and large rotations, strains from 0.1 % to 10 %
    const double angle = trial % 2 ? 0.05 : 2.5;
    const Mat3 R = so3_exp(angle * Vec3(u(g), u(g), u(g)).normalized());
    const Matrix83d x = deform(X, R, Vec3(u(g), u(g), u(g)) * 0.01, trial % 4 < 2 ? 1e-3 : 0.1, g);
    const Matrix24d K = corotational_stiffness_exact(r, X, x);
    Matrix24d Kfd;
    const double h = 1e-7 * 0.01;
    for (int j = 0; j < 24; ++j) {
      Matrix83d xp = x, xm = x;
      xp(j / 3, j % 3) += h;
      xm(j / 3, j % 3) -= h;
      Kfd.col(j) = -(force_at(r, X, xp, RotationMethod::polar) -
                     force_at(r, X, xm, RotationMethod::polar)) / (2 * h);
    }
    const double rel = (K - Kfd).norm() / Kfd.norm();
    worst = std::max(worst, rel);
    EXPECT_LE(rel, 1e-6) << "trial " << trial;
  }
  std::printf("  worst relative FD error of the exact polar tangent: %.2e\n", worst);
}

TEST(CorotationalHex, SolverTangentEqualsExactAtRigidlyMovedStates) {
  // R K Rᵀ drops only the ∂R/∂x term, which vanishes where the element is undeformed.
  std::mt19937 g(12);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int trial = 0; trial < 10; ++trial) {
    const Matrix83d X = random_hex(g);
    const HexRestData r = hex_rest_data(X, kMat);
    const Mat3 R = so3_exp(3.0 * Vec3(u(g), u(g), u(g)).normalized());
    const Matrix83d x = deform(X, R, Vec3(u(g), u(g), u(g)), 0.0, g);
    const Matrix24d Ke = corotational_stiffness(r, hex_rotation(r, x, RotationMethod::polar));
    const Matrix24d Kx = corotational_stiffness_exact(r, X, x);
    EXPECT_LE((Ke - Kx).norm(), 1e-9 * Kx.norm());
    // and the large-rotation variant's tangent matches finite differences there too
    const Matrix24d Kl = corotational_stiffness(r, hex_rotation(r, x, RotationMethod::large));
    Matrix24d Kfd;
    const double h = 1e-9;
    for (int j = 0; j < 24; ++j) {
      Matrix83d xp = x, xm = x;
      xp(j / 3, j % 3) += h;
      xm(j / 3, j % 3) -= h;
      Kfd.col(j) = -(force_at(r, X, xp, RotationMethod::large) -
                     force_at(r, X, xm, RotationMethod::large)) / (2 * h);
    }
    EXPECT_LE((Kl - Kfd).norm(), 1e-6 * Kfd.norm());
  }
}

TEST(CorotationalHex, RigidMotionGivesZeroForce) {
  std::mt19937 g(13);
  std::uniform_real_distribution<double> u(-1, 1);
  for (RotationMethod m : {RotationMethod::polar, RotationMethod::large}) {
    for (int trial = 0; trial < 50; ++trial) {
      const Matrix83d X = random_hex(g);
      const HexRestData r = hex_rest_data(X, kMat);
      const double angle = M_PI * std::abs(u(g));  // any angle up to pi
      const Mat3 R = so3_exp(angle * Vec3(u(g), u(g), u(g)).normalized());
      const Matrix83d x = deform(X, R, Vec3(u(g), u(g), u(g)), 0.0, g);
      const Vector24d f = force_at(r, X, x, m);
      // relative to the force of a 1 % strain of the same element
      const double scale = (r.K * flat(X) * 0.01).norm();
      EXPECT_LE(f.norm(), 1e-9 * scale) << to_string(m) << " angle " << angle;
      EXPECT_LE((hex_rotation(r, x, m) - R).norm(), 1e-9);
    }
  }
}

TEST(CorotationalHex, RestStiffnessPropertiesAndPatchTest) {
  std::mt19937 g(14);
  const Matrix83d X = random_hex(g);
  const HexRestData r = hex_rest_data(X, kMat);
  Eigen::SelfAdjointEigenSolver<Matrix24d> es(r.K);
  // 6 rigid-body zero modes, 18 positive (full integration: no hourglass modes)
  const double kmax = es.eigenvalues().maxCoeff();
  int zero = 0;
  for (int i = 0; i < 24; ++i) zero += std::abs(es.eigenvalues()(i)) < 1e-10 * kmax;
  EXPECT_EQ(zero, 6);
  EXPECT_GT(es.eigenvalues()(6), 1e-6 * kmax);
  // patch test: a linear displacement field u = G X + c gives the uniform stress σ = D ε(G),
  // whose nodal forces are the exact surface tractions; for one element f = K u must equal
  // ∫ Bᵀ σ — check that K reproduces the uniform strain energy ½ ε:σ V
  Mat3 G;
  G << 1e-3, 2e-4, -3e-4, 5e-4, -2e-3, 1e-4, 0, 7e-4, 1.5e-3;
  Vector24d u;
  for (int a = 0; a < 8; ++a) u.segment<3>(3 * a) = G * X.row(a).transpose() + Vec3(1, 2, 3) * 1e-3;
  const Mat3 eps = 0.5 * (G + G.transpose());
  const double E = kMat.young_modulus, nu = kMat.poisson_ratio;
  const double lambda = E * nu / ((1 + nu) * (1 - 2 * nu)), mu = E / (2 * (1 + nu));
  const Mat3 sigma = lambda * eps.trace() * Mat3::Identity() + 2 * mu * eps;
  const double energy = 0.5 * (eps.cwiseProduct(sigma)).sum() * r.volume;
  EXPECT_NEAR(0.5 * u.dot(r.K * u), energy, 1e-10 * energy);
}

TEST(CorotationalHex, MassIntegratesDensityTimesVolume) {
  std::mt19937 g(15);
  const Matrix83d X = random_hex(g);
  const HexRestData r = hex_rest_data(X, kMat);
  EXPECT_NEAR(r.M.sum(), kMat.density * r.volume, 1e-12 * kMat.density * r.volume);
  // volume of the trilinear hex equals the divergence-theorem volume of its (bilinear) faces;
  // for an affine image of the cube it is |det A| · 8 — check on a sheared brick
  Mat3 A;
  A << 0.02, 0.003, 0, 0, 0.01, 0.002, 0.001, 0, 0.015;
  Matrix83d Y;
  for (int a = 0; a < 8; ++a)
    Y.row(a) = (A * Vec3(kHexNatural[a][0], kHexNatural[a][1], kHexNatural[a][2])).transpose();
  EXPECT_NEAR(hex_rest_data(Y, kMat).volume, 8 * A.determinant(), 1e-15);
}

TEST(CorotationalHex, InvertedAndDegenerateElementsAreRejected) {
  std::mt19937 g(16);
  Matrix83d X = random_hex(g);
  Matrix83d inv = X;
  inv.row(6) = X.row(0) - 0.5 * (X.row(6) - X.row(0));  // node 6 pulled through the element
  EXPECT_THROW(hex_rest_data(inv, kMat), InputError);
  Matrix83d flat_hex = X;
  flat_hex.col(2).setZero();
  EXPECT_THROW(hex_rest_data(flat_hex, kMat), InputError);
}

// The polar rotation (scaled Newton for det F > 0, SVD otherwise) against the polar factor
// U Vᵀ of an SVD computed here: affine deformations x = F X of a random element give exactly
// E E₀⁻¹ = F, so hex_rotation must return polar(F). Checked for stretched, sheared, nearly
// singular and inverted F; every result is a proper rotation and, when det F > 0, RᵀF is the
// symmetric positive definite factor.
TEST(CorotationalHex, PolarRotationIsThePolarFactor) {
  std::mt19937 g(11);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Material mat;
  mat.young_modulus = 1e5;
  mat.poisson_ratio = 0.3;
  mat.density = 1000;
  const Matrix83d X = random_hex(g);
  const HexRestData rest = hex_rest_data(X, mat);
  double worst = 0;
  for (int trial = 0; trial < 400; ++trial) {
    Mat3 F;
    const int kind = trial % 5;
    const Mat3 Q = so3_exp(Vec3(3.0 * u(g), 3.0 * u(g), 3.0 * u(g)));
    if (kind == 0) F = Q * (Mat3::Identity() + 0.05 * Mat3::NullaryExpr([&] { return u(g); }));
    if (kind == 1) F = Q * Vec3(1.5 + u(g), 1.0 + 0.5 * u(g), 0.6 + 0.3 * u(g)).asDiagonal();
    if (kind == 2) F = Q * Vec3(1.0, 1.0, 1e-4 * (1.5 + u(g))).asDiagonal();  // nearly flat
    if (kind == 3) F = Q * Vec3(1.0, 1.0 + 0.2 * u(g), -0.5).asDiagonal();     // inverted
    if (kind == 4) F = Q * Vec3(1.0, 1.0, 1e-9 * (1.5 + u(g))).asDiagonal();  // below the Newton threshold
    Matrix83d x;
    for (int a = 0; a < 8; ++a) x.row(a) = (F * X.row(a).transpose()).transpose();
    const Mat3 R = hex_rotation(rest, x, RotationMethod::polar);
    EXPECT_LT((R.transpose() * R - Mat3::Identity()).norm(), 1e-13) << trial;
    EXPECT_NEAR(R.determinant(), 1.0, 1e-13) << trial;
    if (F.determinant() <= 0) continue;
    Eigen::JacobiSVD<Mat3> svd(F, Eigen::ComputeFullU | Eigen::ComputeFullV);
    const Mat3 R_svd = svd.matrixU() * svd.matrixV().transpose();
    worst = std::max(worst, (R - R_svd).lpNorm<Eigen::Infinity>());
    EXPECT_LT((R - R_svd).lpNorm<Eigen::Infinity>(), kind == 2 || kind == 4 ? 1e-9 : 1e-12) << trial;
    const Mat3 S = R.transpose() * F;
    EXPECT_LT((S - S.transpose()).norm(), 1e-12 * S.norm()) << trial;
    EXPECT_GT(Eigen::SelfAdjointEigenSolver<Mat3>(0.5 * (S + S.transpose())).eigenvalues().minCoeff(), 0)
        << trial;
  }
  RecordProperty("worst_polar_difference", std::to_string(worst));
}

// polar_rotations (four at a time, AVX2 where there is one) gives polar_rotation's bits for
// every matrix of a mixed batch: near rotations, stretches, nearly flat, inverted, below the
// Newton threshold, the identity, a NaN matrix; batch lengths that leave short lanes (1 … 9).
// And each is the polar factor of an SVD computed here (det F > 0, well conditioned).
TEST(CorotationalHex, BatchedPolarRotationsGiveTheSameBits) {
  std::mt19937 g(12);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<Mat3> F;
  for (int trial = 0; trial < 600; ++trial) {
    const Mat3 Q = so3_exp(Vec3(3.0 * u(g), 3.0 * u(g), 3.0 * u(g)));
    const int kind = trial % 8;
    if (kind <= 2) F.push_back(Q * (Mat3::Identity() + std::pow(10.0, -1 - 3 * kind) * Mat3::NullaryExpr([&] { return u(g); })));
    if (kind == 3) F.push_back(Q * Vec3(1.5 + u(g), 1.0 + 0.5 * u(g), 0.6 + 0.3 * u(g)).asDiagonal());
    if (kind == 4) F.push_back(Q * Vec3(1.0, 1.0, 1e-4 * (1.5 + u(g))).asDiagonal());
    if (kind == 5) F.push_back(Q * Vec3(1.0, 1.0 + 0.2 * u(g), -0.5).asDiagonal());
    if (kind == 6) F.push_back(Q * Vec3(1.0, 1.0, 1e-9 * (1.5 + u(g))).asDiagonal());
    if (kind == 7) F.push_back(trial % 16 == 7 ? Mat3::Identity() : Mat3(Q * Mat3::Identity()));
  }
  F[37](1, 2) = std::numeric_limits<double>::quiet_NaN();
  std::vector<Mat3> one(F.size());
  for (size_t e = 0; e < F.size(); ++e) one[e] = polar_rotation(F[e]);
  EXPECT_TRUE(one[37].array().isNaN().all()) << "a non-finite F has no rotation:\n" << one[37];
  for (int len : {1, 2, 3, 4, 5, 7, 9, 600}) {
    std::vector<Mat3> R(F.size(), Mat3::Constant(7.0));
    for (size_t e0 = 0; e0 < F.size(); e0 += static_cast<size_t>(len)) {
      const int n = static_cast<int>(std::min<size_t>(static_cast<size_t>(len), F.size() - e0));
      polar_rotations(F.data() + e0, n, R.data() + e0);
    }
    for (size_t e = 0; e < F.size(); ++e) {
      const bool same = ((R[e].array() == one[e].array()) || (R[e].array().isNaN() && one[e].array().isNaN())).all();
      ASSERT_TRUE(same) << "batch length " << len << ", matrix " << e << ":\n" << R[e] << "\nvs\n" << one[e];
    }
  }
  int checked = 0;
  for (size_t e = 0; e < F.size(); ++e) {
    if (!(F[e].determinant() > 1e-3) || !F[e].allFinite()) continue;
    Eigen::JacobiSVD<Mat3> svd(F[e], Eigen::ComputeFullU | Eigen::ComputeFullV);
    EXPECT_LT((one[e] - svd.matrixU() * svd.matrixV().transpose()).lpNorm<Eigen::Infinity>(), 1e-12) << e;
    ++checked;
  }
  EXPECT_GT(checked, 300);
}

// F far from unit scale (1e-78 … 1e100: ζ of the first step under- or overflows and the iterate
// turns to NaN): the iteration must not take a NaN iterate for converged; the SVD then gives the
// rotation, scalar and batched alike.
TEST(CorotationalHex, PolarRotationOfExtremeScalesIsTheRotation) {
  const Mat3 Q = Eigen::AngleAxisd(0.3, Vec3::UnitZ()).toRotationMatrix();
  std::vector<Mat3> F;
  for (double s : {1.0, 1e-70, 1e-78, 1e90, 1e100, 1e-150, 1e150}) F.push_back(s * Q * Vec3(1.0, 1.0, 1.1).asDiagonal());
  std::vector<Mat3> R(F.size());
  polar_rotations(F.data(), static_cast<int>(F.size()), R.data());
  for (size_t e = 0; e < F.size(); ++e) {
    const Mat3 one = polar_rotation(F[e]);
    ASSERT_TRUE(one.allFinite()) << "scale " << F[e](2, 2) << ":\n" << one;
    EXPECT_LT((one - Q).lpNorm<Eigen::Infinity>(), 1e-12) << e;
    EXPECT_TRUE((R[e].array() == one.array()).all()) << e;
  }
}
