// Helpers of the scene data model.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "hyplan/kinematics/serial_chain.hpp"
#include "hyplan/scene/scene_io.hpp"

using namespace hyplan;
using namespace hyplan::scene;

TEST(SceneModel, JointLimitOverridesKeepUrdfWhereNan) {
  const SceneSpec s =
      load_scene((std::filesystem::path(HYPLAN_TEST_DATA_DIR) / "scenes/full.yaml").string());
  const auto chain =
      kinematics::load_serial_chain(s.robot.urdf, s.robot.base_link, s.robot.tip_link);
  VecX lo = chain.lower_limits(), hi = chain.upper_limits();
  apply_joint_limit_overrides(s.robot, lo, hi);
  EXPECT_EQ(lo(0), chain.lower_limits()(0));  // .nan: URDF base_yaw limit (-3.14159265)
  EXPECT_EQ(lo(1), -2.0);
  EXPECT_EQ(hi(1), 2.0);
  EXPECT_EQ(lo(2), -2.8);  // elbow, URDF
  EXPECT_EQ(lo(4), -1.0);
  EXPECT_EQ(hi(4), 1.0);
  // no overrides: unchanged
  RobotSpec plain;
  VecX lo2 = chain.lower_limits(), hi2 = chain.upper_limits();
  apply_joint_limit_overrides(plain, lo2, hi2);
  EXPECT_EQ(lo2, chain.lower_limits());
  EXPECT_EQ(hi2, chain.upper_limits());
}

TEST(SceneModel, PatientPoseIsABedTranslationAndRectumIsFound) {
  const SE3 X = patient_pose(0.03);
  EXPECT_EQ(X.translation(), Vec3(0, 0, 0.03));
  EXPECT_TRUE(X.linear().isIdentity(0));
  PatientSpec p;
  EXPECT_EQ(rectum_index(p), -1);
  p.organs.push_back({"b", "bladder", "/x", std::nullopt});
  p.organs.push_back({"r", "rectum", "/y", std::nullopt});
  EXPECT_EQ(rectum_index(p), 1);
}
