#include "hyplan/model/hybrid_arm.hpp"

#include <cmath>

#include "hyplan/core/check.hpp"
#include "hyplan/core/se3.hpp"

namespace hyplan {

using kinematics::ChainData;

VecX ArmState::velocity() const {
  VecX u(qd_r.size() + 6 + v_n.size());
  u << qd_r, xi_P, v_n;
  return u;
}

void ArmState::set_velocity(ConstRef<VecX> u) {
  const Eigen::Index k = qd_r.size();
  HYPLAN_DEMAND(u.size() == k + 6 + v_n.size());
  qd_r = u.head(k);
  xi_P = u.segment<6>(k);
  v_n = u.tail(v_n.size());
}

SE3 ArmState::X_WP() const {
  SE3 X = SE3::Identity();
  X.linear() = q_WP.toRotationMatrix();
  X.translation() = p_WP;
  return X;
}

namespace {

HybridArmParams validated(HybridArmParams p) {
  const int k = p.chain.num_joints();
  HYPLAN_THROW_UNLESS(k >= 1, "robot: the chain " << p.chain.base_link << " -> " << p.chain.tip_link
                                                  << " has no moving joint");
  if (p.q0.size() == 0) p.q0 = VecX::Zero(k);
  HYPLAN_THROW_UNLESS(p.q0.size() == k, "robot.initial_joints: expected " << k << " values, got "
                                                                          << p.q0.size());
  kinematics::check_joint_vector(p.chain, p.q0);
  validate_material(p.material, "soft_part.material");
  HYPLAN_THROW_UNLESS(p.material.density > 0, "soft_part.material.density: expected > 0 kg/m^3");
  validate_damping(p.fem.damping, "soft_part.damping");
  const ProbeParams& pr = p.probe;
  HYPLAN_THROW_UNLESS(std::isfinite(pr.mass) && pr.mass > 0, "probe.mass: expected > 0 kg, got " << pr.mass);
  HYPLAN_THROW_UNLESS(std::isfinite(pr.length) && pr.length > 0,
                      "probe.length: expected > 0 m, got " << pr.length);
  HYPLAN_THROW_UNLESS(std::isfinite(pr.radius) && pr.radius > 0,
                      "probe.radius: expected > 0 m, got " << pr.radius);
  HYPLAN_THROW_UNLESS(pr.needle_dir_P.allFinite() && pr.needle_dir_P.norm() > 1e-12,
                      "probe.needle_direction: expected a non-zero vector");
  p.probe.needle_dir_P.normalize();
  HYPLAN_THROW_UNLESS(p.gravity.allFinite(), "gravity: expected finite components");
  return p;
}

Mat6 spatial_inertia_about_origin(double m, const Vec3& c, const Mat3& I_c) {
  // kinetic energy ½ m |v + ω×c|² + ½ ωᵀ I_c ω for the twist [v; ω] of the frame origin
  const Mat3 C = skew(c);
  Mat6 M;
  M.topLeftCorner<3, 3>() = m * Mat3::Identity();
  M.topRightCorner<3, 3>() = -m * C;
  M.bottomLeftCorner<3, 3>() = m * C;
  M.bottomRightCorner<3, 3>() = I_c - m * C * C;
  return M;
}

}  // namespace

HybridArm::HybridArm(HybridArmParams params)
    : params_(validated(std::move(params))),
      k_(params_.chain.num_joints()),
      chain_map_(params_.chain, params_.X_WB, params_.X_TE),
      first_map_(chain_map_, mapping::RigidMapping()) {
  // the cylinder, built in E: axis along E's z, first layer at E's origin
  fem_ = build_fem_model(make_cylinder_mesh(params_.cylinder), params_.material, params_.fem,
                         "soft_part");
  const HexMesh& mesh = fem_.mesh;
  first_ = mesh.node_set("first_layer");
  last_ = mesh.node_set("last_layer");
  const int N = mesh.num_nodes();
  node_kind_.assign(N, 2);
  node_slot_.assign(N, -1);
  MatX3 r_first(first_.size(), 3), r_last(last_.size(), 3);
  const Vec3 p_EP(0, 0, params_.cylinder.length);
  for (size_t i = 0; i < first_.size(); ++i) {
    node_kind_[first_[i]] = 0;
    node_slot_[first_[i]] = static_cast<int>(i);
    r_first.row(i) = mesh.nodes.row(first_[i]);
  }
  for (size_t i = 0; i < last_.size(); ++i) {
    node_kind_[last_[i]] = 1;
    node_slot_[last_[i]] = static_cast<int>(i);
    r_last.row(i) = mesh.nodes.row(last_[i]) - p_EP.transpose();
  }
  for (int n = 0; n < N; ++n)
    if (node_kind_[n] == 2) {
      node_slot_[n] = static_cast<int>(free_nodes_.size());
      free_nodes_.push_back(n);
    }
  first_map_ = mapping::ChainRigidMapping(chain_map_, mapping::RigidMapping(r_first));
  last_map_ = mapping::RigidMapping(r_last);
  assembler_ = HexAssembler(mesh.hexes, all_dofs(N), 3 * N);
  M_x_ = mass_matrix(fem_, assembler_);
  f_gravity_x_ = gravity_forces(fem_, params_.gravity);
  // probe: solid cylinder along P's z from 0 to length
  const ProbeParams& pr = params_.probe;
  probe_com_P_ = Vec3(0, 0, 0.5 * pr.length);
  const double Ixx = pr.mass * (3 * pr.radius * pr.radius + pr.length * pr.length) / 12.0;
  const Mat3 I_c = Vec3(Ixx, Ixx, 0.5 * pr.mass * pr.radius * pr.radius).asDiagonal();
  probe_inertia_P_ = spatial_inertia_about_origin(pr.mass, probe_com_P_, I_c);
  // robot links (moving bodies only; the base does not move)
  for (int j = 0; j < k_; ++j) {
    const kinematics::LinkInertia in = params_.chain.body_inertia(j);
    if (in.mass > 0) link_masses_.push_back({j, in.mass, in.p_LCm, in.I_Cm_L});
  }
}

ArmState HybridArm::initial_state() const {
  ArmState s;
  s.q_r = params_.q0;
  s.qd_r = VecX::Zero(k_);
  ChainData data = chain_map_.make_data();
  const SE3 X_WE = chain_map_.apply(params_.q0, data);
  const SE3 X_WP = X_WE * Eigen::Translation3d(0, 0, params_.cylinder.length);
  s.p_WP = X_WP.translation();
  s.q_WP = Quat(X_WP.linear()).normalized();
  s.xi_P.setZero();
  const int n = num_free_nodes();
  s.x_n.resize(3 * n);
  for (int a = 0; a < n; ++a)
    s.x_n.segment<3>(3 * a) = X_WE * Vec3(fem_.mesh.nodes.row(free_nodes_[a]).transpose());
  s.v_n = VecX::Zero(3 * n);
  return s;
}

ArmWorkspace HybridArm::make_workspace() const {
  ArmWorkspace ws;
  ws.chain = chain_map_.make_data();
  ws.x.resize(fem_.num_nodes(), 3);
  ws.K_x = assembler_.pattern();
  ws.M_x = M_x_;
  return ws;
}

void HybridArm::update_kinematics(const ArmState& s, ArmWorkspace& ws) const {
  HYPLAN_THROW_UNLESS(s.q_r.size() == k_ && s.x_n.size() == 3 * num_free_nodes(),
                      "arm state: wrong sizes");
  ws.X_WE = chain_map_.apply(s.q_r, ws.chain);
  const VecX xf = first_map_.apply(s.q_r, ws.chain);
  const VecX xl = last_map_.apply(s.p_WP, s.q_WP);
  for (size_t i = 0; i < first_.size(); ++i) ws.x.row(first_[i]) = xf.segment<3>(3 * i).transpose();
  for (size_t i = 0; i < last_.size(); ++i) ws.x.row(last_[i]) = xl.segment<3>(3 * i).transpose();
  for (int a = 0; a < num_free_nodes(); ++a)
    ws.x.row(free_nodes_[a]) = s.x_n.segment<3>(3 * a).transpose();
  // the mapping Jacobian J = ∂x/∂u (eq. 3): chain+rigid rows, rigid rows, identity rows
  const SpMat Jf = first_map_.jacobian(ws.chain);
  const SpMat Jl = last_map_.jacobian(s.q_WP);
  std::vector<Triplet> t;
  t.reserve(Jf.nonZeros() + Jl.nonZeros() + 3 * free_nodes_.size());
  for (int c = 0; c < Jf.outerSize(); ++c)
    for (SpMat::InnerIterator it(Jf, c); it; ++it) {
      const int node = first_[it.row() / 3];
      t.emplace_back(3 * node + it.row() % 3, c, it.value());
    }
  for (int c = 0; c < Jl.outerSize(); ++c)
    for (SpMat::InnerIterator it(Jl, c); it; ++it) {
      const int node = last_[it.row() / 3];
      t.emplace_back(3 * node + it.row() % 3, k_ + c, it.value());
    }
  for (int a = 0; a < num_free_nodes(); ++a)
    for (int c = 0; c < 3; ++c) t.emplace_back(3 * free_nodes_[a] + c, free_offset() + 3 * a + c, 1.0);
  ws.J.resize(fem_.num_dofs(), num_dofs());
  ws.J.setFromTriplets(t.begin(), t.end());
}

StatusReport HybridArm::assemble(const ArmState& s, double h, ArmWorkspace& ws) const {
  HYPLAN_THROW_UNLESS(std::isfinite(h) && h > 0, "time_step: expected a finite value > 0 s, got " << h);
  update_kinematics(s, ws);
  ws.h = h;
  const double alpha = params_.fem.damping.mass, beta = params_.fem.damping.stiffness;
  // node space: co-rotational forces and tangent
  compute_elastic_forces(fem_, ws.x, ws.forces);
  HexAssembler::set_zero(ws.K_x);
  assemble_stiffness_mass(fem_, ws.forces.R, assembler_, 1.0, 0.0, ws.K_x);
  // projection (eq. 6)
  const SpMat Jt = ws.J.transpose();
  ws.K_q = Jt * ws.K_x * ws.J;
  ws.M_q = Jt * ws.M_x * ws.J;
  // robot links: joint-space mass and gravity torques
  const SE3& X_WB = params_.X_WB;
  const Mat3 R_WB = X_WB.linear();
  ws.M_robot.setZero(k_, k_);
  ws.tau_robot_g.setZero(k_);
  MatX J6;
  for (const LinkMass& lm : link_masses_) {
    const SE3 X_BL = kinematics::body_pose(ws.chain, lm.body);
    const Vec3 p_B = X_BL * lm.com_L;
    kinematics::point_jacobian(params_.chain, ws.chain, lm.body, p_B, J6);
    const MatX Jv = R_WB * J6.topRows<3>(), Jw = R_WB * J6.bottomRows<3>();
    const Mat3 R_WL = R_WB * X_BL.linear();
    ws.M_robot.noalias() += lm.mass * Jv.transpose() * Jv;
    ws.M_robot.noalias() += Jw.transpose() * (R_WL * lm.inertia_L * R_WL.transpose()) * Jw;
    ws.tau_robot_g.noalias() += Jv.transpose() * (lm.mass * params_.gravity);
  }
  // probe: spatial inertia in world axes, gravity wrench and gyroscopic bias at P's origin
  const Mat3 R = s.q_WP.toRotationMatrix();
  Mat6 Rb = Mat6::Zero();
  Rb.topLeftCorner<3, 3>() = R;
  Rb.bottomRightCorner<3, 3>() = R;
  ws.M_probe = Rb * probe_inertia_P_ * Rb.transpose();
  {
    const double m = params_.probe.mass;
    const Vec3 c = R * probe_com_P_;
    const Vec3 w = s.xi_P.tail<3>();
    const Mat3 I_c = ws.M_probe.bottomRightCorner<3, 3>() + m * skew(c) * skew(c);
    const Vec3 wwc = w.cross(w.cross(c));
    ws.tau_probe.head<3>() = m * params_.gravity - m * wwc;
    ws.tau_probe.tail<3>() = c.cross(m * params_.gravity) - w.cross(I_c * w) - m * c.cross(wwc);
  }
  for (int i = 0; i < k_; ++i)
    for (int j = 0; j < k_; ++j) ws.M_q.coeffRef(i, j) += ws.M_robot(i, j);
  for (int i = 0; i < 6; ++i)
    for (int j = 0; j < 6; ++j) ws.M_q.coeffRef(k_ + i, k_ + j) += ws.M_probe(i, j);
  // eq. 7
  const double c1 = 1.0 + h * alpha, c2 = h * beta + h * h;
  ws.A = c1 * ws.M_q + c2 * ws.K_q;
  const VecX u = s.velocity();
  VecX tau = Jt * (ws.forces.f + f_gravity_x_);
  tau.head(k_) += ws.tau_robot_g;
  tau.segment<6>(k_) += ws.tau_probe;
  ws.b = h * tau - (h * alpha) * (ws.M_q * u) - c2 * (ws.K_q * u);
  if (!ws.b.allFinite()) return {NumericStatus::not_finite, "arm right-hand side b_q is not finite"};
  StatusReport st = ws.chol.compute(ws.A);
  if (!st.ok()) st.cause = "arm system A_q: " + st.cause;
  return st;
}

void HybridArm::integrate_positions(ArmState& s, double h) const {
  s.q_r += h * s.qd_r;
  mapping::integrate_frame(s.p_WP, s.q_WP, h * s.xi_P);
  s.x_n += h * s.v_n;
}

double HybridArm::kinetic_energy(const ArmState& s, const ArmWorkspace& ws) const {
  const VecX u = s.velocity();
  return 0.5 * u.dot(ws.M_q * u);
}

double HybridArm::elastic_energy(const ArmWorkspace& ws) const {
  return hyplan::elastic_energy(fem_, ws.x);
}

double HybridArm::potential_energy(const ArmState& s, const ArmWorkspace& ws) const {
  double V = 0;
  VecX x(fem_.num_dofs());
  for (int i = 0; i < fem_.num_nodes(); ++i) x.segment<3>(3 * i) = ws.x.row(i).transpose();
  V -= f_gravity_x_.dot(x);
  for (const LinkMass& lm : link_masses_) {
    const Vec3 p_W = params_.X_WB * (kinematics::body_pose(ws.chain, lm.body) * lm.com_L);
    V -= lm.mass * params_.gravity.dot(p_W);
  }
  V -= params_.probe.mass * params_.gravity.dot(s.X_WP() * probe_com_P_);
  return V;
}

SE3 HybridArm::X_W_tip(const ArmState& s) const { return s.X_WP() * params_.probe.X_PT; }

MatX HybridArm::probe_point_jacobian(const ArmState& s, const Vec3& p_W) const {
  MatX J = MatX::Zero(3, num_dofs());
  J.block<3, 3>(0, k_) = Mat3::Identity();
  J.block<3, 3>(0, k_ + 3) = -skew(p_W - s.p_WP);
  return J;
}

}  // namespace hyplan
