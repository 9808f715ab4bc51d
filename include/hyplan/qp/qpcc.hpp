#pragma once
/// @file qpcc.hpp
/// The inverse problem of paper eq. 13–14 (DESIGN §2b, §3 step 6 "inverse") as a quadratic program
/// with complementarity constraints, solved by the disjunctive (pivoting) method.
///
/// Unknowns λ = [λ_a (k actuators), λ_c (c contacts)], forces in N (torques in N·m). With the
/// constraint displacements δ_• = W_• λ + δ⁰_• (W_• the rows of the compliance W for the effector,
/// actuator and contact rows, all k + c columns):
///
///     minimize   ‖δ_e‖² + ε_s (λ_a − λ_r)ᵀ W_aa (λ_a − λ_r) + ρ_s ‖λ_c‖²,
///                ε_s = ε ‖W_eᵀW_e‖∞ / ‖W_aa‖∞  (W_aa in the λ_a block), ρ_s = ρ max_i |Q_ii|,
///                λ_r = 0 (the paper's actuator energy) unless the caller gives a reference (e.g. the
///                last frame's actuation: the energy of its change, which vanishes at rest)
///     subject to 0 ≤ λ_c ⊥ δ_c ≥ 0                       (per contact: one branch or the other)
///                lo ≤ δ_a ≤ hi                           (joint limits ∩ per-frame step limits)
///                Σλ_c ≤ F_max;  Σλ_c ≥ F_min while some contact is active
///                lo_g ≤ δ_g ≤ hi_g                       (optional general rows, δ_g = W_g λ + δ⁰_g).
///
/// Secondary goals are rows the caller appends to W_e below the task rows (e.g. a weighted Σλ_c,
/// joint motion); ρ (default 0) picks the least-norm split of the forces that redundant contacts
/// of a rigid body leave undetermined, which also keeps the branch QPs strictly convex.
///
/// Each assignment of the contacts to {active: δ_c = 0, λ_c ≥ 0} / {inactive: λ_c = 0, δ_c ≥ 0}
/// is a convex QP, solved with ActiveSetQp; all branch QPs share H and A (only bounds change), so
/// each pivot is a hot start of the previous branch's factorization and working set.
///
/// Pivot rule (a B-stationarity test, so a pivot is a local improvement when it fires): a contact
/// j whose current point lies on the other branch too (active with λ_j ≈ 0, or inactive with
/// δ_j ≈ 0) wants to change when the multiplier of the constraint the other branch would relax
/// has the wrong sign — for an active contact the multiplier of δ_j = 0 says "open" (δ_j > 0 would
/// lower the objective), for an inactive one the multiplier of λ_j = 0 says "push" (λ_j > 0 would).
/// The contact with the largest such violation (normalized by ‖row‖) is pivoted; visited branches
/// are remembered (cycle detection) and the number of pivots is capped.
///
/// Starting branch: λ_c,j > 0 in the caller's guess → active. If that branch is infeasible, the
/// fallbacks are tried in order: the contacts with δ⁰_c < 0 active; the branch read off the convex
/// relaxation (λ_c ≥ 0 and δ_c ≥ 0 without complementarity: it contains every branch, so when it is
/// infeasible the QPCC is, and the solver stops with `infeasible`); all active; all inactive.
/// The best feasible branch solution seen is returned (also when stopping on a cycle or the cap).

#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "hyplan/core/types.hpp"
#include "hyplan/qp/active_set_qp.hpp"

namespace hyplan::qp {

struct QpccProblem {
  MatX W_e;       ///< #e × (k + c)  [m/N]: effector rows of W
  MatX W_a;       ///< #k × (k + c): actuator rows of W (W_aa = W_a.leftCols(k))
  MatX W_c;       ///< #c × (k + c)  [m/N]: contact rows of W
  VecX delta0_e;  ///< #e  effector violation after the free motion
  VecX delta0_a;  ///< #k  actuator displacement after the free motion
  VecX delta0_c;  ///< #c  contact gaps after the free motion [m]
  VecX delta_a_lo, delta_a_hi;  ///< #k bounds on δ_a (±inf allowed)
  double F_max = std::numeric_limits<double>::infinity();  ///< cap on Σλ_c [N]
  double F_min = 0.0;      ///< lower bound on Σλ_c while a contact is active [N] (0: none)
  double epsilon = 1e-3;   ///< ε of the energy term
  /// Leading rows of W_e that define the energy term's scale ‖W_eᵀW_e‖∞ (−1: all). Callers that
  /// append secondary objective rows to W_e keep the scale of the task rows this way.
  int energy_scale_rows = -1;
  double contact_regularization = 0.0;  ///< ρ ≥ 0 of the objective above
  VecX lambda_a_ref;  ///< #k reference λ_r of the energy term [N, N·m], or empty (0)
  MatX W_g;           ///< #g × (k + c) general rows (0 rows: none)
  VecX delta0_g, g_lo, g_hi;  ///< #g: their free-motion values and bounds (±inf allowed)
  int k() const { return static_cast<int>(W_a.rows()); }
  int c() const { return static_cast<int>(W_c.rows()); }
};

struct QpccSettings {
  int max_pivots = 100;
  double multiplier_tol = 1e-9;  ///< relative to the objective's gradient scale
  double contact_tol = 1e-9;     ///< "λ_j ≈ 0" / "δ_j ≈ 0" relative to the data scale
  double goal_rel_tol = 1e-3;    ///< goal reached: ‖δ_e‖ ≤ rel·‖δ⁰_e‖ + abs
  double goal_abs_tol = 1e-9;
  QpSettings qp;
};

enum class QpccStop {
  converged,            ///< no contact wants to change (B-stationary point)
  cycle,                ///< every wanted pivot leads to a branch already visited
  pivot_limit,          ///< max_pivots reached
  infeasible,           ///< no feasible branch was found (starting branch and fallbacks)
  no_feasible_pivot,    ///< the wanted pivots all lead to infeasible branches
  qp_failure,           ///< a branch QP hit its iteration cap (see cause)
};
const char* to_string(QpccStop s);

struct QpccResult {
  QpccStop stop = QpccStop::infeasible;
  bool feasible = false;       ///< λ is a feasible point (complementarity, bounds, force cap)
  VecX lambda;                 ///< [λ_a, λ_c] of the best feasible branch solution
  VecX delta_e, delta_a, delta_c;
  std::vector<char> active;    ///< contact branch of the returned point (1: active)
  double objective = 0;        ///< ‖δ_e‖² + energy term (Q form above)
  double effector_error = 0;   ///< ‖δ_e‖
  bool goal_reached = false;   ///< ‖δ_e‖ ≤ goal_rel_tol·‖δ⁰_e‖ + goal_abs_tol
  int pivots = 0;
  int branches_solved = 0;
  int qp_iterations = 0;       ///< sum of the branch QPs' working-set changes
  int qp_outer_iterations = 0; ///< sum of the branch QPs' proximal iterations
  double max_violation = 0;    ///< of the returned point: complementarity, δ_c ≥ 0, λ_c ≥ 0,
                               ///< actuator bounds, force bounds, general rows (absolute)
  std::string cause;
};

/// Kept from one frame to the next: the QP solver (its buffers), the QPCC's own scratch and the
/// working set of the last frame's returned branch, used as the warm start of the first branch
/// QP when the numbers of actuators and contacts are unchanged (W changes every frame, so H and A
/// are refactorized). With a workspace and a result reused from frame to frame, a solve whose
/// sizes did not change does not allocate (the infeasible-start fallbacks and failure messages
/// aside).
struct QpccWorkspace {
  QpccWorkspace();
  explicit QpccWorkspace(const QpSettings& qp);
  ~QpccWorkspace();
  QpccWorkspace(QpccWorkspace&&) noexcept;
  QpccWorkspace& operator=(QpccWorkspace&&) noexcept;

  ActiveSetQp solver;
  std::optional<WorkingSet> working_set;
  int k = -1, c = -1;
  /// false: every solve starts cold, as a fresh workspace would (the workspace only saves the
  /// allocations); true: the first branch QP starts from `working_set`.
  bool carry_working_set = true;
  struct Scratch;
  std::unique_ptr<Scratch> scratch;
};

/// Disjunctive method. `lambda_c_guess` (#c): initial contact forces (e.g. Gauss-Seidel with the
/// previous λ_a held); λ_c,j > 0 starts contact j active. Throws InputError on bad sizes/data.
QpccResult solve_qpcc(const QpccProblem& problem, ConstRef<VecX> lambda_c_guess,
                      const QpccSettings& settings = {});

/// The same, warm-started from (and updating) `workspace`.
QpccResult solve_qpcc(const QpccProblem& problem, ConstRef<VecX> lambda_c_guess,
                      const QpccSettings& settings, QpccWorkspace& workspace);
/// The same, writing into `result` (reused between frames: no allocation when sizes repeat).
void solve_qpcc(const QpccProblem& problem, ConstRef<VecX> lambda_c_guess,
                const QpccSettings& settings, QpccWorkspace& workspace, QpccResult& result);

/// Solves a single branch (`active[j]` = 1: contact j active). For enumeration and tests.
QpccResult solve_qpcc_branch(const QpccProblem& problem, const std::vector<char>& active,
                             const QpccSettings& settings = {});

/// Violation of the QPCC constraints at λ (see QpccResult::max_violation).
double qpcc_violation(const QpccProblem& problem, ConstRef<VecX> lambda);

}  // namespace hyplan::qp
