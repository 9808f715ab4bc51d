#include "hyplan/mapping/chain_mapping.hpp"

#include <gtest/gtest.h>

#include <cstdio>

#include "hyplan/core/check.hpp"
#include "kinematics/random_chain.hpp"
#include "mapping/fd_util.hpp"

using namespace hyplan;
using namespace hyplan::mapping;

namespace {

ChainMapping random_chain_mapping(unsigned seed) {
  std::mt19937 g(seed);
  auto chain = kinematics::parse_serial_chain(
      test::random_chain_urdf(test::mixed_joint_types(), seed), "l0", "l10", "random.urdf");
  return ChainMapping(std::move(chain), test::random_pose(g), test::random_pose(g));
}

}  // namespace

TEST(ChainMapping, JacobianMatchesFiniteDifferencesOfApply) {
  double worst = 0;
  for (unsigned seed = 1; seed <= 10; ++seed) {
    const ChainMapping m = random_chain_mapping(seed);
    std::mt19937 g(50 + seed);
    const VecX q = test::random_vecx(g, m.in_size(), 1.5);
    auto data = m.make_data();
    m.apply(q, data);
    const SpMat J = m.jacobian(data);
    ASSERT_EQ(J.rows(), 6);
    ASSERT_EQ(J.cols(), 7);
    EXPECT_EQ(J.nonZeros(), 42);
    const double h = 1e-6;
    MatX Jfd(6, m.in_size());
    auto d2 = m.make_data();
    for (int j = 0; j < m.in_size(); ++j) {
      VecX qp = q, qm = q;
      qp(j) += h;
      qm(j) -= h;
      const SE3 Xp = m.apply(qp, d2), Xm = m.apply(qm, d2);
      Jfd.block<3, 1>(0, j) = (Xp.translation() - Xm.translation()) / (2 * h);
      Jfd.block<3, 1>(3, j) = so3_log(Xp.linear() * Xm.linear().transpose()) / (2 * h);
    }
    const double e = test::rel_err(J, Jfd);
    worst = std::max(worst, e);
    EXPECT_LT(e, 1e-7) << "seed " << seed;
    // Jᵀ w consistent with J: w·(J dq) = (Jᵀ w)·dq
    Vec6 w;
    w << test::random_vec3(g, 3.0), test::random_vec3(g, 1.0);
    const VecX dq = test::random_vecx(g, m.in_size(), 1.0);
    const double lhs = w.dot(J * dq), rhs = m.apply_jt(data, w).dot(dq);
    EXPECT_NEAR(lhs, rhs, 1e-12 * std::max(1.0, std::abs(lhs)));
  }
  std::printf("chain mapping: worst relative |J - J_fd| = %.3g\n", worst);
}

TEST(ChainMapping, PoseComposesBaseChainAndOffset) {
  const ChainMapping m = random_chain_mapping(4);
  auto data = m.make_data();
  const VecX q = VecX::Constant(7, 0.3);
  const SE3 X_WE = m.apply(q, data);
  kinematics::ChainData d(m.chain());
  kinematics::forward_kinematics(m.chain(), q, d);
  EXPECT_TRUE(X_WE.isApprox(m.X_WB() * d.X_BT * m.X_TE(), 1e-14));
  EXPECT_THROW(m.apply(VecX::Zero(3), data), InputError);
}
