#include "hyplan/planning/frame.hpp"

#include <Eigen/Cholesky>
#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <sstream>

#include "hyplan/qp/active_set_qp.hpp"
#include <cmath>

#include "hyplan/core/check.hpp"
#include "hyplan/core/se3.hpp"

namespace hyplan {

namespace {
using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}


// World positions of the probe's capsule samples.
void probe_samples_W(const CoupledSystem& sys, const ArmState& s, MatX3& out) {
  const SE3 X = s.X_WP();
  out.resize(sys.probe_samples_P.rows(), 3);
  for (Eigen::Index i = 0; i < out.rows(); ++i)
    out.row(i) = (X * Vec3(sys.probe_samples_P.row(i).transpose())).transpose();
}

// The direct-mode MCP (eq. 11): k equality rows (actuators) and Signorini rows (contacts). The
// actuator rows are eliminated exactly (Schur complement of W_aa), the contact LCP on the reduced
// W_cc − W_ca W_aa⁻¹ W_ac is solved by projected Gauss-Seidel, and, if GS stops at its sweep cap,
// its active set is polished by exact solves (a few principal pivots) before the residual test.
struct McpSolution {
  bool ok = false;
  VecX lambda;
  std::string status, cause;
  int iterations = 0;     ///< Gauss-Seidel sweeps
  int qp_iterations = 0;  ///< working-set changes of the QP finish (0: GS alone converged)
  bool qp_finish = false; ///< the returned λ came from the QP finish
  double residual = 0;
};

McpSolution solve_direct_mcp(const MatX& W, const VecX& d0, int k, const constraint::GsSettings& gs,
                             const VecX& warm) {
  McpSolution out;
  const int n = static_cast<int>(W.rows()), c = n - k;
  Eigen::LDLT<MatX> Waa(W.topLeftCorner(k, k));
  if (k > 0 && (Waa.info() != Eigen::Success || !Waa.isPositive())) {
    out.status = "zero_diagonal";
    out.cause = "actuator compliance W_aa is not positive definite";
    return out;
  }
  out.lambda.resize(n);
  if (c == 0) {  // actuators only (Eigen's LDLT solve of an empty right-hand side is UB: UBSan)
    if (k > 0) out.lambda = -Waa.solve(d0.head(k));
    out.status = "converged";
    out.ok = true;
    return out;
  }
  const MatX Wac = W.topRightCorner(k, c);
  MatX Wr = W.bottomRightCorner(c, c);
  VecX dr = d0.tail(c);
  if (k > 0) {
    Wr -= Wac.transpose() * Waa.solve(Wac);
    dr -= Wac.transpose() * Waa.solve(d0.head(k));
  }
  VecX lc = VecX::Zero(c);
  std::vector<constraint::RowType> types(c, constraint::RowType::signorini);
  if (c > 0) {
    const constraint::GsResult r = constraint::solve_gauss_seidel(Wr, dr, types, gs, warm.tail(c));
    out.iterations = r.iterations;
    out.status = constraint::to_string(r.status);
    out.cause = r.cause;
    if (r.status != constraint::GsStatus::converged && r.status != constraint::GsStatus::max_iterations)
      return out;
    lc = r.lambda;
    if (r.status == constraint::GsStatus::max_iterations) {
      // GS stalls on degenerate contact sets (many samples of a rigid probe on a coarse grid
      // make Wr rank-deficient): finish with the equivalent convex QP
      // min ½λᵀWrλ + drᵀλ, λ ≥ 0 (its KKT conditions are the LCP), warm-started at GS's point
      qp::QpProblem q;
      q.H = 0.5 * (Wr + Wr.transpose());
      q.g = dr;
      q.A.resize(0, c);
      q.lbA.resize(0);
      q.ubA.resize(0);
      q.lb = VecX::Zero(c);
      q.ub = VecX::Constant(c, std::numeric_limits<double>::infinity());
      qp::QpWarmStart w;
      w.x = lc;
      const qp::QpResult qr = qp::solve_qp(q, {}, w);
      if (qr.status == qp::QpStatus::optimal &&
          constraint::mcp_residual(Wr, dr, types, qr.x) < constraint::mcp_residual(Wr, dr, types, lc)) {
        lc = qr.x.cwiseMax(0.0);
        out.qp_finish = true;
      }
      out.qp_iterations = qr.iterations;
    }
    out.residual = constraint::mcp_residual(Wr, dr, types, lc);
    out.status = out.residual <= gs.tolerance ? "converged" : "max_iterations";
  }
  out.lambda.tail(c) = lc;
  if (k > 0) out.lambda.head(k) = -Waa.solve(d0.head(k) + Wac * lc);
  out.ok = true;
  return out;
}
// One side's constraint rows keep only the columns they touch (FrameWorkspace::SideRows).
void begin_rows(FrameWorkspace::SideRows& r, int n) {
  if (static_cast<int>(r.pos.size()) != n) {
    r.pos.assign(static_cast<size_t>(n), -1);
    r.cols.reserve(static_cast<size_t>(n));
  } else {
    for (int j : r.cols) r.pos[static_cast<size_t>(j)] = -1;
  }
  r.cols.clear();
}
inline void touch(FrameWorkspace::SideRows& r, int j) {
  if (r.pos[static_cast<size_t>(j)] < 0) {
    r.pos[static_cast<size_t>(j)] = 0;
    r.cols.push_back(j);
  }
}
// columns in increasing order (the products below then sum in the order a dense H would)
void end_columns(FrameWorkspace::SideRows& r, int m) {
  std::sort(r.cols.begin(), r.cols.end());
  for (size_t a = 0; a < r.cols.size(); ++a) r.pos[static_cast<size_t>(r.cols[a])] = static_cast<int>(a);
  r.rows = m;
  const size_t room = static_cast<size_t>(m) * r.pos.size();
  if (r.values.size() < room) r.values.resize(room);
  r.H().setZero();
}
inline double& at(FrameWorkspace::SideRows& r, int i, int j) {
  return r.values[static_cast<size_t>(i) + static_cast<size_t>(r.rows) * static_cast<size_t>(r.pos[static_cast<size_t>(j)])];
}
// the dense e × n effector Jacobian's non-zero columns
void touch_nonzero_columns(FrameWorkspace::SideRows& r, const MatX& He) {
  for (Eigen::Index j = 0; j < He.cols(); ++j)
    if (He.rows() > 0 && He.col(j).cwiseAbs().maxCoeff() > 0) touch(r, static_cast<int>(j));
}
// the first len values of the scratch vector (sized once for the larger side)
Eigen::VectorBlock<VecX> scratch(VecX& v, size_t len, size_t room) {
  if (static_cast<size_t>(v.size()) < room) v.resize(static_cast<Eigen::Index>(room));
  return v.head(static_cast<Eigen::Index>(len));
}

// W_side = H A⁻¹ Hᵀ for one side's rows H (m × the columns S they touch). With |S| ≤ rows (the arm
// side: actuator and probe-twist columns only) W = H_S (A⁻¹)_SS H_Sᵀ from |S| unit right-hand
// sides; otherwise W = YᵀY, Y = L⁻¹ P Hᵀ over the non-zero rows. Both use one triangular solve
// (CholmodSolver::inverse_gram_rows) whose right-hand sides live on S.
void side_compliance(CholmodSolver& chol, const FrameWorkspace::SideRows& r, FrameWorkspace::Compliance& cw) {
  const Eigen::Map<const MatX> H = r.H();
  const int m = static_cast<int>(H.rows()), ns = static_cast<int>(r.cols.size());
  cw.rows.reserve(static_cast<size_t>(m));
  cw.rows.clear();
  for (int i = 0; i < m; ++i)
    if (ns > 0 && H.row(i).cwiseAbs().maxCoeff() > 0) cw.rows.push_back(i);
  const int nr = static_cast<int>(cw.rows.size());
  cw.Wside.setZero(m, m);
  cw.path = FrameWorkspace::Compliance::none;
  if (ns == 0 || nr == 0) return;
  cw.path = ns <= nr ? FrameWorkspace::Compliance::columns : FrameWorkspace::Compliance::rows_path;
  // (E, Z, ZH and G live in buffers of m × m values, the most any of them needs with m rows
  // (ns ≤ nr ≤ m on the columns path), grown with m and never shrunk: which path a side takes,
  // and its sizes, change with the contact set from frame to frame even when m does not)
  const size_t room = static_cast<size_t>(m) * static_cast<size_t>(m);
  for (std::vector<double>* v : {&cw.e_buf, &cw.z_buf, &cw.zh_buf, &cw.g_buf})
    if (v->size() < room) v->resize(room);
  if (ns <= nr) {
    Eigen::Map<MatX> E(cw.e_buf.data(), ns, ns), Z(cw.z_buf.data(), ns, ns), ZH(cw.zh_buf.data(), ns, m);
    E.setIdentity();
    chol.inverse_gram_rows(r.cols, E, Z);
    ZH.noalias() = Z * H.transpose();  // Z H_Sᵀ
    cw.Wside.noalias() = H * ZH;
  } else {
    const size_t ht_room = r.pos.size() * static_cast<size_t>(m);
    if (cw.ht.size() < ht_room) cw.ht.resize(ht_room);
    Eigen::Map<MatX> Ht(cw.ht.data(), ns, nr);  // H_Sᵀ over the non-zero rows
    for (int a = 0; a < nr; ++a) Ht.col(a) = H.row(cw.rows[a]).transpose();
    Eigen::Map<MatX> G(cw.g_buf.data(), nr, nr);
    chol.inverse_gram_rows(r.cols, Ht, G);
    for (int b = 0; b < nr; ++b)
      for (int a = 0; a < nr; ++a) cw.Wside(cw.rows[a], cw.rows[b]) = G(a, b);
  }
}
// The free motion's violations δ += H A⁻¹ b from z = L⁻¹ P b and the compliance's forward solve
// Y = L⁻¹ P B (CholmodSolver::gram_rhs_dot): B = E_S (columns path) gives (A⁻¹ b)_S = Yᵀ z, then
// H_S times it; B = H_Sᵀ over the non-zero rows (rows path) gives those rows of H A⁻¹ b directly.
void add_free_violations(CholmodSolver& chol, const FrameWorkspace::SideRows& r,
                         const FrameWorkspace::Compliance& cw, const VecX& z, VecX& scratch_v, VecX& delta) {
  const size_t room = r.pos.size() + static_cast<size_t>(r.rows);
  if (cw.path == FrameWorkspace::Compliance::columns) {
    auto t = scratch(scratch_v, r.cols.size(), room);
    chol.gram_rhs_dot(z, t);
    delta.noalias() += r.H() * t;
  } else if (cw.path == FrameWorkspace::Compliance::rows_path) {
    auto t = scratch(scratch_v, cw.rows.size(), room);
    chol.gram_rhs_dot(z, t);
    for (size_t a = 0; a < cw.rows.size(); ++a) delta(cw.rows[a]) += t(static_cast<Eigen::Index>(a));
  }
}
// z += s · L⁻¹ P Hᵀ λ (λ on the first nl rows; the effector rows carry no force), from the same Y:
// Hᵀλ = E_S (H_Sᵀ λ) on the columns path, = B (λ on the non-zero rows) on the rows path
void add_corrective(CholmodSolver& chol, const FrameWorkspace::SideRows& r,
                    const FrameWorkspace::Compliance& cw, const VecX& lambda, double s, VecX& scratch_v, VecX& z) {
  const int nl = static_cast<int>(lambda.size());
  const size_t room = r.pos.size() + static_cast<size_t>(r.rows);
  if (cw.path == FrameWorkspace::Compliance::columns) {
    auto c = scratch(scratch_v, r.cols.size(), room);
    c.noalias() = r.H().topRows(nl).transpose() * lambda;
    chol.gram_rhs_add(c, s, z);
  } else if (cw.path == FrameWorkspace::Compliance::rows_path) {
    auto c = scratch(scratch_v, cw.rows.size(), room);
    for (size_t a = 0; a < cw.rows.size(); ++a) c(static_cast<Eigen::Index>(a)) = cw.rows[a] < nl ? lambda(cw.rows[a]) : 0.0;
    chol.gram_rhs_add(c, s, z);
  }
}
// δ += H_S x_S
void add_rows_times(const FrameWorkspace::SideRows& r, const VecX& x, VecX& scratch_v, VecX& delta) {
  const size_t ns = r.cols.size();
  auto xS = scratch(scratch_v, ns, r.pos.size());
  for (size_t a = 0; a < ns; ++a) xS(static_cast<Eigen::Index>(a)) = x(r.cols[a]);
  delta.noalias() += r.H() * xS;
}
// A fingerprint of what the contacts depend on: the probe pose and the tissue positions (FNV-1a
// over their bytes).
std::uint64_t contact_key(const CoupledState& s) {
  std::uint64_t h = 1469598103934665603ull;
  auto mix = [&h](const double* v, Eigen::Index n) {
    const auto* b = reinterpret_cast<const unsigned char*>(v);
    for (size_t i = 0; i < static_cast<size_t>(n) * sizeof(double); ++i) h = (h ^ b[i]) * 1099511628211ull;
  };
  mix(s.arm.p_WP.data(), 3);
  mix(s.arm.q_WP.coeffs().data(), 4);
  mix(s.tissue.p.data(), s.tissue.p.size());
  return h;
}

// The contacts of the probe with the wall at state s (the wall mapped from the tissue grid, the
// BVH built or refitted), into ws.contacts; kept when ws.contacts_key says they are s's already.
void detect_frame_contacts(const CoupledSystem& sys, const CoupledState& s, FrameWorkspace& ws) {
  const std::uint64_t key = contact_key(s);
  if (ws.contacts_key != 0 && ws.contacts_key == key) return;  // (contact_min_gap found them)
  ws.contacts_key = key;
  ws.contacts.clear();
  if (!sys.wall) return;
  // the wall's vertices x_v = Σ_g w_vg p_g, by rows of the weights (the products and sums of the
  // jacobian's (W ⊗ I₃) p, in its order: grid nodes ascending)
  if (!ws.bvh_built) ws.wall_weights = sys.wall->map.weights();
  const Eigen::Index nv = ws.wall_weights.rows();
  ws.wall_V.resize(nv, 3);
  {
    const int* outer = ws.wall_weights.outerIndexPtr();
    const int* inner = ws.wall_weights.innerIndexPtr();
    const double* w = ws.wall_weights.valuePtr();
    const double* p = s.tissue.p.data();
    for (Eigen::Index v = 0; v < nv; ++v) {
      double x = 0.0, y = 0.0, z = 0.0;
      for (int k = outer[v]; k < outer[v + 1]; ++k) {
        const double* pg = p + 3 * inner[k];
        x += w[k] * pg[0];
        y += w[k] * pg[1];
        z += w[k] * pg[2];
      }
      ws.wall_V(v, 0) = x;
      ws.wall_V(v, 1) = y;
      ws.wall_V(v, 2) = z;
    }
  }
  if (!ws.bvh_built) {
    // leaves of 16 faces: the multi-side contact query opens fewer nodes (detection 0.21 → 0.17
    // ms/frame on the default scene against leaves of 4; 8 and 32 in between or equal)
    ws.bvh.build(ws.wall_V, sys.wall->faces, 16);
    ws.bvh_built = true;
  } else {
    ws.bvh.refit(ws.wall_V);
  }
  probe_samples_W(sys, s.arm, ws.samples_W);
  detect_contacts(ws.bvh, ws.samples_W, sys.probe_radius, sys.contact, ws.contacts);
}
}  // namespace

double contact_min_gap(const CoupledSystem& sys, const CoupledState& s, FrameWorkspace& ws) {
  detect_frame_contacts(sys, s, ws);
  double g = std::numeric_limits<double>::infinity();
  for (const Contact& c : ws.contacts) g = std::min(g, c.gap);
  return g;
}

CoupledState initial_coupled_state(const CoupledSystem& sys) {
  CoupledState s;
  s.arm = sys.arm->initial_state();
  s.tissue = sys.tissue->rest_state();
  s.lambda_a = VecX::Zero(sys.arm->num_joints());
  s.lambda_c = VecX::Zero(0);
  return s;
}

FrameWorkspace make_frame_workspace(const CoupledSystem& sys) {
  FrameWorkspace ws;
  ws.arm = sys.arm->make_workspace();
  ws.tissue = sys.tissue->make_workspace();
  // The constraint rows touch fixed sets of coordinates: on the arm side the actuated joints and
  // the probe twist, on the tissue side the grid nodes of the cells that hold rectum-wall
  // vertices (the barycentric map is constant). Eliminated last, these make the compliance's
  // triangular solves (inverse_gram) run only through the factors' trailing blocks.
  const HybridArm& arm = *sys.arm;
  std::vector<int> arm_last;
  for (int i = 0; i < arm.num_joints(); ++i) arm_last.push_back(i);
  for (int i = 0; i < 6; ++i) arm_last.push_back(arm.probe_offset() + i);
  ws.arm.chol.set_eliminate_last(arm_last);
  if (sys.wall) {
    std::vector<int> tissue_last;
    const auto& Wv = sys.wall->weights_by_vertex;
    for (int v = 0; v < Wv.outerSize(); ++v)
      for (Eigen::SparseMatrix<double, Eigen::RowMajor, int>::InnerIterator it(Wv, v); it; ++it)
        for (int c = 0; c < 3; ++c) tissue_last.push_back(3 * static_cast<int>(it.col()) + c);
    ws.tissue.chol.set_eliminate_last(tissue_last);
  }
  return ws;
}

FrameWorkspace make_frame_workspace(const CoupledSystem& sys, const FrameWorkspace& like) {
  FrameWorkspace ws = make_frame_workspace(sys);
  ws.arm.chol.set_kernel(like.arm.chol.kernel());
  ws.tissue.chol.set_kernel(like.tissue.chol.kernel());
  ws.arm.chol.copy_analysis(like.arm.chol);
  ws.tissue.chol.copy_analysis(like.tissue.chol);
  return ws;
}

void effector_rows(const CoupledSystem& sys, const CoupledState& s, const EffectorTask& task,
                   VecX& delta, MatX& Hq, MatX& Hp) {
  const HybridArm& arm = *sys.arm;
  const int nq = arm.num_dofs(), np = sys.tissue->num_dofs(), k0 = arm.probe_offset();
  const Vec3 p_P = s.arm.p_WP;
  const Mat3 R = s.arm.q_WP.toRotationMatrix();
  if (task.kind == EffectorTask::Kind::tip_pose) {
    // δ_e = [p_tip − p_goal; w_rot log(R_tip R_goalᵀ)]  (DESIGN.md §2b: current − goal)
    const SE3 X_tip = arm.X_W_tip(s.arm);
    const Vec3 phi = so3_log(X_tip.linear() * task.X_W_goal.linear().transpose());
    delta.resize(6);
    delta << X_tip.translation() - task.X_W_goal.translation(), task.w_rot * phi;
    Hq.setZero(6, nq);
    Hp.setZero(6, np);
    Hq.block<3, 3>(0, k0) = Mat3::Identity();
    Hq.block<3, 3>(0, k0 + 3) = -skew(X_tip.translation() - p_P);
    Hq.block<3, 3>(3, k0 + 3) = task.w_rot * so3_left_jacobian_inverse(phi);
  } else if (task.kind == EffectorTask::Kind::needle_line) {
    // δ_e = (I − ddᵀ)(t − o): the target's offset from the needle line (DESIGN.md §4 step 2)
    HYPLAN_DEMAND(task.target != nullptr && task.target->num_points() == 1);
    const ProbeParams& pr = arm.params().probe;
    const Vec3 d = R * pr.needle_dir_P;
    const Vec3 a_o = R * pr.needle_origin_P;
    const Vec3 o = p_P + a_o;
    Vec3 t;
    t.noalias() = task.target->jacobian() * s.tissue.p;
    const Vec3 r = t - o;
    const double sd = d.dot(r);
    const Mat3 P = Mat3::Identity() - d * d.transpose();
    const int rows = task.has_depth_range() ? 4 : 3;
    delta.resize(rows);
    delta.head<3>() = P * r;
    Hq.setZero(rows, nq);
    Hq.block<3, 3>(0, k0) = -P;
    Hq.block<3, 3>(0, k0 + 3) = P * skew(a_o) + sd * skew(d) - d * d.cross(r).transpose();
    // Hp = [P B; w dᵀ B] from the sparse B (3 × np) without a dense copy
    const SpMat& B = task.target->jacobian();
    Hp.setZero(rows, np);
    for (int col = 0; col < B.outerSize(); ++col)
      for (SpMat::InnerIterator it(B, col); it; ++it) {
        Hp.block<3, 1>(0, col) += P.col(it.row()) * it.value();
        if (rows == 4) Hp(3, col) += d(it.row()) * it.value();
      }
    if (rows == 4) {
      // the depth s = dᵀ(t − o): ds = (ω×d)·r + dᵀ(dt − v − ω×a_o)
      delta(3) = sd;
      Hq.block<1, 3>(3, k0) = -d.transpose();
      Hq.block<1, 3>(3, k0 + 3) = (d.cross(r) + d.cross(a_o)).transpose();
    }
  } else {
    delta.resize(0);
    Hq.resize(0, nq);
    Hp.resize(0, np);
  }
}

int effector_error_rows(const EffectorTask& task) {
  return task.kind == EffectorTask::Kind::tip_pose ? 6
         : task.kind == EffectorTask::Kind::needle_line ? 3 : 0;
}

FrameReport step_frame(const CoupledSystem& sys, CoupledState& s, const FrameSettings& set,
                       const EffectorTask& task, FrameWorkspace& ws) {
  FrameReport rep;
  const HybridArm& arm = *sys.arm;
  const Tissue& tissue = *sys.tissue;
  const int k = arm.num_joints(), nq = arm.num_dofs(), np = tissue.num_dofs();
  const double h = set.h;
  rep.num_actuators = k;
  if (!set.inverse)
    HYPLAN_THROW_UNLESS(set.q_target.size() == k, "direct frame: expected " << k << " joint targets");

  if (set.quasi_static) {
    ws.u.setZero(nq);
    s.arm.set_velocity(ws.u);
    s.tissue.v.setZero();
  }
  ws.tissue.inertia = set.quasi_static ? 0.0 : 1.0;
  ws.arm.inertia = set.quasi_static ? 0.0 : 1.0;
  // 1-2. assembly, factorization, free motion
  auto t0 = Clock::now();
  rep.status = arm.assemble(s.arm, h, ws.arm);
  const long tissue_factorizations = ws.tissue.factorizations;
  if (rep.status.ok()) rep.status = tissue.assemble(s.tissue, h, ws.tissue);
  rep.tissue_factorized = ws.tissue.factorizations != tissue_factorizations;
  rep.t_assembly_ms = ms_since(t0);
  rep.t_factor_arm_ms = ws.arm.t_factor_ms;
  rep.t_factor_tissue_ms = rep.tissue_factorized ? ws.tissue.t_factor_ms : 0.0;
  rep.t_factor_ms = rep.t_factor_arm_ms + rep.t_factor_tissue_ms;
  if (!rep.status.ok()) return rep;
  t0 = Clock::now();
  // the free motion A⁻¹ b in halves: z = L⁻¹ P b now (done by the assembly when it factorized:
  // forward_ready); the back substitution once, in step 7, for the free and the corrective motion
  // together (A⁻¹(b + h Hᵀλ))
  auto forward = [](auto& side, VecX& z) {
    if (side.forward_ready())
      z = side.z_b;
    else
      side.chol.lower_solve(side.b, z);
  };
  forward(ws.arm, ws.z_q);
  forward(ws.tissue, ws.z_p);
  rep.t_free_ms = ms_since(t0);

  // 3. collision
  t0 = Clock::now();
  detect_frame_contacts(sys, s, ws);
  rep.t_collision_ms = ms_since(t0);
  const int c = static_cast<int>(ws.contacts.size());
  rep.num_contacts = c;

  // 4. rows [actuators, contacts, effectors]
  t0 = Clock::now();
  VecX& de = ws.de;
  MatX &Heq = ws.Heq, &Hep = ws.Hep;
  effector_rows(sys, s, task, de, Heq, Hep);
  const int e = static_cast<int>(de.size());
  rep.num_effector_rows = e;
  const int eerr = std::min<int>(effector_error_rows(task), static_cast<int>(de.size()));
  rep.effector_error = de.head(eerr).norm();
  const int m = k + c + e;
  // the columns the rows touch: actuated joints, the probe twist for contacts, the grid nodes of
  // the contact triangles' wall vertices, and the effector Jacobians' non-zero columns
  FrameWorkspace::SideRows& rq = ws.rows_q;
  FrameWorkspace::SideRows& rp = ws.rows_p;
  begin_rows(rq, nq);
  begin_rows(rp, np);
  const int k0 = arm.probe_offset();
  for (int i = 0; i < k; ++i) touch(rq, i);
  if (c > 0)
    for (int i = 0; i < 6; ++i) touch(rq, k0 + i);
  for (int j = 0; j < c; ++j)
    for (int a = 0; a < 3; ++a)
      for (Eigen::SparseMatrix<double, Eigen::RowMajor, int>::InnerIterator it(
               sys.wall->weights_by_vertex, sys.wall->faces(ws.contacts[j].triangle, a));
           it; ++it)
        for (int d = 0; d < 3; ++d) touch(rp, 3 * static_cast<int>(it.col()) + d);
  touch_nonzero_columns(rq, Heq);
  touch_nonzero_columns(rp, Hep);
  end_columns(rq, m);
  end_columns(rp, m);
  ws.delta_begin.resize(m);
  for (int i = 0; i < k; ++i) {
    at(rq, i, i) = 1.0;
    ws.delta_begin(i) = set.inverse ? s.arm.q_r(i) : s.arm.q_r(i) - set.q_target(i);
  }
  rep.min_gap = c ? 1e300 : 0.0;
  for (int j = 0; j < c; ++j) {
    const Contact& ct = ws.contacts[j];
    const int row = k + j;
    const Vec3 x = s.arm.X_WP() * Vec3(sys.probe_samples_P.row(ct.sample).transpose());
    const Vec3& n = ct.normal;
    // probe side: H_c(q) = nᵀ J_probe(x) (DESIGN.md §2b)
    const Vec3 mom = (x - s.arm.p_WP).cross(n);
    for (int d = 0; d < 3; ++d) {
      at(rq, row, k0 + d) = n(d);
      at(rq, row, k0 + 3 + d) = mom(d);
    }
    // tissue side: H_c(p) = −nᵀ ∂x_wall/∂p, x_wall = Σ_a bary_a x_{v_a}, x_v = Σ_g w_vg p_g
    for (int a = 0; a < 3; ++a) {
      const int vtx = sys.wall->faces(ct.triangle, a);
      for (Eigen::SparseMatrix<double, Eigen::RowMajor, int>::InnerIterator it(
               sys.wall->weights_by_vertex, vtx);
           it; ++it)
        for (int d = 0; d < 3; ++d) at(rp, row, 3 * static_cast<int>(it.col()) + d) -= ct.bary(a) * it.value() * n(d);
    }
    ws.delta_begin(row) = ct.gap;
    rep.min_gap = std::min(rep.min_gap, ct.gap);
  }
  for (int i = 0; i < e; ++i) {
    for (int j : rq.cols) at(rq, k + c + i, j) = Heq(i, j);
    for (int j : rp.cols) at(rp, k + c + i, j) = Hep(i, j);
  }
  ws.delta_begin.tail(e) = de;

  // 5. compliance and free-motion violations (DESIGN.md §2b)
  side_compliance(ws.arm.chol, rq, ws.cq);
  side_compliance(ws.tissue.chol, rp, ws.cp);
  ws.W = ws.cq.Wside;
  ws.W += ws.cp.Wside;
  ws.W *= h * h;
  for (int i = 0; i < m; ++i)  // symmetrize in place (no transposed temporary)
    for (int j = i + 1; j < m; ++j) ws.W(i, j) = ws.W(j, i) = 0.5 * (ws.W(i, j) + ws.W(j, i));
  VecX& u = ws.u;
  u.resize(nq);
  s.arm.velocity(u);
  // δ⁰ = δ_begin + h H (u + A⁻¹ b)
  ws.delta0.setZero(m);
  add_rows_times(rq, u, ws.xS, ws.delta0);
  add_rows_times(rp, s.tissue.v, ws.xS, ws.delta0);
  add_free_violations(ws.arm.chol, rq, ws.cq, ws.z_q, ws.xS, ws.delta0);
  add_free_violations(ws.tissue.chol, rp, ws.cp, ws.z_p, ws.xS, ws.delta0);
  ws.delta0 *= h;
  ws.delta0 += ws.delta_begin;
  rep.t_w_ms = ms_since(t0);
  if (!ws.W.allFinite() || !ws.delta0.allFinite()) {
    rep.status = {NumericStatus::not_finite,
                  "the constraint compliance W or the free-motion violations are not finite (" +
                      std::to_string(m) + " rows)"};
    return rep;
  }

  // 6. multipliers λ = [λ_a, λ_c]
  t0 = Clock::now();
  const int nl = k + c;
  VecX& lambda = ws.lambda;
  lambda.setZero(nl);
  VecX& lc_prev = ws.lc_prev;
  lc_prev.resize(c);
  for (int j = 0; j < c; ++j) {
    // warm start: the previous force of the same sample on the same side of the wall
    lc_prev(j) = 0;
    for (size_t q = 0; q < s.contacts.size(); ++q)
      if (s.contacts[q].sample == ws.contacts[j].sample &&
          s.contacts[q].normal.dot(ws.contacts[j].normal) > 0.9) {
        lc_prev(j) = s.lambda_c(q);
        break;
      }
  }
  if (!set.inverse) {
    const McpSolution mcp =
        solve_direct_mcp(ws.W.topLeftCorner(nl, nl), ws.delta0.head(nl), k, set.gs,
                         (VecX(nl) << s.lambda_a, lc_prev).finished());
    rep.solver = mcp.qp_finish ? "gauss_seidel+qp" : "gauss_seidel";  // who produced λ
    rep.solver_status = mcp.status;
    rep.solver_iterations = mcp.iterations;
    rep.gs_residual = mcp.residual;
    if (!mcp.ok) {
      rep.status = {NumericStatus::diverged, "Gauss-Seidel: " + mcp.status + " " + mcp.cause};
      return rep;
    }
    lambda = mcp.lambda;
  } else {
    qp::QpccProblem& pb = ws.qpcc;
    // objective rows [task (the effector rows less the depth row); depth pull; force; joint
    // motion], the needle depth (EffectorTask::has_depth_range) as the bounded row W_g
    const bool depth_row = task.has_depth_range() && e == 4;
    const int eo = depth_row ? e - 1 : e;
    const double s0 = depth_row ? de(e - 1) : 0.0;  // the depth at the start of the frame
    double depth_pull = 0;  // s − the range's nearest end, when the frame starts outside it
    if (depth_row)
      depth_pull = s0 < task.depth_min ? s0 - task.depth_min : s0 > task.depth_max ? s0 - task.depth_max : 0.0;
    const int ep = depth_pull != 0 ? 1 : 0;
    const int ef = set.force_weight > 0 ? 1 : 0;
    const int ej = set.joint_motion_weight > 0 ? k : 0;
    pb.W_e.resize(eo + ep + ef + ej, nl);
    pb.delta0_e.resize(eo + ep + ef + ej);
    pb.W_e.topRows(eo) = ws.W.block(nl, 0, eo, nl);
    pb.delta0_e.head(eo) = ws.delta0.segment(nl, eo);
    pb.W_a = ws.W.block(0, 0, k, nl);
    pb.W_c = ws.W.block(k, 0, c, nl);
    pb.delta0_a = ws.delta0.head(k);
    pb.delta0_c = ws.delta0.segment(k, c);
    pb.W_g.resize(depth_row ? 1 : 0, nl);
    pb.delta0_g.resize(depth_row ? 1 : 0);
    pb.g_lo.resize(pb.delta0_g.size());
    pb.g_hi.resize(pb.delta0_g.size());
    if (depth_row) {
      pb.W_g.row(0) = ws.W.row(nl + e - 1).head(nl);
      pb.delta0_g(0) = ws.delta0(nl + e - 1);
      pb.g_lo(0) = std::min(task.depth_min, s0);
      pb.g_hi(0) = std::max(task.depth_max, s0);
      if (ep) {
        pb.W_e.row(eo) = pb.W_g.row(0);
        pb.delta0_e(eo) = pb.delta0_g(0) - (s0 - depth_pull);
      }
    }
    if (ef) {  // w_F Σλ_c
      pb.W_e.row(eo + ep).setZero();
      pb.W_e.row(eo + ep).tail(c).setConstant(set.force_weight);
      pb.delta0_e(eo + ep) = 0.0;
    }
    const VecX& qlo = set.q_lower.size() == k ? set.q_lower : (ws.qlo = arm.params().chain.lower_limits());
    const VecX& qhi = set.q_upper.size() == k ? set.q_upper : (ws.qhi = arm.params().chain.upper_limits());
    pb.delta_a_lo = (s.arm.q_r.array() - set.max_joint_step).max(qlo.array());
    pb.delta_a_hi = (s.arm.q_r.array() + set.max_joint_step).min(qhi.array());
    pb.energy_scale_rows = eerr;  // DESIGN §2b scale from the task rows only
    if (ej) {
      // w (δ_a − q_ref), δ_a = W_a λ + δ⁰_a
      const double w = set.joint_motion_weight;
      const VecX& qref = set.joint_reference.size() == k ? set.joint_reference : s.arm.q_r;
      pb.W_e.bottomRows(k) = w * pb.W_a;
      pb.delta0_e.tail(k) = w * (pb.delta0_a - qref);
    }
    pb.contact_regularization = set.contact_regularization;
    if (set.energy_about_previous && s.lambda_a.size() == k)
      pb.lambda_a_ref = s.lambda_a;
    else
      pb.lambda_a_ref.resize(0);
    pb.F_max = set.force_max;
    pb.F_min = set.force_min;
    pb.epsilon = set.epsilon;
    // The QPCC starts from the contact solution with the joints held at q_r (feasible whenever
    // holding keeps Σλ_c within the cap, whatever the joint-step bound): λ_a = W_aa⁻¹ (q_r − δ⁰_a −
    // W_ac λ_c) eliminated exactly, then the reduced contact LCP
    // (W_cc − W_ca W_aa⁻¹ W_ac, δ⁰_c + W_ca W_aa⁻¹ (q_r − δ⁰_a)) solved exactly (below).
    VecX& guess = ws.gs_guess;
    guess.setZero(c);
    // (The reduced LCP is solved as the convex QP min ½λᵀW_rλ + dᵀλ, λ ≥ 0, whose KKT conditions
    // it is, by the active-set solver: exact where projected Gauss-Seidel needed hundreds of
    // sweeps on the rigid probe's redundant contacts. W_r gets the QPCC's relative Tikhonov term,
    // which picks the least-norm split of the forces those contacts leave undetermined.)
    auto hold_guess = [&] {
      qp::QpProblem& q = ws.hold_qp;
      q.g.resize(c);
      q.g = pb.delta0_c;
      q.g.noalias() += ws.W.block(k, 0, c, k) * ws.hold_r;
      ws.hold_solver.hot_start(q.g, q.lbA, q.ubA, q.lb, q.ub, ws.hold_result);
      if (ws.hold_result.status == qp::QpStatus::optimal) {
        // (the starting branch takes the contacts that carry force: not those at round-off)
        const double floor = 1e-9 * std::max(1.0, ws.hold_result.x.lpNorm<Eigen::Infinity>());
        for (int j = 0; j < c; ++j) guess(j) = ws.hold_result.x(j) > floor ? ws.hold_result.x(j) : 0.0;
      } else {  // (not expected: the QP is strictly convex and λ = 0 is feasible)
        ws.d0c = q.g;
        ws.types.assign(c, constraint::RowType::signorini);
        constraint::solve_gauss_seidel(ws.hold_Wr, ws.d0c, ws.types, set.gs, lc_prev, ws.gs_result);
        guess = ws.gs_result.lambda;
      }
    };
    if (c > 0) {
      ws.hold_llt.compute(ws.W.topLeftCorner(k, k));
      if (k > 0 && ws.hold_llt.info() != Eigen::Success) {
        rep.status = {NumericStatus::not_spd, "the actuators' compliance W_aa is not positive definite"};
        return rep;
      }
      ws.hold_Y.resize(k, c);
      ws.hold_Y = ws.W.block(0, k, k, c);
      ws.hold_llt.solveInPlace(ws.hold_Y);  // W_aa⁻¹ W_ac
      ws.hold_r.resize(k);
      ws.hold_r = s.arm.q_r - pb.delta0_a;
      ws.hold_llt.solveInPlace(ws.hold_r);  // W_aa⁻¹ (q_r − δ⁰_a)
      ws.hold_Wr.resize(c, c);
      ws.hold_Wr = ws.W.block(k, k, c, c);
      ws.hold_Wr.noalias() -= ws.W.block(k, 0, c, k) * ws.hold_Y;
      {
        qp::QpProblem& q = ws.hold_qp;
        q.H.resize(c, c);
        for (int j = 0; j < c; ++j)
          for (int i = 0; i < c; ++i) q.H(i, j) = 0.5 * (ws.hold_Wr(i, j) + ws.hold_Wr(j, i));
        const double dmax = q.H.diagonal().cwiseAbs().maxCoeff();
        q.H.diagonal().array() += set.contact_regularization * (dmax > 0 ? dmax : 1.0);
        q.g.setZero(c);
        q.A.resize(0, c);
        q.lbA.resize(0);
        q.ubA.resize(0);
        q.lb.setZero(c);
        q.ub.setConstant(c, qp::kInf);
        ws.hold_solver.set_settings(set.qpcc.qp);
        ws.hold_solver.solve(q, {}, ws.hold_result);  // (factorizes H; g is set by hold_guess)
      }
      hold_guess();
      if (e) {
        // what holding the joints would give (the caller's reference for the frame's progress)
        ws.lambda_hold.resize(nl);
        ws.lambda_hold.tail(c) = guess;
        ws.lambda_hold.head(k) = ws.hold_r;
        ws.lambda_hold.head(k).noalias() -= ws.hold_Y * guess;
        ws.de_pred.resize(e);
        ws.de_pred.noalias() = ws.W.block(nl, 0, e, nl) * ws.lambda_hold;
        ws.de_pred += ws.delta0.tail(e);
        rep.hold_predicted = true;
        rep.effector_error_hold = ws.de_pred.head(eerr).norm();
        rep.contact_force_sum_hold = guess.sum();
      }
    }
    qp::QpccResult& r = ws.qpcc_result;
    ws.qpcc_ws.carry_working_set = false;  // here, not at construction: any FrameWorkspace starts cold
    ws.qpcc_ws.solver.set_settings(set.qpcc.qp);
    qp::solve_qpcc(pb, guess, set.qpcc, ws.qpcc_ws, r);
    // Penetration already present at the start of the frame (linearization error of the last
    // frame, wall relaxation) may not be removable within the force cap and the joint steps: then
    // the frame is asked only not to deepen it (δ_c ≥ δ_begin for penetrating contacts), and, for
    // dynamic frames, as a last resort not to deepen the free-motion penetration (a quasi-static
    // probe's free motion is its whole unsupported sag: no bound at all). The report counts
    // these frames.
    const int max_relax = set.quasi_static ? 1 : 2;
    for (int relax = 1; relax <= max_relax && !r.feasible && c > 0; ++relax) {
      for (int j = 0; j < c; ++j) {
        const double allowance =
            relax == 1 ? std::max(0.0, -ws.delta_begin(k + j)) : std::max(0.0, -ws.delta0(k + j));
        pb.delta0_c(j) = ws.delta0(k + j) + allowance;
      }
      hold_guess();
      qp::solve_qpcc(pb, guess, set.qpcc, ws.qpcc_ws, r);
      rep.penetration_relaxed = relax;
    }
    rep.solver = "qpcc";
    rep.solver_status = qp::to_string(r.stop);
    rep.solver_iterations = r.qp_iterations;
    rep.pivots = r.pivots;
    rep.goal_reached = r.goal_reached;
    if (!r.feasible) {
      // a branch QP that hit its iteration cap is a solver failure, not a proof of infeasibility
      const bool failure = r.stop == qp::QpccStop::qp_failure;
      std::ostringstream why;
      why << (failure ? "QPCC did not finish" : "QPCC found no feasible point")
          << " with the contact force cap sum(lambda_c) <= " << set.force_max << " N and joint steps <= "
          << set.max_joint_step << " rad (" << rep.solver_status << ": " << r.cause << ")";
      rep.status = {failure ? NumericStatus::max_iterations : NumericStatus::infeasible, why.str()};
      return rep;
    }
    lambda = r.lambda;
  }
  if (e) {
    ws.de_pred.resize(e);
    ws.de_pred.noalias() = ws.W.block(nl, 0, e, nl) * lambda;
    ws.de_pred += ws.delta0.tail(e);
    rep.effector_error_predicted = ws.de_pred.head(eerr).norm();
  } else {
    rep.effector_error_predicted = 0.0;
  }
  rep.contact_force_sum = lambda.tail(c).sum();
  rep.t_solve_ms = ms_since(t0);

  // 7. corrective motion and integration (eq. 8-9)
  t0 = Clock::now();
  // Δu = A⁻¹(b + h Hᵀλ): the corrective right-hand side joins z, then one back substitution
  add_corrective(ws.arm.chol, rq, ws.cq, lambda, h, ws.xS, ws.z_q);
  add_corrective(ws.tissue.chol, rp, ws.cp, lambda, h, ws.xS, ws.z_p);
  VecX& du = ws.du;
  VecX& dv = ws.dv;
  du.resize(nq);
  dv.resize(np);
  ws.arm.chol.upper_solve(ws.z_q, du);
  ws.tissue.chol.upper_solve(ws.z_p, dv);
  if (!du.allFinite() || !dv.allFinite()) {
    rep.status = {NumericStatus::not_finite, "corrective motion is not finite"};
    return rep;
  }
  u += du;
  s.arm.set_velocity(u);
  arm.integrate_positions(s.arm, h);
  s.tissue.v += dv;
  s.tissue.p += h * s.tissue.v;
  s.lambda_a = lambda.head(k);
  s.lambda_c = lambda.tail(c);
  s.contacts = ws.contacts;
  ws.contacts_key = 0;  // the state moved
  rep.t_correction_ms = ms_since(t0);
  return rep;
}

ContactSurface make_contact_surface(const Tissue& tissue, const TriangleMesh& wall_P,
                                    const std::string& what) {
  ContactSurface cs{wall_P.F, tissue.embed(wall_P.V, what), {}};
  cs.weights_by_vertex = cs.map.weights();
  return cs;
}

}  // namespace hyplan
