#pragma once
/// @file frame.hpp
/// One frame of the coupled arm + tissue system with constraints (DESIGN.md §3, paper eq. 7–14):
///
///  1. assemble A_q, b_q (arm) and A_p, b_p (tissue); factorize (CHOLMOD, symbolic reused);
///  2. free motion Δu_free = A_q⁻¹ b_q, Δv_free = A_p⁻¹ b_p;
///  3. collision: probe capsule samples vs the rectum wall (mapped on the tissue grid);
///  4. rows: actuators (one per joint), contacts, effector (tip pose or needle line);
///  5. W = h² (H_q A_q⁻¹ H_qᵀ + H_p A_p⁻¹ H_pᵀ), δ⁰ = δ_begin + h (H_q (u + Δu_free) + H_p (v + Δv_free));
///  6. λ: direct — projected Gauss-Seidel on the MCP (actuator equality rows, Signorini
///     contacts); inverse — the QPCC of eq. 13–14 (disjunctive method), started from a
///     Gauss-Seidel contact solution with the previous frame's λ_a held;
///  7. corrective motion Δu = Δu_free + h A_q⁻¹ H_qᵀ λ (same for the tissue), then velocities and
///     positions (eq. 8–9).
/// λ is in newtons (N·m for revolute actuators); rows are ordered [actuators, contacts,
/// effectors]; only actuator and contact rows carry multipliers (λ_e = 0, paper §IV-A).

#include <Eigen/Cholesky>
#include <cstdint>
#include <string>
#include <vector>

#include "hyplan/collision/probe_contact.hpp"
#include "hyplan/collision/triangle_bvh.hpp"
#include "hyplan/constraint/gauss_seidel.hpp"
#include "hyplan/io/triangle_mesh.hpp"
#include "hyplan/model/hybrid_arm.hpp"
#include "hyplan/model/tissue.hpp"
#include "hyplan/qp/active_set_qp.hpp"
#include "hyplan/qp/qpcc.hpp"

namespace hyplan {

/// The contact surface: the rectum's inner wall (triangle normals into the lumen), mapped on the
/// tissue grid vertex by vertex.
struct ContactSurface {
  MatX3i faces;
  mapping::BarycentricMapping map;  ///< vertices x = B p
  /// map.weights() in row-major order: the grid weights of one vertex are contiguous.
  Eigen::SparseMatrix<double, Eigen::RowMajor, int> weights_by_vertex;
};

/// Maps a wall mesh given in the patient frame P onto the tissue grid (InputError naming `what`
/// for vertices outside the grid).
ContactSurface make_contact_surface(const Tissue& tissue, const TriangleMesh& wall_P,
                                    const std::string& what);

/// The coupled system (constant during a run).
struct CoupledSystem {
  const HybridArm* arm = nullptr;
  const Tissue* tissue = nullptr;
  const ContactSurface* wall = nullptr;  ///< may be null (no contact)
  MatX3 probe_samples_P;                 ///< capsule sample centres in the probe frame P [m]
  double probe_radius = 0.01;            ///< [m]
  ContactOptions contact;
};

struct CoupledState {
  ArmState arm;
  TissueState tissue;
  VecX lambda_a;  ///< previous frame's actuator forces (warm start / QPCC initial guess)
  VecX lambda_c;  ///< previous frame's contact forces, one per entry of `contacts`
  std::vector<Contact> contacts;  ///< previous frame's contacts (warm start by sample and side)
};

CoupledState initial_coupled_state(const CoupledSystem& sys);

/// What the effector rows ask for.
struct EffectorTask {
  enum class Kind { none, tip_pose, needle_line };
  Kind kind = Kind::none;
  SE3 X_W_goal = SE3::Identity();  ///< tip_pose: goal pose of the probe tip frame in W
  double w_rot = 0.05;             ///< tip_pose: metres per radian of the rotation rows
  const mapping::BarycentricMapping* target = nullptr;  ///< needle_line: the target (1 point)
  /// needle_line: the target's depth s = dᵀ(t − o) along the needle kept in [depth_min,
  /// depth_max] at the end of every frame (a 4th, bounded row; the line rows leave the depth
  /// free), when depth_max > depth_min. A frame that starts outside the range may not leave it
  /// further, and an objective row (s − the range's nearest end) pulls it back in. The reported
  /// effector error is the line rows only.
  double depth_min = 0, depth_max = 0;  ///< [m]
  bool has_depth_range() const { return kind == Kind::needle_line && depth_max > depth_min; }
};

/// Number of rows of δ_e that measure the task error (6 for tip_pose, 3 for needle_line).
int effector_error_rows(const EffectorTask& task);

struct FrameSettings {
  double h = 0.01;
  bool inverse = false;           ///< false: joints prescribed (direct); true: QPCC (inverse)
  /// Quasi-static frames (paper §II-A: "in the case of a quasi-static calculation, the state is
  /// given by the position alone"): velocities are zeroed at the start of the frame and the
  /// inertia and damping of everything but the joints are dropped (TissueWorkspace::inertia,
  /// ArmWorkspace::inertia = 0), so one frame is a Newton step to the static equilibrium of the
  /// cylinder, the probe and the tissue for the frame's joints and contact forces; the joints keep
  /// their mass, which bounds their step. Nothing is left to settle once the joints stop. The
  /// planner uses it; the direct simulation (`hyplan simulate`) does not.
  bool quasi_static = false;
  VecX q_target;                  ///< direct: joint coordinates at the end of the frame
  double max_joint_step = 0.01;   ///< inverse: |Δq_r| per frame [rad]
  VecX q_lower, q_upper;          ///< inverse: joint limits (empty: the URDF's)
  double force_max = 5.0;         ///< Σλ_c ≤ F_max [N]
  double force_min = 0.0;         ///< Σλ_c ≥ F_min while in contact [N]
  double epsilon = 1e-3;
  /// inverse: the energy term measures the actuation's change from the last frame,
  /// (λ_a − λ_a,prev)ᵀ W_aa (λ_a − λ_a,prev), instead of λ_aᵀ W_aa λ_a: it still regularizes every
  /// step, but vanishes at rest, so it neither biases where the arm settles nor drives it along
  /// the task's null space (a soft cylinder lets the wrist turn while the probe holds its pose).
  bool energy_about_previous = false;
  /// inverse: weight w [m/rad] of objective rows w·(δ_a − q_ref) below the task rows: with
  /// joint_reference empty q_ref is the frame's own q_r (a proximal term that vanishes at rest:
  /// it keeps the arm still where the task leaves it free); the alignment gives the inserted
  /// pose (the least joint motion from it, a secondary objective). 0 disables.
  double joint_motion_weight = 0.002;
  VecX joint_reference;  ///< #k or empty
  /// inverse: an objective row force_weight·Σλ_c [m/N] below the task rows: the least total
  /// contact force (a squared sum: least where the task and the other rows allow). 0 disables.
  double force_weight = 0.0;
  /// inverse: ρ·max|Q_ii| ‖λ_c‖² in the QPCC objective (QpccProblem::contact_regularization).
  double contact_regularization = 1e-9;
  constraint::GsSettings gs{1e-10, 2000, 1e30};
  qp::QpccSettings qpcc;
};

struct FrameReport {
  StatusReport status;           ///< numerical trouble (non-SPD, not finite, solver failure)
  int num_actuators = 0, num_contacts = 0, num_effector_rows = 0;
  double effector_error = 0;     ///< ‖δ_e‖ at the start of the frame [m]
  double effector_error_predicted = 0;  ///< ‖δ_e‖ predicted at the end of the frame [m]
  /// inverse, with contacts: the prediction for the joints held at their angles (the contact
  /// solution the QPCC starts from), whatever the force cap says of it
  bool hold_predicted = false;
  double effector_error_hold = 0, contact_force_sum_hold = 0;
  double contact_force_sum = 0;  ///< Σλ_c [N]
  double min_gap = 0;            ///< smallest contact gap at the start of the frame [m]
  std::string solver;            ///< "gauss_seidel", "gauss_seidel+qp" (QP finish) or "qpcc"
  std::string solver_status;     ///< GsStatus / QpccStop text
  int solver_iterations = 0;     ///< GS sweeps, or QP iterations of the QPCC
  int pivots = 0;
  bool tissue_factorized = false;  ///< this frame factorized A_p, or tried to (a failure is `status`); Tissue::assemble keeps it otherwise
  double gs_residual = 0;
  bool goal_reached = false;     ///< QPCC: objective reached ~0
  /// 0: contacts solved as δ_c ≥ 0; 1: existing penetration only held, not removed; 2: free-motion
  /// penetration held (see step_frame).
  int penetration_relaxed = 0;
  /// t_assembly_ms includes t_factor_ms (the two numeric factorizations). Since the free and the
  /// corrective motion share one back substitution per side, t_free_ms times the forward halves
  /// z = L⁻¹Pb only and t_correction_ms the back substitutions (with the integration).
  double t_assembly_ms = 0, t_factor_ms = 0, t_free_ms = 0, t_collision_ms = 0, t_w_ms = 0,
         t_solve_ms = 0, t_correction_ms = 0;
  double t_factor_arm_ms = 0, t_factor_tissue_ms = 0;  ///< t_factor_ms's two parts (the tissue's 0 when it kept its factor)
};

struct FrameWorkspace {
  ArmWorkspace arm;
  TissueWorkspace tissue;
  TriangleBvh bvh;
  bool bvh_built = false;
  Eigen::SparseMatrix<double, Eigen::RowMajor, int> wall_weights;  // the wall map's weights, by vertex (set with bvh)
  std::vector<Contact> contacts;
  /// What `contacts` were detected for (a fingerprint of the probe pose and the tissue positions;
  /// 0: nothing): contact_min_gap leaves them for the next frame on the same state.
  std::uint64_t contacts_key = 0;
  VecX z_q, z_p;  // L⁻¹ P b of each side, then with the corrective right-hand side added
  /// One side's constraint rows [actuators, contacts, effectors] over the columns they touch
  /// (the arm: joints and probe twist; the tissue: the grid nodes of the contact triangles and
  /// of the targets), not over all the side's coordinates.
  struct SideRows {
    std::vector<int> cols;       // touched columns, increasing
    std::vector<int> pos;        // per coordinate of the side: its index in cols, −1 if untouched
    std::vector<double> values;  // rows × cols.size(), column-major; room for rows × all coordinates
    int rows = 0;                // (so a frame allocates only when the row count grows)
    Eigen::Map<MatX> H() { return {values.data(), rows, static_cast<Eigen::Index>(cols.size())}; }
    Eigen::Map<const MatX> H() const { return {values.data(), rows, static_cast<Eigen::Index>(cols.size())}; }
    /// The rows over all n coordinates of the side (zero off the touched columns).
    MatX dense(int n) const {
      MatX D = MatX::Zero(rows, n);
      for (size_t a = 0; a < cols.size(); ++a) D.col(cols[a]) = H().col(static_cast<Eigen::Index>(a));
      return D;
    }
  };
  SideRows rows_q, rows_p;
  /// Scratch of one side's compliance H A⁻¹ Hᵀ (frame.cpp, side_compliance).
  struct Compliance {
    enum Path { none, columns, rows_path };
    Path path = none;        // which form of Y = L⁻¹ P B the side's solver holds (frame.cpp)
    std::vector<int> rows;   // non-zero rows
    std::vector<double> ht;  // H_Sᵀ over the non-zero rows (room for all coordinates × rows)
    std::vector<double> e_buf, z_buf, zh_buf, g_buf;  // E, Z, Z H_Sᵀ, G (grown, never shrunk)
    MatX Wside;
  };
  Compliance cq, cp;
  MatX W;
  VecX delta_begin, delta0;
  // per-frame scratch kept for its capacity (no heap allocation once sizes are stable)
  MatX3 samples_W, wall_V;
  VecX xS;  // gathered or reduced values on one side's touched columns (room for all coordinates)
  VecX u, du, dv, de, de_pred, lambda, lc_prev, gs_guess, d0c, qlo, qhi;
  constraint::GsResult gs_result;
  MatX Heq, Hep;
  // the joints-held contact guess of the QPCC; computed once on an empty matrix so that its status is
  // set: a default LLT leaves it unset, and moving the workspace would read it (UBSan)
  Eigen::LLT<MatX> hold_llt{MatX(0, 0)};
  MatX hold_Y, hold_Wr;
  VecX hold_r, lambda_hold;
  qp::QpProblem hold_qp;      // its reduced contact LCP as a convex QP
  qp::ActiveSetQp hold_solver;
  qp::QpResult hold_result;
  std::vector<constraint::RowType> types;
  qp::QpccProblem qpcc;
  /// The QPCC's solver and scratch, reused every frame; every frame still starts cold
  /// (carry_working_set false), so a plan does not depend on the frames before it through it.
  qp::QpccWorkspace qpcc_ws;
  qp::QpccResult qpcc_result;
};

FrameWorkspace make_frame_workspace(const CoupledSystem& sys);
/// A fresh workspace whose two solvers take `like`'s kernels and copies of its analyses where it
/// has them (CholmodSolver::copy_analysis), instead of analyzing again at their first frame. Nothing else
/// carries over (no factor, kept tangent or scratch state): frames run on it exactly as on
/// make_frame_workspace(sys)'s — `like` must be a workspace of the same system.
FrameWorkspace make_frame_workspace(const CoupledSystem& sys, const FrameWorkspace& like);

/// Effector violation δ_e (3 or 6 rows) and its Jacobians at the current state (no time step):
/// for tests and for the plan's stopping rules.
void effector_rows(const CoupledSystem& sys, const CoupledState& s, const EffectorTask& task,
                   VecX& delta, MatX& Hq, MatX& Hp);

/// The smallest gap of the probe's contacts with the wall at state s [m] (+∞ without contacts):
/// the penetration a frame left behind, when negative. Uses (and overwrites) ws's collision data.
double contact_min_gap(const CoupledSystem& sys, const CoupledState& s, FrameWorkspace& ws);

FrameReport step_frame(const CoupledSystem& sys, CoupledState& s, const FrameSettings& settings,
                       const EffectorTask& task, FrameWorkspace& ws);

}  // namespace hyplan
