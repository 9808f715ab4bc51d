#include "hyplan/mapping/rigid_mapping.hpp"

#include <gtest/gtest.h>

#include <cstdio>

#include "hyplan/core/check.hpp"
#include "kinematics/random_chain.hpp"
#include "mapping/fd_util.hpp"

using namespace hyplan;
using namespace hyplan::mapping;

namespace {

MatX3 random_points(std::mt19937& g, int n, double scale) {
  MatX3 P(n, 3);
  for (int i = 0; i < n; ++i) P.row(i) = test::random_vec3(g, scale).transpose();
  return P;
}

/// The frame perturbed by the world twist h e_j: p + h v, exp(h ω) R.
void perturb(const Vec3& p, const Quat& q, int j, double h, Vec3& p_out, Quat& q_out) {
  Vec6 xi = Vec6::Zero();
  xi(j) = h;
  p_out = p;
  q_out = q;
  integrate_frame(p_out, q_out, xi);
}

}  // namespace

TEST(RigidMapping, JacobianMatchesFiniteDifferencesOfApply) {
  double worst = 0, worst_k = 0;
  for (unsigned seed = 1; seed <= 20; ++seed) {
    std::mt19937 g(seed);
    const RigidMapping m(random_points(g, 16, 0.05));
    const Vec3 p = test::random_vec3(g, 0.5);
    const Quat q = quat_exp(test::random_vec3(g, 2.5));
    const SpMat J = m.jacobian(q);
    ASSERT_EQ(J.rows(), 48);
    EXPECT_EQ(J.nonZeros(), 16 * 12);
    const double h = 1e-6;
    MatX Jfd(48, 6);
    for (int j = 0; j < 6; ++j) {
      Vec3 pp, pm;
      Quat qp, qm;
      perturb(p, q, j, h, pp, qp);
      perturb(p, q, j, -h, pm, qm);
      Jfd.col(j) = (m.apply(pp, qp) - m.apply(pm, qm)) / (2 * h);
    }
    worst = std::max(worst, test::rel_err(J, Jfd));
    EXPECT_LT(test::rel_err(J, Jfd), 1e-7);
    // dot-product test
    const VecX f = test::random_vecx(g, 48, 2.0);
    Vec6 xi;
    xi << test::random_vec3(g, 1.0), test::random_vec3(g, 1.0);
    EXPECT_NEAR(f.dot(J * xi), m.apply_jt(q, f).dot(xi), 1e-12 * (1 + std::abs(f.dot(J * xi))));
    // geometric stiffness: FD of Jᵀf under the same perturbations, f fixed
    const Mat6 K = m.geometric_stiffness(q, f);
    Mat6 Kfd;
    for (int j = 0; j < 6; ++j) {
      Vec3 pp, pm;
      Quat qp, qm;
      perturb(p, q, j, h, pp, qp);
      perturb(p, q, j, -h, pm, qm);
      Kfd.col(j) = (m.apply_jt(qp, f) - m.apply_jt(qm, f)) / (2 * h);
    }
    worst_k = std::max(worst_k, test::rel_err(K, Kfd));
    EXPECT_LT(test::rel_err(K, Kfd), 1e-7);
  }
  std::printf("rigid mapping: worst relative |J - J_fd| = %.3g, |K_geo - K_fd| = %.3g\n", worst,
              worst_k);
}

TEST(RigidMapping, FromRestReproducesTheRestPoints) {
  std::mt19937 g(3);
  const SE3 X0 = test::random_pose(g);
  const MatX3 P = random_points(g, 10, 0.1);
  const RigidMapping m = RigidMapping::from_rest(X0, P);
  const VecX x = m.apply(X0.translation(), Quat(X0.linear()));
  EXPECT_LT((x - Eigen::Map<const VecX>(P.data(), 30)).norm(), 1e-15 * 30);
  EXPECT_THROW(m.apply(Vec3::Zero(), Quat(2.0, 0, 0, 0)), InputError);
  EXPECT_THROW(m.apply_jt(Quat::Identity(), VecX::Zero(5)), InputError);
}

TEST(RigidMapping, QuaternionStaysUnitUnderRepeatedExpMapIntegration) {
  Vec3 p = Vec3::Zero();
  Quat q = Quat::Identity();
  const Vec3 w(0.3, -1.1, 0.7);  // rad/s, constant world angular velocity
  const Vec3 v(0.01, 0.0, -0.02);
  const double h = 0.01;
  const int steps = 100000;
  Vec6 xi;
  xi << v * h, w * h;
  double max_dev = 0;
  for (int s = 0; s < steps; ++s) {
    integrate_frame(p, q, xi);
    max_dev = std::max(max_dev, std::abs(q.norm() - 1.0));
  }
  EXPECT_LT(max_dev, 1e-14);
  // a constant world ω composes exactly: R = exp(steps h w)
  const Mat3 R_exact = so3_exp(w * h * steps);
  EXPECT_LT((q.toRotationMatrix() - R_exact).norm(), 1e-9);
  EXPECT_LT((p - v * h * steps).norm(), 1e-9);
  std::printf("1e5 exp-map steps: max | |q| - 1 | = %.3g, |R - R_exact| = %.3g\n", max_dev,
              (q.toRotationMatrix() - R_exact).norm());
}

TEST(ChainRigidMapping, JacobianAndGeometricStiffnessMatchFiniteDifferences) {
  double worst = 0, worst_k = 0;
  for (unsigned seed = 1; seed <= 10; ++seed) {
    std::mt19937 g(200 + seed);
    ChainMapping cm(kinematics::parse_serial_chain(
                        test::random_chain_urdf(test::mixed_joint_types(), seed), "l0", "l10"),
                    test::random_pose(g), test::random_pose(g));
    const ChainRigidMapping m(std::move(cm), RigidMapping(random_points(g, 16, 0.05)));
    const int k = m.in_size(), n3 = 3 * m.num_points();
    const VecX q = test::random_vecx(g, k, 1.5);
    auto data = m.chain_mapping().make_data();
    const VecX x = m.apply(q, data);
    const SpMat J = m.jacobian(data);
    ASSERT_EQ(J.rows(), n3);
    ASSERT_EQ(J.cols(), k);
    const VecX f = test::random_vecx(g, n3, 2.0);
    const MatX K = m.geometric_stiffness(data, f);
    const double h = 1e-6;
    MatX Jfd(n3, k), Kfd(k, k);
    auto d2 = m.chain_mapping().make_data();
    for (int j = 0; j < k; ++j) {
      VecX qp = q, qm = q;
      qp(j) += h;
      qm(j) -= h;
      const VecX xp = m.apply(qp, d2);
      const VecX tp = m.apply_jt(d2, f);
      const VecX xm = m.apply(qm, d2);
      const VecX tm = m.apply_jt(d2, f);
      Jfd.col(j) = (xp - xm) / (2 * h);
      Kfd.col(j) = (tp - tm) / (2 * h);
    }
    worst = std::max(worst, test::rel_err(J, Jfd));
    worst_k = std::max(worst_k, test::rel_err(K, Kfd));
    EXPECT_LT(test::rel_err(J, Jfd), 1e-7) << "seed " << seed;
    EXPECT_LT(test::rel_err(K, Kfd), 1e-7) << "seed " << seed;
    EXPECT_LT((K - K.transpose()).norm(), 1e-12 * K.norm());
    const VecX dq = test::random_vecx(g, k, 1.0);
    EXPECT_NEAR(f.dot(J * dq), m.apply_jt(data, f).dot(dq), 1e-12 * (1 + std::abs(f.dot(J * dq))));
  }
  std::printf("chain+rigid mapping: worst relative |J - J_fd| = %.3g, |K_geo - K_fd| = %.3g\n",
              worst, worst_k);
}
