// data/robots/arm5.urdf: the project's default 5-joint arm (docs/robot-arm5.md).
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <Eigen/SVD>
#include <cmath>
#include <cstdio>

#include "hyplan/core/se3.hpp"
#include "hyplan/kinematics/serial_chain.hpp"

using namespace hyplan;
using namespace hyplan::kinematics;

namespace {

const std::string kArm5 = std::string(HYPLAN_SOURCE_DIR) + "/data/robots/arm5.urdf";

/// 5×5 task Jacobian of tool0: position rows and the two angular rows perpendicular to the tool
/// axis (the tool's x and y axes), i.e. position + pointing of tool0's z axis, roll left out.
Eigen::Matrix<double, 5, 5> pointing_jacobian(const SerialChain& chain, const VecX& q) {
  ChainData d(chain);
  forward_kinematics(chain, q, d);
  MatX J;
  tip_jacobian(chain, d, J);
  const Mat3 R = d.X_BT.linear();
  Eigen::Matrix<double, 5, 5> T;
  T.topRows<3>() = J.topRows(3);
  T.row(3) = R.col(0).transpose() * J.bottomRows(3);
  T.row(4) = R.col(1).transpose() * J.bottomRows(3);
  return T;
}

double min_singular_value(const Eigen::Matrix<double, 5, 5>& T) {
  return Eigen::JacobiSVD<Eigen::Matrix<double, 5, 5>>(T).singularValues()(4);
}

}  // namespace

TEST(Arm5, LoadsWithFiveRevoluteJoints) {
  const SerialChain chain = load_serial_chain(kArm5, "base_link", "tool0");
  ASSERT_EQ(chain.num_joints(), 5);
  const std::vector<std::string> names{"base_yaw", "shoulder_pitch", "elbow_pitch", "wrist_pitch",
                                       "wrist_yaw"};
  EXPECT_EQ(chain.joint_names(), names);
  double mass = 0;
  for (int j = -1; j < 5; ++j) mass += chain.body_inertia(j).mass;
  // UR5 link masses (4.0 + 3.7 + 8.393 + 2.275 + 1.219 + 1.219 + 0.1879)
  EXPECT_NEAR(mass, 20.9939, 1e-9);
  for (const auto& jt : chain.joints) {
    EXPECT_EQ(jt.type, JointType::revolute);
    EXPECT_GT(jt.limits.effort, 20.0);
    EXPECT_GT(jt.limits.velocity, 3.0);
    EXPECT_LT(jt.limits.lower, -2.5);
    EXPECT_GT(jt.limits.upper, 2.5);
  }
  for (int j = 0; j < 5; ++j) {
    const LinkInertia I = chain.body_inertia(j);
    EXPECT_GT(I.mass, 1.0);
    // principal moments positive and satisfying the triangle inequality
    const Vec3 e = Eigen::SelfAdjointEigenSolver<Mat3>(I.I_Cm_L).eigenvalues();
    EXPECT_GT(e.minCoeff(), 0.0);
    EXPECT_LE(e(2), e(0) + e(1));
  }
}

TEST(Arm5, ZeroPoseIsTheDocumentedOne) {
  const SerialChain chain = load_serial_chain(kArm5, "base_link", "tool0");
  ChainData d(chain);
  forward_kinematics(chain, VecX::Zero(5), d);
  // p_B,tool0 = (a3 + d_wrist + d_flange, 0, d1 + a2) = (0.39225 + 0.09465 + 0.0823, 0, 0.089159 +
  // 0.425)
  EXPECT_LT((d.X_BT.translation() - Vec3(0.5692, 0.0, 0.514159)).norm(), 1e-12);
  // tool0 z along base +x (the insertion axis), tool0 y along base +y, tool0 x along base -z
  EXPECT_LT((d.X_BT.linear().col(2) - Vec3::UnitX()).norm(), 1e-12);
  EXPECT_LT((d.X_BT.linear().col(1) - Vec3::UnitY()).norm(), 1e-12);
  EXPECT_LT((d.X_BT.linear().col(0) + Vec3::UnitZ()).norm(), 1e-12);
  // elbow at (0, 0, 0.514159), wrist pitch axis at (0.39225, 0, 0.514159)
  EXPECT_LT((d.p_BJ.row(2).transpose() - Vec3(0, 0, 0.514159)).norm(), 1e-12);
  EXPECT_LT((d.p_BJ.row(3).transpose() - Vec3(0.39225, 0, 0.514159)).norm(), 1e-12);
  // reach: fully stretched (upper arm and forearm in line, horizontal) shoulder -> tool0
  VecX q = VecX::Zero(5);
  q(1) = M_PI / 2;   // upper arm along +x
  q(2) = -M_PI / 2;  // forearm in line with it
  forward_kinematics(chain, q, d);
  EXPECT_NEAR((d.X_BT.translation() - Vec3(0, 0, 0.089159)).norm(), 0.425 + 0.5692, 1e-12);
}

TEST(Arm5, PointingAlongInsertionAxisIsWellConditioned) {
  const SerialChain chain = load_serial_chain(kArm5, "base_link", "tool0");
  const double s0 = min_singular_value(pointing_jacobian(chain, VecX::Zero(5)));
  std::printf("arm5 position+pointing Jacobian, min singular value at q = 0: %.4g\n", s0);
  EXPECT_GT(s0, 0.05);
  // tilted a few degrees in pitch and yaw, and with the base turned: still far from singular
  double worst = 1e9;
  for (double yaw : {-0.3, 0.0, 0.3})
    for (double tilt : {-0.1, 0.0, 0.1}) {
      VecX q(5);
      q << yaw, 0.2, -0.3, 0.1 + tilt, -yaw + tilt;
      worst = std::min(worst, min_singular_value(pointing_jacobian(chain, q)));
    }
  std::printf("arm5 min singular value over tilted poses: %.4g\n", worst);
  EXPECT_GT(worst, 0.03);
  // the documented wrist singularity: wrist yaw at 90 deg puts the wrist pitch axis along the tool
  VecX q = VecX::Zero(5);
  q(4) = M_PI / 2;
  EXPECT_LT(min_singular_value(pointing_jacobian(chain, q)), 1e-9);
}
