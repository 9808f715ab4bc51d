#include "hyplan/kinematics/serial_chain.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <set>
#include <sstream>

#include <urdf_parser/urdf_parser.h>

#include "hyplan/core/check.hpp"

namespace hyplan::kinematics {

namespace {

// Byte offset of the first NUL or malformed UTF-8 sequence, or npos. TinyXML 2.6 (under urdfdom)
// steps over a multi-byte sequence by its lead byte alone, so a lead byte near the end of the text
// makes it read past the terminating NUL (a heap overflow found by fuzzing: tests/data/
// fuzz_regressions/urdf/). XML 1.0 documents without an encoding declaration are UTF-8 anyway.
size_t first_bad_utf8(const std::string& s) {
  const auto* b = reinterpret_cast<const unsigned char*>(s.data());
  const size_t n = s.size();
  for (size_t i = 0; i < n;) {
    const unsigned char c = b[i];
    if (c == 0) return i;
    size_t len = 0;
    if (c < 0x80) len = 1;
    else if (c >= 0xC2 && c <= 0xDF) len = 2;
    else if (c >= 0xE0 && c <= 0xEF) len = 3;
    else if (c >= 0xF0 && c <= 0xF4) len = 4;
    else return i;
    if (i + len > n) return i;
    for (size_t k = 1; k < len; ++k)
      if ((b[i + k] & 0xC0) != 0x80) return i;
    i += len;
  }
  return std::string::npos;
}

SE3 to_se3(const urdf::Pose& pose) {
  SE3 X = SE3::Identity();
  Quat q(pose.rotation.w, pose.rotation.x, pose.rotation.y, pose.rotation.z);
  X.linear() = q.normalized().toRotationMatrix();
  X.translation() = Vec3(pose.position.x, pose.position.y, pose.position.z);
  return X;
}

LinkInertia to_inertia(const urdf::Link& link) {
  LinkInertia out;
  if (!link.inertial) return out;
  const urdf::Inertial& in = *link.inertial;
  out.mass = in.mass;
  const SE3 X_LC = to_se3(in.origin);
  out.p_LCm = X_LC.translation();
  Mat3 I_C;
  I_C << in.ixx, in.ixy, in.ixz, in.ixy, in.iyy, in.iyz, in.ixz, in.iyz, in.izz;
  // URDF gives the tensor in the <inertial><origin> frame; re-express it in L.
  out.I_Cm_L = X_LC.linear() * I_C * X_LC.linear().transpose();
  return out;
}

std::string all_link_names(const urdf::ModelInterface& model) {
  std::vector<urdf::LinkSharedPtr> links;
  model.getLinks(links);
  std::ostringstream os;
  for (std::size_t i = 0; i < links.size(); ++i)
    os << (i ? ", " : "") << "'" << links[i]->name << "'";
  return os.str();
}

}  // namespace

const char* to_string(JointType t) {
  switch (t) {
    case JointType::revolute:
      return "revolute";
    case JointType::continuous:
      return "continuous";
    case JointType::prismatic:
      return "prismatic";
  }
  return "?";
}

std::vector<std::string> SerialChain::joint_names() const {
  std::vector<std::string> names;
  names.reserve(joints.size());
  for (const auto& j : joints) names.push_back(j.name);
  return names;
}

int SerialChain::link_index(const std::string& name) const {
  for (std::size_t i = 0; i < links.size(); ++i)
    if (links[i].name == name) return static_cast<int>(i);
  std::ostringstream os;
  for (std::size_t i = 0; i < links.size(); ++i)
    os << (i ? ", " : "") << "'" << links[i].name << "'";
  HYPLAN_THROW_UNLESS(false, source << ": link '" << name << "' is not part of the chain '"
                                    << base_link << "' -> '" << tip_link
                                    << "' (chain links: " << os.str() << ")");
  return -1;
}

VecX SerialChain::lower_limits() const {
  VecX v(num_joints());
  for (int i = 0; i < num_joints(); ++i) v(i) = joints[i].limits.lower;
  return v;
}

VecX SerialChain::upper_limits() const {
  VecX v(num_joints());
  for (int i = 0; i < num_joints(); ++i) v(i) = joints[i].limits.upper;
  return v;
}

LinkInertia SerialChain::body_inertia(int j) const {
  HYPLAN_THROW_UNLESS(j >= -1 && j < num_joints(), "body_inertia: body index expected in [-1, "
                                                       << num_joints() << "), got " << j);
  LinkInertia out;
  Vec3 moment = Vec3::Zero();
  for (const auto& l : links) {
    if (l.body != j) continue;
    out.mass += l.inertia.mass;
    moment += l.inertia.mass * (l.X_AL * l.inertia.p_LCm);
  }
  if (out.mass <= 0.0) return out;
  out.p_LCm = moment / out.mass;
  // parallel-axis theorem about the lumped COM, everything expressed in the body frame
  for (const auto& l : links) {
    if (l.body != j) continue;
    const Mat3& R = l.X_AL.linear();
    const Vec3 d = l.X_AL * l.inertia.p_LCm - out.p_LCm;
    out.I_Cm_L += R * l.inertia.I_Cm_L * R.transpose() +
                  l.inertia.mass * (d.squaredNorm() * Mat3::Identity() - d * d.transpose());
  }
  return out;
}

SerialChain parse_serial_chain(const std::string& urdf_xml, const std::string& base_link,
                               const std::string& tip_link, const std::string& source) {
  const size_t bad = first_bad_utf8(urdf_xml);
  HYPLAN_THROW_UNLESS(bad == std::string::npos,
                      source << ": expected UTF-8 text, got a NUL byte or an invalid UTF-8 sequence "
                                "at byte "
                             << bad);
  urdf::ModelInterfaceSharedPtr model;
  try {
    model = urdf::parseURDF(urdf_xml);
  } catch (const std::exception& e) {
    HYPLAN_THROW_UNLESS(false, source << ": malformed URDF: " << e.what());
  }
  HYPLAN_THROW_UNLESS(model != nullptr,
                      source << ": malformed XML or URDF (urdfdom could not parse it; its own "
                                "message, if any, was printed above)");

  const urdf::LinkConstSharedPtr base = model->getLink(base_link);
  const urdf::LinkConstSharedPtr tip = model->getLink(tip_link);
  HYPLAN_THROW_UNLESS(base != nullptr, source << ": unknown base link '" << base_link
                                              << "' (links: " << all_link_names(*model) << ")");
  HYPLAN_THROW_UNLESS(tip != nullptr, source << ": unknown tip link '" << tip_link
                                             << "' (links: " << all_link_names(*model) << ")");

  // path tip -> base through parent joints; the base must be an ancestor of the tip
  std::vector<urdf::JointConstSharedPtr> path;
  std::ostringstream walked;
  walked << "'" << tip->name << "'";
  // urdfdom accepts joint cycles that do not reach its root (found by fuzzing:
  // tests/data/fuzz_regressions/urdf/joint_cycle.urdf); a link seen twice ends the walk
  std::set<std::string> seen{tip->name};
  for (urdf::LinkConstSharedPtr l = tip; l->name != base_link;) {
    const urdf::LinkConstSharedPtr parent = l->getParent();
    HYPLAN_THROW_UNLESS(parent == nullptr || seen.insert(parent->name).second,
                        source << ": the joints form a cycle through link '"
                               << (parent ? parent->name : std::string()) << "' (path from '"
                               << tip_link << "' towards the root: " << walked.str() << ")");
    HYPLAN_THROW_UNLESS(parent != nullptr && l->parent_joint != nullptr,
                        source << ": link '" << base_link << "' is not an ancestor of link '"
                               << tip_link
                               << "', so there is no serial chain from the one to the "
                                  "other (path from the tip to the root: "
                               << walked.str() << ")");
    path.push_back(l->parent_joint);
    l = parent;
    walked << " <- '" << l->name << "'";
  }
  std::reverse(path.begin(), path.end());

  SerialChain chain;
  chain.source = source;
  chain.base_link = base_link;
  chain.tip_link = tip_link;

  // every link reached from `start` through fixed joints rides on `body`; the path's next
  // moving joint ends the body
  std::set<std::string> collected;  // a cycle of fixed joints must not recurse for ever
  std::function<void(const urdf::Link&, int, const SE3&)> collect = [&](const urdf::Link& link,
                                                                        int body, const SE3& X_AL) {
    HYPLAN_THROW_UNLESS(collected.insert(link.name).second,
                        source << ": link '" << link.name << "' is reached twice through fixed "
                                  "joints (the joints form a cycle)");
    chain.links.push_back({link.name, body, X_AL, to_inertia(link)});
    for (const auto& cj : link.child_joints) {
      if (cj->type != urdf::Joint::FIXED) continue;
      const urdf::LinkConstSharedPtr child = model->getLink(cj->child_link_name);
      if (child) collect(*child, body, X_AL * to_se3(cj->parent_to_joint_origin_transform));
    }
  };
  collect(*base, -1, SE3::Identity());

  for (const auto& joint : path) {
    const urdf::Joint& js = *joint;
    switch (js.type) {
      case urdf::Joint::FIXED:
        continue;  // folded by `collect`
      case urdf::Joint::REVOLUTE:
      case urdf::Joint::CONTINUOUS:
      case urdf::Joint::PRISMATIC:
        break;
      default:
        HYPLAN_THROW_UNLESS(false, source << ": joint '" << js.name << "' (" << js.parent_link_name
                                          << " -> " << js.child_link_name
                                          << ") has an unsupported type ("
                                          << (js.type == urdf::Joint::FLOATING ? "floating"
                                              : js.type == urdf::Joint::PLANAR ? "planar"
                                                                               : "unknown")
                                          << "); a serial chain takes revolute, continuous, "
                                             "prismatic and fixed joints");
    }
    ChainJoint cj;
    cj.name = js.name;
    cj.type = js.type == urdf::Joint::PRISMATIC    ? JointType::prismatic
              : js.type == urdf::Joint::CONTINUOUS ? JointType::continuous
                                                   : JointType::revolute;
    cj.child_link = js.child_link_name;
    const ChainLink& parent = chain.links[chain.link_index(js.parent_link_name)];
    cj.X_PJ = parent.X_AL * to_se3(js.parent_to_joint_origin_transform);
    const Vec3 axis(js.axis.x, js.axis.y, js.axis.z);
    HYPLAN_THROW_UNLESS(std::isfinite(axis.norm()) && axis.norm() > 1e-12,
                        source << ": joint '" << js.name << "': axis expected non-zero, got ("
                               << axis.transpose() << ")");
    cj.axis_J = axis.normalized();
    if (js.limits) {
      cj.limits.effort = js.limits->effort;
      cj.limits.velocity = js.limits->velocity;
      if (cj.type != JointType::continuous) {
        cj.limits.lower = js.limits->lower;
        cj.limits.upper = js.limits->upper;
      }
    }
    HYPLAN_THROW_UNLESS(cj.limits.lower <= cj.limits.upper,
                        source << ": joint '" << js.name << "': limit lower <= upper expected, got "
                               << cj.limits.lower << " > " << cj.limits.upper);
    const int body = chain.num_joints();
    chain.joints.push_back(cj);
    const urdf::LinkConstSharedPtr child = model->getLink(js.child_link_name);
    HYPLAN_DEMAND(child != nullptr);
    collect(*child, body, SE3::Identity());
  }

  const ChainLink& t = chain.links[chain.link_index(tip_link)];
  HYPLAN_DEMAND(t.body == chain.num_joints() - 1);
  chain.X_LT = t.X_AL;
  return chain;
}

SerialChain load_serial_chain(const std::string& urdf_path, const std::string& base_link,
                              const std::string& tip_link) {
  std::error_code ec;
  HYPLAN_THROW_UNLESS(std::filesystem::is_regular_file(urdf_path, ec),
                      urdf_path << ": URDF file not found (or not a regular file)");
  std::ifstream in(urdf_path, std::ios::binary);
  HYPLAN_THROW_UNLESS(in.good(), urdf_path << ": cannot open the URDF file for reading");
  std::ostringstream text;
  text << in.rdbuf();
  return parse_serial_chain(text.str(), base_link, tip_link, urdf_path);
}

ChainData::ChainData(const SerialChain& chain)
    : q(VecX::Zero(chain.num_joints())),
      X_BL(chain.joints.size(), SE3::Identity()),
      z_B(MatX3::Zero(chain.num_joints(), 3)),
      p_BJ(MatX3::Zero(chain.num_joints(), 3)) {}

void check_joint_vector(const SerialChain& chain, ConstRef<VecX> q) {
  HYPLAN_THROW_UNLESS(q.size() == chain.num_joints(),
                      "joint vector of chain '"
                          << chain.base_link << "' -> '" << chain.tip_link << "' (" << chain.source
                          << "): expected " << chain.num_joints() << " values, got " << q.size());
  for (int i = 0; i < q.size(); ++i)
    HYPLAN_THROW_UNLESS(std::isfinite(q(i)), "joint '" << chain.joints[i].name
                                                       << "': expected a finite value, got "
                                                       << q(i));
}

void forward_kinematics(const SerialChain& chain, ConstRef<VecX> q, ChainData& data) {
  check_joint_vector(chain, q);
  const int n = chain.num_joints();
  if (static_cast<int>(data.X_BL.size()) != n) data = ChainData(chain);
  data.q = q;
  SE3 X = SE3::Identity();
  for (int j = 0; j < n; ++j) {
    const ChainJoint& jt = chain.joints[j];
    X = X * jt.X_PJ;
    const Vec3 z = X.linear() * jt.axis_J;
    data.p_BJ.row(j) = X.translation().transpose();
    data.z_B.row(j) = z.transpose();
    if (jt.type == JointType::prismatic) {
      X.translation() += z * q(j);
    } else {
      X.linear() = X.linear() * Eigen::AngleAxisd(q(j), jt.axis_J).toRotationMatrix();
    }
    data.X_BL[j] = X;
  }
  data.X_BT = X * chain.X_LT;
}

SE3 body_pose(const ChainData& data, int body) {
  HYPLAN_THROW_UNLESS(body >= -1 && body < static_cast<int>(data.X_BL.size()),
                      "body index expected in [-1, " << data.X_BL.size() << "), got " << body);
  return body < 0 ? SE3::Identity() : data.X_BL[body];
}

void point_jacobian(const SerialChain& chain, const ChainData& data, int body, const Vec3& p_BQ,
                    MatX& J) {
  const int n = chain.num_joints();
  HYPLAN_THROW_UNLESS(body >= -1 && body < n,
                      "point_jacobian: body index expected in [-1, " << n << "), got " << body);
  J.setZero(6, n);
  for (int j = 0; j <= body; ++j) {
    const Vec3 z = data.z_B.row(j).transpose();
    if (chain.joints[j].type == JointType::prismatic) {
      J.block<3, 1>(0, j) = z;
    } else {
      J.block<3, 1>(0, j) = z.cross(p_BQ - data.p_BJ.row(j).transpose());
      J.block<3, 1>(3, j) = z;
    }
  }
}

void tip_jacobian(const SerialChain& chain, const ChainData& data, MatX& J) {
  point_jacobian(chain, data, chain.num_joints() - 1, data.X_BT.translation(), J);
}

void tip_spatial_jacobian(const SerialChain& chain, const ChainData& data, MatX& J) {
  point_jacobian(chain, data, chain.num_joints() - 1, Vec3::Zero(), J);
}

}  // namespace hyplan::kinematics
