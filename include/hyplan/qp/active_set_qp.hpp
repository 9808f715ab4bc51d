#pragma once
/// @file active_set_qp.hpp
/// Dense convex QP in qpOASES form
///
///     minimize   ½ xᵀ H x + gᵀ x
///     subject to lbA ≤ A x ≤ ubA,   lb ≤ x ≤ ub
///
/// (±infinity allowed in any bound; lbA_i == ubA_i or lb_j == ub_j is an equality).
///
/// Method: the dual active-set method of Goldfarb & Idnani (Math. Prog. 27, 1983) with the
/// factorization J = L⁻ᵀQ, R kept up to date by Givens rotations on every add/drop (numerically
/// stable, O(n²) per change). Why a dual method: it needs no phase-1 feasible point, every
/// iterate is dual feasible so infeasibility is detected exactly when a violated constraint can
/// neither be reached by a primal step nor by dropping a constraint, and degenerate (linearly
/// dependent) constraints are handled by the partial (dual-only) step instead of failing.
///
/// H only positive SEMIdefinite: Goldfarb-Idnani needs H ≻ 0, so the solver then runs
/// proximal-point outer iterations  x_{k+1} = argmin f(x) + ρ/2 ‖x − x_k‖²  (H + ρI ≻ 0, the
/// Cholesky factor and the working set are reused from one outer iteration to the next: only g
/// changes, so each one is a hot start). The fixed point is a solution of the original QP; the
/// stationarity residual of the original problem is ρ‖x_{k+1} − x_k‖. An unbounded problem shows as
/// steps d = x_{k+1} − x_k that stop shrinking; it is reported when d is a certified recession
/// direction (Hd ≈ 0, gᵀd < 0, A d respects every finite bound's direction).
///
/// Multipliers follow qpOASES: H x + g = Aᵀ y_A + y_x, with y ≥ 0 on an active lower bound and
/// y ≤ 0 on an active upper bound.
///
/// Safeguards: the most violated constraint (violation/‖a‖) is added; a new normal that is
/// linearly dependent on the working set (‖d₂‖ ≤ dependence_tol·‖d‖) takes only the dual step
/// (dropping a blocking constraint) and, if nothing can be dropped, proves infeasibility (or is
/// skipped as redundant when already satisfied); x and u are recomputed from the factors every few
/// adds and before returning; every add/drop counts against `max_iterations`, so degenerate
/// cycling ends as `max_iterations` rather than looping.
///
/// Warm and hot starts: a guessed working set is factorized directly (dependent entries skipped),
/// then entries with negative multipliers are dropped until (x, working set) is dual feasible — a
/// valid starting point of the dual method — and the iteration continues from there.

#include <cstdint>
#include <memory>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "hyplan/core/types.hpp"

namespace hyplan::qp {

/// +∞, the "no bound" value of bounds and constraint limits.
inline constexpr double kInf = std::numeric_limits<double>::infinity();

enum class QpStatus { optimal, infeasible, unbounded, max_iterations };
const char* to_string(QpStatus s);

/// The problem data (dense). Sizes: H n×n symmetric PSD, g n, A m×n, lbA/ubA m, lb/ub n.
/// m may be 0 (A with 0 rows); use ±std::numeric_limits<double>::infinity() for absent bounds.
struct QpProblem {
  MatX H;
  VecX g;
  MatX A;
  VecX lbA, ubA;
  VecX lb, ub;
  int n() const { return static_cast<int>(g.size()); }
  int m() const { return static_cast<int>(A.rows()); }
};

/// Which side of a constraint is in the working set: 0 inactive, +1 lower, −1 upper
/// (equalities are reported as +1).
struct WorkingSet {
  std::vector<std::int8_t> rows;    ///< size m, for lbA ≤ A x ≤ ubA
  std::vector<std::int8_t> bounds;  ///< size n, for lb ≤ x ≤ ub
};

/// Optional starting information. `working_set` (e.g. the result of a related QP) is factorized
/// first; `x` is the first proximal anchor (semidefinite H) and, without `working_set`, its
/// active constraints (within the feasibility tolerance) are taken as the guessed working set.
struct QpWarmStart {
  std::optional<VecX> x;
  std::optional<WorkingSet> working_set;
};

struct QpSettings {
  double feasibility_tol = 1e-10;  ///< a constraint counts as violated beyond tol·max(1,|bound|)
  double dependence_tol = 1e-10;   ///< new normal counted dependent if ‖d₂‖ ≤ tol·‖d‖
  int max_iterations = 0;          ///< working-set changes over all outer iterations; 0: auto
  int max_outer_iterations = 2000; ///< proximal-point iterations (semidefinite H)
  double prox_rho = 0.0;           ///< proximal weight ρ; 0: auto (1e-7·max |H_ii|, 1e-7 if H = 0)
  double prox_step_tol = 1e-11;    ///< stop when ‖x_{k+1} − x_k‖∞ ≤ tol·max(1, ‖x‖∞)
  /// or when ρ‖x_{k+1} − x_k‖∞ ≤ tol·max(1, ‖g‖∞, ‖Hx‖∞) (original stationarity at rounding level)
  double prox_stationarity_tol = 1e-13;
};

/// KKT residuals of the ORIGINAL problem at (x, y) (all ∞-norms, absolute).
struct KktResiduals {
  double stationarity = 0;        ///< ‖H x + g − Aᵀ y_A − y_x‖∞
  double primal_feasibility = 0;  ///< max bound violation over rows and variables
  double dual_feasibility = 0;    ///< max multiplier of the wrong sign / on an infinite bound
  double complementarity = 0;     ///< max |y_i| · distance of row i to the bound its sign selects
};

/// When not optimal, x is the last iterate (not feasible in general) and `cause` says why.
struct QpResult {
  QpStatus status = QpStatus::max_iterations;
  int iterations = 0;        ///< working-set changes (adds + drops), all outer iterations
  int outer_iterations = 0;  ///< proximal-point iterations (1 when H ≻ 0)
  VecX x;
  VecX y_A;  ///< m multipliers of the general rows
  VecX y_x;  ///< n multipliers of the variable bounds
  double objective = 0;  ///< ½xᵀHx + gᵀx
  KktResiduals kkt;
  WorkingSet working_set;
  bool regularized = false;  ///< H was not numerically PD: proximal iterations were used
  std::string cause;         ///< why, when not optimal
};

KktResiduals kkt_residuals(const QpProblem& p, ConstRef<VecX> x, ConstRef<VecX> y_A,
                           ConstRef<VecX> y_x);

/// Reusable solver: keeps the Cholesky factor of H (+ρI), the J/R factors and the working set, so
/// that `hot_start` on a QP with the same H and A but new g and bounds starts from the last
/// working set without refactorizing.
class ActiveSetQp {
 public:
  explicit ActiveSetQp(QpSettings settings = {});
  ~ActiveSetQp();
  ActiveSetQp(ActiveSetQp&&) noexcept;
  ActiveSetQp& operator=(ActiveSetQp&&) noexcept;

  /// Cold or warm solve; factorizes H. Throws InputError on bad data (NaN, sizes, lb > ub).
  QpResult solve(const QpProblem& problem, const QpWarmStart& warm = {});

  /// Same H and A as the last `solve`; new g and bounds. Reuses factorization + working set.
  /// Throws InputError if there was no previous solve or sizes differ.
  QpResult hot_start(ConstRef<VecX> g, ConstRef<VecX> lbA, ConstRef<VecX> ubA, ConstRef<VecX> lb,
                     ConstRef<VecX> ub);
  /// The same two calls writing into `result`: a result reused for problems of one size (as in
  /// a frame loop) is overwritten without a heap allocation.
  void solve(const QpProblem& problem, const QpWarmStart& warm, QpResult& result);
  void hot_start(ConstRef<VecX> g, ConstRef<VecX> lbA, ConstRef<VecX> ubA, ConstRef<VecX> lb,
                 ConstRef<VecX> ub, QpResult& result);

  const QpSettings& settings() const { return settings_; }
  /// New settings for the following solves (the factors and buffers are kept).
  void set_settings(const QpSettings& settings) { settings_ = settings; }

 private:
  struct Impl;
  QpSettings settings_;
  std::unique_ptr<Impl> impl_;
};

/// One-shot convenience wrapper around ActiveSetQp::solve.
QpResult solve_qp(const QpProblem& problem, const QpSettings& settings = {},
                  const QpWarmStart& warm = {});

}  // namespace hyplan::qp
