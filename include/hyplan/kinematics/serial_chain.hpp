#pragma once
/// @file serial_chain.hpp
/// Serial kinematic chains read from URDF (urdfdom), forward kinematics and geometric Jacobians.
///
/// Model/data split (Pinocchio): `SerialChain` is the constant model built once from a URDF;
/// `ChainData` holds the q-dependent quantities computed by `forward_kinematics`. Algorithms are
/// free functions over (model, data).
///
/// Frames (Drake monogram notation):
///  - B  the base link's frame (the chain's reference frame; every output is expressed in B);
///  - L_j the frame of the *moving link* j, i.e. the URDF frame of the child link of the j-th
///        moving joint of the chain (j = 0..n-1, chain order from base to tip);
///  - T  the tip link's frame (the tip link may sit after fixed joints, then X_L(n-1)T is
///  constant).
/// Fixed joints are folded into constant transforms. The motion of a joint is the KDL/URDF one:
/// X_PC(q) = X_PJ · Rot(axis, q) for revolute/continuous, X_PJ · Trans(axis · q) for prismatic,
/// with X_PJ the joint's <origin> and the axis expressed in the joint (= child link) frame.
///
/// Jacobians are 6×n, rows (vx, vy, vz, wx, wy, wz), both parts expressed in B (KDL's
/// ChainJntToJacSolver convention): column i = [z_i × (p − p_i); z_i] for a revolute joint,
/// [z_i; 0] for a prismatic one, zero for joints after the link the point is attached to.
/// Units: m, rad, kg, kg·m².
///
/// Not modelled: <mimic> (a mimic joint is an independent coordinate here), <dynamics>
/// damping/friction, <safety_controller>. forward_kinematics does not check or clamp joint limits;
/// callers compare with lower_limits()/upper_limits().

#include <limits>
#include <string>
#include <vector>

#include "hyplan/core/types.hpp"

namespace hyplan::kinematics {

enum class JointType {
  revolute,    ///< rotation about the axis, bounded by [lower, upper]
  continuous,  ///< rotation about the axis, unbounded (lower = -inf, upper = +inf)
  prismatic,   ///< translation along the axis [m], bounded by [lower, upper]
};

const char* to_string(JointType t);

/// Joint limits as in URDF <limit>: position [rad or m], effort [N·m or N], velocity [rad/s or
/// m/s].
struct JointLimits {
  double lower = -std::numeric_limits<double>::infinity();
  double upper = std::numeric_limits<double>::infinity();
  double effort = std::numeric_limits<double>::infinity();
  double velocity = std::numeric_limits<double>::infinity();
};

/// Rigid-body inertia of a URDF link, in the link frame L.
struct LinkInertia {
  double mass = 0.0;           ///< [kg]
  Vec3 p_LCm = Vec3::Zero();   ///< centre of mass in L [m]
  Mat3 I_Cm_L = Mat3::Zero();  ///< inertia tensor about the COM, expressed in L [kg·m²]
};

/// One moving joint of the chain and the link it moves.
struct ChainJoint {
  std::string name;  ///< URDF joint name
  JointType type = JointType::revolute;
  std::string child_link;  ///< URDF name of the moving link L_j
  /// Pose at q = 0 of the joint frame (= L_j at q = 0) in the previous moving link's frame
  /// (L_{j-1}, or B for j = 0); fixed joints in between are folded in.
  SE3 X_PJ = SE3::Identity();
  Vec3 axis_J = Vec3::UnitZ();  ///< unit joint axis in the joint frame (URDF <axis>, normalized)
  JointLimits limits;
};

/// A link of the URDF rigidly attached to a body of the chain (through fixed joints only).
struct ChainLink {
  std::string name;
  int body = -1;               ///< moving-link index j it rides on, or -1 for the base B
  SE3 X_AL = SE3::Identity();  ///< pose of the link frame in its body's frame (L_j, or B)
  LinkInertia inertia;         ///< in the link's own frame
};

/// The constant model of a serial chain between two links of a URDF.
struct SerialChain {
  std::string source;              ///< file path (or "<string>") it was read from, for messages
  std::string base_link;           ///< B
  std::string tip_link;            ///< T
  std::vector<ChainJoint> joints;  ///< n moving joints, base to tip
  /// Every link on the path base..tip plus the links attached to those through fixed joints
  /// (off-path branches behind a moving joint are not part of the chain).
  std::vector<ChainLink> links;
  SE3 X_LT = SE3::Identity();  ///< tip frame in the last moving link's frame (in B if n = 0)

  int num_joints() const { return static_cast<int>(joints.size()); }
  std::vector<std::string> joint_names() const;
  /// Index into `links` of the link called `name`; throws InputError if it is not in the chain.
  int link_index(const std::string& name) const;
  /// Lower / upper position limits as n-vectors (±inf for continuous joints).
  VecX lower_limits() const;
  VecX upper_limits() const;
  /// Inertia of moving body j (all its attached links lumped) in the frame L_j; j = -1: base.
  LinkInertia body_inertia(int j) const;
};

/// Reads the chain from base_link to tip_link of a URDF file. Throws InputError naming the file and
/// the offending element for: missing/unreadable file, malformed XML or URDF, unknown links, a base
/// that is not an ancestor of the tip, floating/planar joints on the path, zero axes, bad limits.
SerialChain load_serial_chain(const std::string& urdf_path, const std::string& base_link,
                              const std::string& tip_link);
/// Same from URDF text; `source` names it in messages.
SerialChain parse_serial_chain(const std::string& urdf_xml, const std::string& base_link,
                               const std::string& tip_link, const std::string& source = "<string>");

/// q-dependent kinematic quantities (filled by forward_kinematics). Preallocate once with
/// `ChainData data(chain)`; forward_kinematics does not allocate afterwards.
struct ChainData {
  ChainData() = default;
  explicit ChainData(const SerialChain& chain);
  VecX q;                      ///< the joint vector of the last update
  std::vector<SE3> X_BL;       ///< n poses of the moving links L_j in B
  SE3 X_BT = SE3::Identity();  ///< pose of the tip frame in B
  MatX3 z_B;                   ///< n×3: unit joint axes in B
  MatX3 p_BJ;                  ///< n×3: joint-frame origins in B [m]
};

/// Throws InputError unless q has the chain's size and only finite entries.
void check_joint_vector(const SerialChain& chain, ConstRef<VecX> q);

/// Forward kinematics of every moving link and of the tip. q: n joint values (chain order)
/// [rad, m for prismatic]. Validates q (InputError).
void forward_kinematics(const SerialChain& chain, ConstRef<VecX> q, ChainData& data);

/// Pose in B of a moving body (j in [-1, n), -1 = base): data.X_BL[j] or identity.
SE3 body_pose(const ChainData& data, int body);

/// 6×n geometric Jacobian of the point Q attached to body `body` (j in [-1, n); -1 gives zero),
/// at the position p_BQ (in B, current configuration). J is resized to 6×n.
void point_jacobian(const SerialChain& chain, const ChainData& data, int body, const Vec3& p_BQ,
                    MatX& J);

/// 6×n geometric Jacobian of the tip frame with its origin as reference point, expressed in B
/// (exactly KDL's ChainJntToJacSolver output): [v_BT; w_BT] = J q̇.
void tip_jacobian(const SerialChain& chain, const ChainData& data, MatX& J);

/// 6×n spatial Jacobian of the tip frame (Murray–Li–Sastry): the twist [v_s; w] with reference
/// point at B's origin, so that d/dt X_BT · X_BT⁻¹ = [w]× and v_s = ṗ_BT − w × p_BT.
/// Column i = [p_i × z_i; z_i] (revolute), [z_i; 0] (prismatic).
void tip_spatial_jacobian(const SerialChain& chain, const ChainData& data, MatX& J);

}  // namespace hyplan::kinematics
