#include "hyplan/model/hybrid_arm.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>

#include "hyplan/core/check.hpp"
#include "hyplan/core/se3.hpp"

namespace hyplan {

using kinematics::ChainData;

VecX ArmState::velocity() const {
  VecX u(qd_r.size() + 6 + v_n.size());
  velocity(u);
  return u;
}

void ArmState::velocity(Ref<VecX> u) const {
  const Eigen::Index k = qd_r.size();
  HYPLAN_DEMAND(u.size() == k + 6 + v_n.size());
  u.head(k) = qd_r;
  u.segment<6>(k) = xi_P;
  u.tail(v_n.size()) = v_n;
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
  elements_ = CorotationalElements(assembler_.pattern());
  elements_.add_hexes(fem_);
  x_rest_ = flatten_rows3(mesh.nodes);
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
  build_projection();
}

void HybridArm::build_projection() {
  const int N = fem_.num_nodes(), nF = static_cast<int>(first_.size());
  const int nb = 3 * (nF + static_cast<int>(last_.size())), r = k_ + 6, nd = num_dofs();
  b_index_.assign(3 * N, -1);
  dof_column_.assign(3 * N, 0);
  for (int i = 0; i < nF; ++i)
    for (int c = 0; c < 3; ++c) b_index_[3 * first_[i] + c] = 3 * i + c;
  for (size_t i = 0; i < last_.size(); ++i)
    for (int c = 0; c < 3; ++c) {
      b_index_[3 * last_[i] + c] = 3 * (nF + static_cast<int>(i)) + c;
      dof_column_[3 * last_[i] + c] = k_;
    }
  for (int a = 0; a < num_free_nodes(); ++a)
    for (int c = 0; c < 3; ++c) dof_column_[3 * free_nodes_[a] + c] = free_offset() + 3 * a + c;
  auto width = [&](int b) { return b < 3 * nF ? k_ : 6; };
  auto slot_in = [](const SpMat& S, int row, int col) {
    const int* inner = S.innerIndexPtr();
    const int* e = inner + S.outerIndexPtr()[col + 1];
    const int* p = std::lower_bound(inner + S.outerIndexPtr()[col], e, row);
    return p != e && *p == row ? static_cast<int>(p - inner) : -1;
  };
  // J: dense k (first layer) or 6 (last layer) columns per layer row, identity for free nodes
  std::vector<Triplet> t;
  for (int d = 0; d < 3 * N; ++d) {
    const int b = b_index_[d];
    if (b < 0) {
      t.emplace_back(d, dof_column_[d], 1.0);
    } else {
      for (int c = 0; c < width(b); ++c) t.emplace_back(d, dof_column_[d] + c, 0.0);
    }
  }
  j_pattern_.resize(3 * N, nd);
  j_pattern_.setFromTriplets(t.begin(), t.end());
  j_pattern_.makeCompressed();
  std::vector<int> b_dof(nb);
  for (int d = 0; d < 3 * N; ++d)
    if (b_index_[d] >= 0) b_dof[b_index_[d]] = d;
  j_slots_.assign(static_cast<size_t>(nb) * r, -1);
  for (int b = 0; b < nb; ++b)
    for (int c = 0; c < r; ++c) j_slots_[static_cast<size_t>(b) * r + c] = slot_in(j_pattern_, b_dof[b], c);
  // A_q, K_q, M_q: the rigid block (r×r), the layer-to-free couplings, the free-free entries
  const SpMat& P = assembler_.pattern();
  t.clear();
  for (int a = 0; a < r; ++a)
    for (int b = 0; b < r; ++b) t.emplace_back(a, b, 0.0);
  for (int j = 0; j < P.outerSize(); ++j)
    for (SpMat::InnerIterator it(P, j); it; ++it) {
      const int i = static_cast<int>(it.row()), bi = b_index_[i], bj = b_index_[j];
      if (bi < 0 && bj < 0) {
        t.emplace_back(dof_column_[i], dof_column_[j], 0.0);
      } else if (bi >= 0 && bj < 0) {
        for (int c = 0; c < width(bi); ++c) {
          t.emplace_back(dof_column_[i] + c, dof_column_[j], 0.0);
          t.emplace_back(dof_column_[j], dof_column_[i] + c, 0.0);
        }
      }
    }
  q_pattern_.resize(nd, nd);
  q_pattern_.setFromTriplets(t.begin(), t.end());
  q_pattern_.makeCompressed();
  auto slot = [&](int row, int col) {
    const int s = slot_in(q_pattern_, row, col);
    HYPLAN_DEMAND(s >= 0);
    return s;
  };
  for (int j = 0; j < P.outerSize(); ++j)
    for (SpMat::InnerIterator it(P, j); it; ++it) {
      const int v = static_cast<int>(&it.value() - P.valuePtr());
      const int i = static_cast<int>(it.row()), bi = b_index_[i], bj = b_index_[j];
      if (bi < 0 && bj < 0) {
        nn_src_.push_back(v);
        nn_dst_.push_back(slot(dof_column_[i], dof_column_[j]));
      } else if (bi >= 0 && bj < 0) {
        const int s0 = slot(dof_column_[i], dof_column_[j]);
        // the rows of one block are contiguous in the free column (rows sorted, block complete)
        for (int c = 1; c < width(bi); ++c) HYPLAN_DEMAND(slot(dof_column_[i] + c, dof_column_[j]) == s0 + c);
        bn_src_.push_back(v);
        bn_row_.push_back(bi);
        bn_dst_.push_back(s0);
      } else if (bi >= 0 && bj >= 0) {
        bb_src_.push_back(v);
        bb_i_.push_back(bi);
        bb_j_.push_back(bj);
      }
    }
  for (int j = r; j < nd; ++j)
    for (SpMat::InnerIterator it(q_pattern_, j); it; ++it)
      if (it.row() < r) {
        mirror_src_.push_back(static_cast<int>(&it.value() - q_pattern_.valuePtr()));
        mirror_dst_.push_back(slot(j, static_cast<int>(it.row())));
      }
  tl_slots_.resize(static_cast<size_t>(r) * r);
  for (int b = 0; b < r; ++b)
    for (int a = 0; a < r; ++a) tl_slots_[a + r * b] = slot(a, b);
  // per slot of A_q's pattern, its free-free entry of X (−1: none), for project()'s first pass
  slot_src_.assign(static_cast<size_t>(q_pattern_.nonZeros()), -1);
  for (size_t e = 0; e < nn_src_.size(); ++e) {
    HYPLAN_DEMAND(slot_src_[static_cast<size_t>(nn_dst_[e])] < 0);  // one entry per slot
    slot_src_[static_cast<size_t>(nn_dst_[e])] = nn_src_[e];
  }
  // project()'s first step for the constant mass, done once
  mq_nn_.assign(static_cast<size_t>(q_pattern_.nonZeros()), 0.0);
  const double* mx = M_x_.valuePtr();
  for (size_t e = 0; e < nn_src_.size(); ++e) mq_nn_[static_cast<size_t>(nn_dst_[e])] += mx[nn_src_[e]];
}

void HybridArm::project(const SpMat& X, ArmWorkspace& ws, SpMat& Q, const std::vector<double>* nn_base) const {
  const int r = k_ + 6, nF3 = 3 * static_cast<int>(first_.size());
  const double* x = X.valuePtr();
  double* q = Q.valuePtr();
  if (nn_base) {
    HYPLAN_DEMAND(static_cast<Eigen::Index>(nn_base->size()) == Q.nonZeros());
    std::copy(nn_base->begin(), nn_base->end(), q);
  } else {
    // Q_nn = X_nn and zeros elsewhere, slot by slot (0 + x: the bits of adding into a zeroed Q)
    const size_t nq = slot_src_.size();
    for (size_t k = 0; k < nq; ++k) {
      const int e = slot_src_[k];
      q[k] = e >= 0 ? 0.0 + x[e] : 0.0;
    }
  }
  // (J_Bᵀ: a boundary row's k or 6 Jacobian entries contiguous)
  ws.J_Bt = ws.J_B.transpose();
  const int nbr = static_cast<int>(ws.J_Bt.rows());
  const double* jbt = ws.J_Bt.data();
  for (size_t e = 0; e < bn_src_.size(); ++e) {
    const int b = bn_row_[e];
    const int c0 = b < nF3 ? 0 : k_, w = b < nF3 ? k_ : 6;
    const double v = x[bn_src_[e]];
    double* qc = q + bn_dst_[e];
    const double* jb = jbt + static_cast<size_t>(b) * nbr + c0;
    for (int c = 0; c < w; ++c) qc[c] += jb[c] * v;
  }
  for (size_t e = 0; e < mirror_src_.size(); ++e) q[mirror_dst_[e]] = q[mirror_src_[e]];
  // Q_BB = J_Bᵀ X_BB J_B from X_BB's entries (it is sparse: a layer's nodes couple to their ring
  // neighbours only), transposed so each entry is one contiguous (k+6)-axpy: T_Bᵀ = J_Bᵀ X_BBᵀ
  ws.T_Bt.setZero(r, ws.J_B.rows());
  for (size_t e = 0; e < bb_src_.size(); ++e) ws.T_Bt.col(bb_i_[e]) += x[bb_src_[e]] * ws.J_Bt.col(bb_j_[e]);
  ws.Q_BB.noalias() = ws.J_Bt * ws.T_Bt.transpose();
  for (int b = 0; b < r; ++b)
    for (int a = 0; a < r; ++a) q[tl_slots_[a + r * b]] += ws.Q_BB(a, b);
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
  elements_.clear(ws.blocks);
  ws.M_x = M_x_;
  ws.J = j_pattern_;
  const int nb = 3 * static_cast<int>(first_.size() + last_.size()), r = k_ + 6;
  ws.J_B = MatX::Zero(nb, r);
  ws.J_Bt = MatX::Zero(r, nb);
  ws.T_Bt = MatX::Zero(r, nb);
  ws.Q_BB = MatX::Zero(r, r);
  ws.A = q_pattern_;
  ws.K_q = q_pattern_;
  ws.M_q = q_pattern_;
  return ws;
}

void HybridArm::update_kinematics(const ArmState& s, ArmWorkspace& ws) const {
  HYPLAN_THROW_UNLESS(s.q_r.size() == k_ && s.x_n.size() == 3 * num_free_nodes(),
                      "arm state: wrong sizes");
  ws.X_WE = chain_map_.apply(s.q_r, ws.chain);
  ws.xf.resize(3 * static_cast<Eigen::Index>(first_.size()));
  ws.xl.resize(3 * static_cast<Eigen::Index>(last_.size()));
  first_map_.apply(s.q_r, ws.chain, ws.xf);
  last_map_.apply(s.p_WP, s.q_WP, ws.xl);
  const VecX& xf = ws.xf;
  const VecX& xl = ws.xl;
  for (size_t i = 0; i < first_.size(); ++i) ws.x.row(first_[i]) = xf.segment<3>(3 * i).transpose();
  for (size_t i = 0; i < last_.size(); ++i) ws.x.row(last_[i]) = xl.segment<3>(3 * i).transpose();
  for (int a = 0; a < num_free_nodes(); ++a)
    ws.x.row(free_nodes_[a]) = s.x_n.segment<3>(3 * a).transpose();
  // the mapping Jacobian J = ∂x/∂u (eq. 3): dense layer rows J_B, identity rows (fixed pattern)
  chain_map_.jacobian_dense(ws.chain, ws.J_chain);
  const Mat3 R_WE = ws.X_WE.linear(), R_WP = s.q_WP.toRotationMatrix();
  const MatX3& r_first = first_map_.rigid_mapping().offsets();
  const MatX3& r_last = last_map_.offsets();
  const int nF = static_cast<int>(first_.size());
  for (int i = 0; i < nF; ++i) {
    const Vec3 a = R_WE * r_first.row(i).transpose();
    for (int j = 0; j < k_; ++j) {
      const Vec3 v = ws.J_chain.block<3, 1>(0, j), w = ws.J_chain.block<3, 1>(3, j);
      ws.J_B.block<3, 1>(3 * i, j) = v + w.cross(a);
    }
  }
  for (size_t i = 0; i < last_.size(); ++i) {
    const int b = 3 * (nF + static_cast<int>(i));
    ws.J_B.block<3, 3>(b, k_).setIdentity();
    ws.J_B.block<3, 3>(b, k_ + 3) = -skew(R_WP * r_last.row(i).transpose());
  }
  const int r = k_ + 6;
  double* jv = ws.J.valuePtr();
  for (Eigen::Index b = 0; b < ws.J_B.rows(); ++b)
    for (int c = 0; c < r; ++c) {
      const int sl = j_slots_[static_cast<size_t>(b) * r + c];
      if (sl >= 0) jv[sl] = ws.J_B(b, c);
    }
}

StatusReport HybridArm::assemble(const ArmState& s, double h, ArmWorkspace& ws) const {
  HYPLAN_THROW_UNLESS(std::isfinite(h) && h > 0, "time_step: expected a finite value > 0 s, got " << h);
  update_kinematics(s, ws);
  ws.h = h;
  const double alpha = params_.fem.damping.mass, beta = params_.fem.damping.stiffness;
  // node space: co-rotational forces and tangent
  // (CorotationalElements: f = Σ R M̃ sym(I − R) − K⁺ (x − X), the same forces as
  // compute_elastic_forces to rounding)
  ws.d = Eigen::Map<const VecX>(ws.x.data(), ws.x.size()) - x_rest_;
  ws.forces.f.setZero(fem_.num_dofs());
  ws.forces.R.resize(static_cast<size_t>(elements_.elements()));
  elements_.clear(ws.blocks);
  elements_.evaluate(ws.d.data(), ws.blocks.data(), ws.forces.f.data(), ws.forces.R.data());
  elements_.write(ws.blocks.data(), ws.K_x.valuePtr());
  // f −= K⁺ d by rows: K⁺ and its pattern are exactly symmetric (the assembler mirrors one
  // triangle), so row i is column i, and each f_i takes the terms −K_ij d_j in the order j of the
  // column-wise product (Eigen's sparse × dense), accumulated in a register instead of scattered
  {
    const int* outer = ws.K_x.outerIndexPtr();
    const int* inner = ws.K_x.innerIndexPtr();
    const double* kv = ws.K_x.valuePtr();
    const double* d = ws.d.data();
    double* f = ws.forces.f.data();
    const Eigen::Index n = ws.K_x.cols();
    for (Eigen::Index i = 0; i < n; ++i) {
      double fi = f[i];
      for (int p = outer[i]; p < outer[i + 1]; ++p) fi -= kv[p] * d[inner[p]];
      f[i] = fi;
    }
  }
  // projection (eq. 6) into the fixed pattern of A_q
  project(ws.K_x, ws, ws.K_q);
  project(ws.M_x, ws, ws.M_q, &mq_nn_);  // (M_x is constant: its free-node part is mq_nn_)
  // robot links: joint-space mass and gravity torques
  const SE3& X_WB = params_.X_WB;
  const Mat3 R_WB = X_WB.linear();
  ws.M_robot.setZero(k_, k_);
  ws.tau_robot_g.setZero(k_);
  for (const LinkMass& lm : link_masses_) {
    const SE3 X_BL = kinematics::body_pose(ws.chain, lm.body);
    const Vec3 p_B = X_BL * lm.com_L;
    kinematics::point_jacobian(params_.chain, ws.chain, lm.body, p_B, ws.J6);
    ws.Jv.resize(3, k_);
    ws.Jw.resize(3, k_);
    ws.IJw.resize(3, k_);
    ws.Jv.noalias() = R_WB * ws.J6.topRows<3>();
    ws.Jw.noalias() = R_WB * ws.J6.bottomRows<3>();
    const Mat3 R_WL = R_WB * X_BL.linear();
    const Mat3 I_W = R_WL * lm.inertia_L * R_WL.transpose();
    ws.IJw.noalias() = I_W * ws.Jw;
    ws.M_robot.noalias() += lm.mass * ws.Jv.transpose() * ws.Jv;
    ws.M_robot.noalias() += ws.Jw.transpose() * ws.IJw;
    ws.tau_robot_g.noalias() += ws.Jv.transpose() * (lm.mass * params_.gravity);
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
  const int r = k_ + 6;
  double* mq = ws.M_q.valuePtr();
  for (int j = 0; j < k_; ++j)
    for (int i = 0; i < k_; ++i) mq[tl_slots_[i + r * j]] += ws.M_robot(i, j);
  for (int j = 0; j < 6; ++j)
    for (int i = 0; i < 6; ++i) mq[tl_slots_[k_ + i + r * (k_ + j)]] += ws.M_probe(i, j);
  // eq. 7, entry by entry on the common pattern
  // (static frames, ws.inertia 0: the mass and damping terms on the joints' own block only)
  const double mu = ws.inertia;
  const double c1 = 1.0 + h * alpha, c2 = mu * h * beta + h * h;
  ws.u.resize(k_ + 6 + s.v_n.size());
  s.velocity(ws.u);
  ws.y_x = ws.forces.f + f_gravity_x_;
  ws.tau.noalias() = ws.J.transpose() * ws.y_x;
  ws.tau.head(k_) += ws.tau_robot_g;
  ws.tau.segment<6>(k_) += ws.tau_probe;
  // one pass over the columns of the common pattern of A_q, M_q, K_q: A = c₁M + c₂K and
  // b = hτ − (hα M + c₂ K) u
  ws.b = h * ws.tau;
  {
    const Eigen::Index n = ws.A.cols();
    const int* outer = ws.A.outerIndexPtr();
    const int* inner = ws.A.innerIndexPtr();
    const double* kq = ws.K_q.valuePtr();
    double* av = ws.A.valuePtr();
    const double* u = ws.u.data();
    double* b = ws.b.data();
    for (Eigen::Index j = 0; j < n; ++j) {
      const double mj = h * alpha * u[j], kj = c2 * u[j];
      const bool joint_column = j < k_;
      for (int p = outer[j]; p < outer[j + 1]; ++p) {
        const double w = joint_column && inner[p] < k_ ? 1.0 : mu;  // (1: exactly the dynamic terms)
        av[p] = w * c1 * mq[p] + c2 * kq[p];
        b[inner[p]] -= w * mq[p] * mj + kq[p] * kj;
      }
    }
  }
  ws.z_b_factor = 0;  // b is new
  if (!ws.b.allFinite()) return {NumericStatus::not_finite, "arm right-hand side b_q is not finite"};
  const auto t0 = std::chrono::steady_clock::now();
  StatusReport st = ws.chol.compute(ws.A, ws.b, ws.z_b);  // with z_b = L⁻¹ P b in the same sweep
  ws.t_factor_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  if (!st.ok()) {
    st.cause = "arm system A_q: " + st.cause;
    return st;
  }
  ws.z_b_factor = ws.chol.factor_id();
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
