#include "hyplan/kinematics/serial_chain.hpp"

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>

#include "hyplan/core/check.hpp"
#include "hyplan/core/se3.hpp"
#include "kinematics/random_chain.hpp"

using namespace hyplan;
using namespace hyplan::kinematics;

namespace {

const std::string kDataDir = HYPLAN_TEST_DATA_DIR;
const std::string kSo100 = kDataDir + "/reference/urdf/so100.urdf";

nlohmann::json read_json(const std::string& path) {
  std::ifstream in(path);
  return nlohmann::json::parse(in);
}

VecX to_vec(const nlohmann::json& a) {
  VecX v(a.size());
  for (std::size_t i = 0; i < a.size(); ++i) v(i) = a[i].get<double>();
  return v;
}

std::string write_temp(const std::string& name, const std::string& text) {
  const std::string path = testing::TempDir() + "/" + name;
  std::ofstream(path) << text;
  return path;
}

/// Runs f and returns the InputError message ("" if none was thrown).
template <typename F>
std::string input_error_of(F&& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

/// Central-difference 6×n Jacobian of the point r_A attached to body b: linear rows from the
/// position, angular rows from log(R(q + h e_j) R(q - h e_j)^T) / 2h.
MatX fd_point_jacobian(const SerialChain& chain, const VecX& q, int b, const Vec3& r_A) {
  const int n = chain.num_joints();
  const double h = 1e-6;
  ChainData d(chain);
  MatX J(6, n);
  for (int j = 0; j < n; ++j) {
    VecX qp = q, qm = q;
    qp(j) += h;
    qm(j) -= h;
    forward_kinematics(chain, qp, d);
    const SE3 Xp = body_pose(d, b);
    forward_kinematics(chain, qm, d);
    const SE3 Xm = body_pose(d, b);
    J.block<3, 1>(0, j) = (Xp * r_A - Xm * r_A) / (2 * h);
    J.block<3, 1>(3, j) = so3_log(Xp.linear() * Xm.linear().transpose()) / (2 * h);
  }
  return J;
}

}  // namespace

// --- SO-100 against PyKDL / kdl_parser ---------------------------------------------------------

TEST(SerialChain, So100LoadsWithNamesLimitsAndInertias) {
  const SerialChain chain = load_serial_chain(kSo100, "base", "gripper");
  const nlohmann::json ref = read_json(kDataDir + "/reference/urdf/fk_so100.json");
  ASSERT_EQ(chain.num_joints(), 5);
  EXPECT_EQ(chain.joint_names(), ref["joint_names"].get<std::vector<std::string>>());
  for (int i = 0; i < 5; ++i) {
    EXPECT_EQ(chain.joints[i].type, JointType::revolute);
    EXPECT_DOUBLE_EQ(chain.joints[i].limits.lower, ref["chain"][i]["lower"].get<double>());
    EXPECT_DOUBLE_EQ(chain.joints[i].limits.upper, ref["chain"][i]["upper"].get<double>());
  }
  EXPECT_DOUBLE_EQ(chain.joints[0].limits.effort, 35.0);
  // the jaw hangs on the off-path joint 'gripper' and is not part of the chain
  EXPECT_THROW(chain.link_index("jaw"), InputError);
  const ChainLink& shoulder = chain.links[chain.link_index("shoulder")];
  EXPECT_EQ(shoulder.body, 0);
  EXPECT_DOUBLE_EQ(shoulder.inertia.mass, 0.119226);
  EXPECT_LT((shoulder.inertia.p_LCm - Vec3(-9.07886e-05, 0.0590972, 0.031089)).norm(), 1e-15);
  EXPECT_DOUBLE_EQ(shoulder.inertia.I_Cm_L(0, 0), 5.94278e-05);
  EXPECT_DOUBLE_EQ(chain.body_inertia(-1).mass, 1.0);
}

TEST(SerialChain, So100MatchesKdlOnAllReferenceConfigs) {
  const SerialChain chain = load_serial_chain(kSo100, "base", "gripper");
  const nlohmann::json ref = read_json(kDataDir + "/reference/urdf/fk_so100.json");
  std::vector<nlohmann::json> cases(ref["configs"].begin(), ref["configs"].end());
  cases.push_back(ref["zero_config"]);
  ASSERT_EQ(cases.size(), 26u);
  ChainData data(chain);
  MatX J;
  double max_p = 0, max_R = 0, max_J = 0;
  int n_jac = 0;
  for (const auto& c : cases) {
    forward_kinematics(chain, to_vec(c["q"]), data);
    const VecX p = to_vec(c["position"]);
    const VecX r = to_vec(c["rotation"]);
    Mat3 R;
    R << r(0), r(1), r(2), r(3), r(4), r(5), r(6), r(7), r(8);
    max_p = std::max(max_p, (data.X_BT.translation() - p).cwiseAbs().maxCoeff());
    max_R = std::max(max_R, (data.X_BT.linear() - R).cwiseAbs().maxCoeff());
    const Quat qt = quat_canonical(Quat(data.X_BT.linear()));
    const VecX qr = to_vec(c["quaternion_wxyz"]);
    EXPECT_LT((Eigen::Vector4d(qt.w(), qt.x(), qt.y(), qt.z()) - qr).cwiseAbs().maxCoeff(), 1e-9);
    if (c.contains("jacobian")) {
      tip_jacobian(chain, data, J);
      for (int i = 0; i < 6; ++i)
        for (int j = 0; j < 5; ++j)
          max_J = std::max(max_J, std::abs(J(i, j) - c["jacobian"][i][j].get<double>()));
      ++n_jac;
    }
  }
  EXPECT_EQ(n_jac, 6);
  EXPECT_LT(max_p, 1e-9);
  EXPECT_LT(max_R, 1e-9);
  EXPECT_LT(max_J, 1e-9);
  std::printf(
      "so100 vs KDL, 26 configs: max |dp| %.3g m, max |dR| %.3g, max |dJ| %.3g (%d configs)\n",
      max_p, max_R, max_J, n_jac);
}

// --- derivatives by finite differences -----------------------------------------------------------

TEST(SerialChain, PointJacobianMatchesFiniteDifferencesOnRandomMixedChains) {
  double worst = 0;
  for (unsigned seed = 1; seed <= 10; ++seed) {
    const auto types = test::mixed_joint_types();
    const SerialChain chain =
        parse_serial_chain(test::random_chain_urdf(types, seed), "l0", "l10", "random.urdf");
    ASSERT_EQ(chain.num_joints(), 7);
    EXPECT_EQ(chain.joints[1].type, JointType::prismatic);
    EXPECT_EQ(chain.joints[2].type, JointType::continuous);
    EXPECT_TRUE(std::isinf(chain.joints[2].limits.lower));
    std::mt19937 g(100 + seed);
    std::uniform_real_distribution<double> u(-1.5, 1.5);
    VecX q(7);
    for (int i = 0; i < 7; ++i) q(i) = u(g);
    ChainData data(chain);
    forward_kinematics(chain, q, data);
    MatX J;
    for (int b = -1; b < 7; ++b) {
      const Vec3 r_A(0.2 * u(g), 0.2 * u(g), 0.2 * u(g));
      const Vec3 p_BQ = body_pose(data, b) * r_A;
      point_jacobian(chain, data, b, p_BQ, J);
      const MatX Jfd = fd_point_jacobian(chain, q, b, r_A);
      const double err = (J - Jfd).norm() / std::max(1.0, J.norm());
      worst = std::max(worst, err);
      EXPECT_LT(err, 1e-7) << "seed " << seed << " body " << b;
      // columns of joints after the body are zero
      if (b + 1 < 7) {
        EXPECT_EQ(J.rightCols(6 - b).norm(), 0.0);
      }
    }
    // tip frame (behind a fixed joint) and the spatial Jacobian
    tip_jacobian(chain, data, J);
    const Vec3 r_L = chain.X_LT.translation();
    EXPECT_LT((J - fd_point_jacobian(chain, q, 6, r_L)).norm() / J.norm(), 1e-7);
    MatX Js;
    tip_spatial_jacobian(chain, data, Js);
    const Vec3 p = data.X_BT.translation();
    for (int j = 0; j < 7; ++j) {
      // v_s = v_tip - w x p
      const Vec3 vs = J.block<3, 1>(0, j) - J.block<3, 1>(3, j).cross(p);
      EXPECT_LT((Js.block<3, 1>(0, j) - vs).norm(), 1e-12);
      EXPECT_LT((Js.block<3, 1>(3, j) - J.block<3, 1>(3, j)).norm(), 1e-15);
    }
  }
  std::printf("random 7-joint chains: worst relative |J - J_fd| = %.3g\n", worst);
}

TEST(SerialChain, FixedJointsAreFoldedAndLinksLumped) {
  const auto types = test::mixed_joint_types();
  const SerialChain chain =
      parse_serial_chain(test::random_chain_urdf(types, 7), "l0", "l10", "random.urdf");
  // l3 hangs on l2 through fixed joint j2, so it rides on moving body 1 (child of j1)
  const ChainLink& l3 = chain.links[chain.link_index("l3")];
  EXPECT_EQ(l3.body, 1);
  EXPECT_FALSE(l3.X_AL.isApprox(SE3::Identity()));
  // the tip l10 is behind the fixed joint j9
  EXPECT_FALSE(chain.X_LT.isApprox(SE3::Identity()));
  const LinkInertia lumped = chain.body_inertia(1);
  const ChainLink& l2 = chain.links[chain.link_index("l2")];
  EXPECT_NEAR(lumped.mass, l2.inertia.mass + l3.inertia.mass, 1e-15);
  // lumped inertia is symmetric positive definite
  EXPECT_LT((lumped.I_Cm_L - lumped.I_Cm_L.transpose()).norm(), 1e-15);
  EXPECT_GT(Eigen::SelfAdjointEigenSolver<Mat3>(lumped.I_Cm_L).eigenvalues().minCoeff(), 0.0);
  // the off-path branch is not in the chain
  EXPECT_THROW(chain.link_index("branch"), InputError);
}

TEST(SerialChain, SubChainBetweenInnerLinks) {
  const auto types = test::mixed_joint_types();
  const std::string xml = test::random_chain_urdf(types, 3);
  const SerialChain full = parse_serial_chain(xml, "l0", "l10");
  const SerialChain sub = parse_serial_chain(xml, "l4", "l8");
  // moving joints between l4 and l8: j4 (revolute), j6 (prismatic), j7 (revolute)
  ASSERT_EQ(sub.num_joints(), 3);
  EXPECT_EQ(sub.joints[0].name, "j4");
  EXPECT_EQ(sub.joints[2].name, "j7");
  VecX q(7);
  q << 0.3, -0.2, 1.1, 0.4, -0.7, 0.25, 0.9;
  ChainData df(full), ds(sub);
  forward_kinematics(full, q, df);
  forward_kinematics(sub, Eigen::Vector3d(q(3), q(4), q(5)), ds);
  // X_l4,l8 from the full chain: X_B,l4 = X_BL[2] * X(l4 in body 2)
  const SE3 X_Bl4 = df.X_BL[2] * full.links[full.link_index("l4")].X_AL;
  const SE3 X_Bl8 = df.X_BL[5] * full.links[full.link_index("l8")].X_AL;
  EXPECT_TRUE((X_Bl4.inverse() * X_Bl8).isApprox(ds.X_BT, 1e-12));
}

// --- errors name the file and the element --------------------------------------------------------

TEST(SerialChain, MissingFileIsNamed) {
  const std::string msg =
      input_error_of([] { load_serial_chain("/nonexistent/dir/arm.urdf", "a", "b"); });
  EXPECT_NE(msg.find("/nonexistent/dir/arm.urdf"), std::string::npos) << msg;
  EXPECT_NE(msg.find("not found"), std::string::npos) << msg;
}

TEST(SerialChain, MalformedXmlIsNamed) {
  const std::string path = write_temp("malformed.urdf", "<robot name=\"x\"><link name=\"a\">");
  const std::string msg = input_error_of([&] { load_serial_chain(path, "a", "a"); });
  EXPECT_NE(msg.find(path), std::string::npos) << msg;
  EXPECT_NE(msg.find("malformed"), std::string::npos) << msg;
}

TEST(SerialChain, UnknownLinksAreNamed) {
  const std::string msg_b = input_error_of([] { load_serial_chain(kSo100, "nope", "gripper"); });
  EXPECT_NE(msg_b.find(kSo100), std::string::npos) << msg_b;
  EXPECT_NE(msg_b.find("unknown base link 'nope'"), std::string::npos) << msg_b;
  const std::string msg_t = input_error_of([] { load_serial_chain(kSo100, "base", "hand"); });
  EXPECT_NE(msg_t.find("unknown tip link 'hand'"), std::string::npos) << msg_t;
}

TEST(SerialChain, BaseNotAncestorOfTipIsNamed) {
  // reversed order
  const std::string msg = input_error_of([] { load_serial_chain(kSo100, "gripper", "base"); });
  EXPECT_NE(msg.find(kSo100), std::string::npos) << msg;
  EXPECT_NE(msg.find("'gripper' is not an ancestor of link 'base'"), std::string::npos) << msg;
  // sibling branches: the jaw and the gripper's child side share no path downwards
  const std::string msg2 = input_error_of([] { load_serial_chain(kSo100, "jaw", "wrist"); });
  EXPECT_NE(msg2.find("'jaw' is not an ancestor of link 'wrist'"), std::string::npos) << msg2;
  const std::string xml = test::random_chain_urdf(test::mixed_joint_types(), 1);
  const std::string msg3 =
      input_error_of([&] { parse_serial_chain(xml, "branch", "l5", "r.urdf"); });
  EXPECT_NE(msg3.find("r.urdf: link 'branch' is not an ancestor"), std::string::npos) << msg3;
}

TEST(SerialChain, UnsupportedJointTypesAreNamed) {
  for (const std::string type : {"floating", "planar"}) {
    const std::string xml =
        "<robot name=\"r\"><link name=\"a\"/><link name=\"b\"/><link name=\"c\"/>"
        "<joint name=\"ok\" type=\"continuous\"><parent link=\"a\"/><child link=\"b\"/></joint>"
        "<joint name=\"bad_one\" type=\"" +
        type +
        "\"><parent link=\"b\"/><child link=\"c\"/>"
        "<axis xyz=\"0 0 1\"/></joint></robot>";
    const std::string path = write_temp(type + ".urdf", xml);
    const std::string msg = input_error_of([&] { load_serial_chain(path, "a", "c"); });
    EXPECT_NE(msg.find(path), std::string::npos) << msg;
    EXPECT_NE(msg.find("joint 'bad_one'"), std::string::npos) << msg;
    EXPECT_NE(msg.find(type), std::string::npos) << msg;
    // the part before it is fine
    EXPECT_EQ(load_serial_chain(path, "a", "b").num_joints(), 1);
  }
}

TEST(SerialChain, ZeroAxisIsNamed) {
  const std::string xml =
      "<robot name=\"r\"><link name=\"a\"/><link name=\"b\"/>"
      "<joint name=\"j\" type=\"continuous\"><parent link=\"a\"/><child link=\"b\"/>"
      "<axis xyz=\"0 0 0\"/></joint></robot>";
  std::string msg;
  try {
    parse_serial_chain(xml, "a", "b", "zero.urdf");
  } catch (const InputError& e) {
    msg = e.what();
  }
  EXPECT_NE(msg.find("zero.urdf: joint 'j': axis expected non-zero"), std::string::npos) << msg;
}

TEST(SerialChain, JointVectorIsValidated) {
  const SerialChain chain = load_serial_chain(kSo100, "base", "gripper");
  ChainData data(chain);
  const std::string msg = input_error_of([&] { forward_kinematics(chain, VecX::Zero(4), data); });
  EXPECT_NE(msg.find("expected 5 values, got 4"), std::string::npos) << msg;
  VecX q = VecX::Zero(5);
  q(3) = std::nan("");
  const std::string msg2 = input_error_of([&] { forward_kinematics(chain, q, data); });
  EXPECT_NE(msg2.find("joint 'wrist_flex'"), std::string::npos) << msg2;
}

TEST(SerialChain, EmptyChainIsIdentity) {
  const SerialChain chain = load_serial_chain(kSo100, "wrist", "wrist");
  EXPECT_EQ(chain.num_joints(), 0);
  ChainData data(chain);
  forward_kinematics(chain, VecX(0), data);
  EXPECT_TRUE(data.X_BT.isApprox(SE3::Identity()));
  MatX J;
  tip_jacobian(chain, data, J);
  EXPECT_EQ(J.rows(), 6);
  EXPECT_EQ(J.cols(), 0);
}

// urdfdom accepts a cycle of joints that does not reach its root; the chain walk must reject it
// instead of looping (a libFuzzer timeout before the fix: tests/data/fuzz_regressions/urdf).
TEST(SerialChainErrors, JointCycleIsAnInputError) {
  const std::string urdf = R"(<?xml version="1.0"?>
<robot name="cycle">
  <link name="base"/> <link name="a"/> <link name="b"/> <link name="c"/> <link name="tip"/>
  <joint name="j0" type="revolute"><parent link="base"/><child link="a"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <joint name="j1" type="revolute"><parent link="c"/><child link="b"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <joint name="j2" type="revolute"><parent link="b"/><child link="c"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <joint name="j3" type="fixed"><parent link="c"/><child link="tip"/></joint>
</robot>)";
  const std::string msg = input_error_of([&] { parse_serial_chain(urdf, "base", "tip", "cycle.urdf"); });
  // urdfdom accepts the file (the cycle is off its root); the walk from the tip must name it
  ASSERT_FALSE(msg.empty());
  EXPECT_NE(msg.find("cycle.urdf"), std::string::npos) << msg;
  EXPECT_NE(msg.find("form a cycle"), std::string::npos) << msg;  // our walk, not urdfdom
}
