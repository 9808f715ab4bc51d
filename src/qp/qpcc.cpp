#include "hyplan/qp/qpcc.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <cstring>
#include <string>

#include "hyplan/core/check.hpp"

namespace hyplan::qp {

const char* to_string(QpccStop s) {
  switch (s) {
    case QpccStop::converged: return "converged";
    case QpccStop::cycle: return "cycle";
    case QpccStop::pivot_limit: return "pivot_limit";
    case QpccStop::infeasible: return "infeasible";
    case QpccStop::no_feasible_pivot: return "no_feasible_pivot";
    case QpccStop::qp_failure: return "qp_failure";
  }
  return "unknown";
}

namespace {


void validate(const QpccProblem& p) {
  const int k = p.k(), c = p.c(), nl = k + c;
  const auto e = p.W_e.rows();
  HYPLAN_THROW_UNLESS(p.W_e.cols() == nl && p.W_a.cols() == nl && p.W_c.cols() == nl,
                      "QPCC: W_e, W_a, W_c expected " << nl << " columns (k + c), got "
                                                      << p.W_e.cols() << ", " << p.W_a.cols()
                                                      << ", " << p.W_c.cols());
  HYPLAN_THROW_UNLESS(p.delta0_e.size() == e && p.delta0_a.size() == k && p.delta0_c.size() == c,
                      "QPCC: delta0_e/a/c expected sizes " << e << "/" << k << "/" << c
                                                           << ", got " << p.delta0_e.size() << "/"
                                                           << p.delta0_a.size() << "/"
                                                           << p.delta0_c.size());
  HYPLAN_THROW_UNLESS(p.delta_a_lo.size() == k && p.delta_a_hi.size() == k,
                      "QPCC: delta_a_lo/hi expected size " << k);
  HYPLAN_THROW_UNLESS(p.W_e.allFinite() && p.W_a.allFinite() && p.W_c.allFinite(),
                      "QPCC: W has a NaN or infinite entry");
  HYPLAN_THROW_UNLESS(p.delta0_e.allFinite() && p.delta0_a.allFinite() && p.delta0_c.allFinite(),
                      "QPCC: delta0 has a NaN or infinite entry");
  for (int i = 0; i < k; ++i)
    HYPLAN_THROW_UNLESS(!std::isnan(p.delta_a_lo(i)) && !std::isnan(p.delta_a_hi(i)) &&
                            p.delta_a_lo(i) <= p.delta_a_hi(i),
                        "QPCC: actuator " << i << " bounds expected lo <= hi, got "
                                          << p.delta_a_lo(i) << " > " << p.delta_a_hi(i));
  HYPLAN_THROW_UNLESS(!std::isnan(p.F_max) && p.F_max >= 0,
                      "QPCC: F_max expected >= 0, got " << p.F_max);
  HYPLAN_THROW_UNLESS(std::isfinite(p.F_min) && p.F_min >= 0 && p.F_min <= p.F_max,
                      "QPCC: F_min expected in [0, F_max], got " << p.F_min);
  HYPLAN_THROW_UNLESS(std::isfinite(p.epsilon) && p.epsilon >= 0,
                      "QPCC: epsilon expected >= 0, got " << p.epsilon);
  HYPLAN_THROW_UNLESS(p.lambda_a_ref.size() == 0 || (p.lambda_a_ref.size() == k && p.lambda_a_ref.allFinite()),
                      "QPCC: lambda_a_ref expected empty or " << k << " finite entries, got "
                                                              << p.lambda_a_ref.size());
  HYPLAN_THROW_UNLESS(std::isfinite(p.contact_regularization) && p.contact_regularization >= 0,
                      "QPCC: contact_regularization expected >= 0, got " << p.contact_regularization);
  const auto ng = p.W_g.rows();
  HYPLAN_THROW_UNLESS(ng == 0 || (p.W_g.cols() == nl && p.W_g.allFinite()),
                      "QPCC: W_g expected " << nl << " finite columns, got " << p.W_g.cols());
  HYPLAN_THROW_UNLESS(p.delta0_g.size() == ng && p.g_lo.size() == ng && p.g_hi.size() == ng,
                      "QPCC: delta0_g, g_lo, g_hi expected size " << ng);
  HYPLAN_THROW_UNLESS(p.delta0_g.allFinite(), "QPCC: delta0_g has a NaN or infinite entry");
  for (Eigen::Index i = 0; i < ng; ++i)
    HYPLAN_THROW_UNLESS(!std::isnan(p.g_lo(i)) && !std::isnan(p.g_hi(i)) && p.g_lo(i) <= p.g_hi(i),
                        "QPCC: general row " << i << " bounds expected lo <= hi, got " << p.g_lo(i)
                                             << " > " << p.g_hi(i));
}

// The shared QP structure of every branch: rows [W_c; W_a; 1ᵀ on λ_c; W_g], variables λ.
struct Structure {
  QpProblem qp;
  double constant = 0;  // ‖δ⁰_e‖²
  VecX row_norm_c;
  MatX Q, WtW;          // scratch of build()
};

template <class M>
double inf_norm_of(const M& X) {
  return X.size() ? X.cwiseAbs().rowwise().sum().maxCoeff() : 0.0;
}

// Fills s (reusing its storage: no allocation when the sizes are those of the last call).
void build(const QpccProblem& p, Structure& s) {
  const int k = p.k(), c = p.c(), nl = k + c;
  MatX& Q = s.Q;
  Q.resize(nl, nl);
  Q.noalias() = p.W_e.transpose() * p.W_e;
  double energy_scale = 0;
  if (k > 0 && p.epsilon > 0) {
    const auto Waa = p.W_a.leftCols(k);
    const double na = inf_norm_of(Waa);
    if (na > 0) {
      // DESIGN §2b: ε (‖W_eᵀW_e‖∞ / ‖W_aa‖∞) W_aa in the λ_a block
      const int rs = p.energy_scale_rows < 0 ? static_cast<int>(p.W_e.rows())
                                             : std::min<int>(p.energy_scale_rows, p.W_e.rows());
      const auto We = p.W_e.topRows(rs);
      s.WtW.resize(nl, nl);
      s.WtW.noalias() = We.transpose() * We;
      const double ne = inf_norm_of(s.WtW);
      const double scale = p.epsilon * (ne > 0 ? ne / na : 1.0);
      Q.topLeftCorner(k, k) += scale * 0.5 * (Waa + Waa.transpose());
      energy_scale = scale;
    }
  }
  if (p.contact_regularization > 0 && c > 0) {
    // a Tikhonov term on λ_c relative to Q's largest diagonal entry: the contact forces a rigid
    // probe's redundant contacts leave undetermined take their least-norm split (the motion and
    // the other rows do not see it), and the branch QPs are strictly convex
    const double dmax = Q.diagonal().cwiseAbs().maxCoeff();
    Q.diagonal().tail(c).array() += p.contact_regularization * (dmax > 0 ? dmax : 1.0);
  }
  s.qp.H = 2.0 * Q;
  s.qp.g.resize(nl);
  s.qp.g.noalias() = p.W_e.transpose() * p.delta0_e;
  s.qp.g *= 2.0;
  s.constant = p.delta0_e.squaredNorm();
  if (energy_scale > 0 && p.lambda_a_ref.size() == k) {
    // ε_s (λ_a − λ_r)ᵀ W_aa (λ_a − λ_r): the gradient −ε_s (W_aa + W_aaᵀ) λ_r, the constant ε_s λ_rᵀ W_aa λ_r
    const auto Waa = p.W_a.leftCols(k);
    s.qp.g.head(k).noalias() -= energy_scale * (Waa + Waa.transpose()) * p.lambda_a_ref;
    s.constant += energy_scale * p.lambda_a_ref.dot(Waa * p.lambda_a_ref);
  }
  const int ng = static_cast<int>(p.W_g.rows());
  s.qp.A.setZero(c + k + 1 + ng, nl);
  s.qp.A.topRows(c) = p.W_c;
  s.qp.A.middleRows(c, k) = p.W_a;
  s.qp.A.row(c + k).tail(c).setOnes();
  s.qp.lbA.resize(c + k + 1 + ng);
  s.qp.ubA.resize(c + k + 1 + ng);
  if (ng > 0) {
    s.qp.A.bottomRows(ng) = p.W_g;
    s.qp.lbA.tail(ng) = p.g_lo - p.delta0_g;
    s.qp.ubA.tail(ng) = p.g_hi - p.delta0_g;
  }
  s.qp.lb.setConstant(nl, -kInf);
  s.qp.ub.setConstant(nl, kInf);
  for (int i = 0; i < k; ++i) {
    s.qp.lbA(c + i) = p.delta_a_lo(i) - p.delta0_a(i);
    s.qp.ubA(c + i) = p.delta_a_hi(i) - p.delta0_a(i);
  }
  s.row_norm_c.resize(c);
  for (int j = 0; j < c; ++j) s.row_norm_c(j) = p.W_c.row(j).norm();
}

// bounds of one branch
void set_branch(const QpccProblem& p, const std::vector<char>& active, QpProblem& qp) {
  const int k = p.k(), c = p.c();
  bool any = false;
  for (int j = 0; j < c; ++j) {
    qp.lbA(j) = -p.delta0_c(j);
    qp.ubA(j) = active[j] ? -p.delta0_c(j) : kInf;
    qp.lb(k + j) = 0.0;
    qp.ub(k + j) = active[j] ? kInf : 0.0;
    any = any || active[j];
  }
  qp.lbA(c + k) = any && p.F_min > 0 ? p.F_min : -kInf;
  qp.ubA(c + k) = p.F_max;
}

// The visited branches, one byte per contact, back to back (a frame visits a few dozen at most:
// a linear search is cheaper than hashing and needs no allocation once the capacity is there).
struct VisitedBranches {
  std::vector<char> flat;
  int c = 0, count = 0;
  void clear(int contacts) {
    c = contacts;
    count = 0;
    flat.clear();
  }
  bool contains(const std::vector<char>& active) const {
    for (int b = 0; b < count; ++b)
      if (c == 0 || std::memcmp(flat.data() + static_cast<size_t>(b) * c, active.data(), c) == 0) return true;
    return false;
  }
  void insert(const std::vector<char>& active) {
    if (contains(active)) return;
    flat.insert(flat.end(), active.begin(), active.end());
    ++count;
  }
};

// The violation of paper eq. 14's constraints at λ, with caller-owned scratch for δ_c and δ_a.
double violation_into(const QpccProblem& p, ConstRef<VecX> lambda, VecX& dc, VecX& da);

void fill(const QpccProblem& p, const Structure& st, const VecX& lambda, QpccResult& r, VecX& Hx,
          VecX& dc, VecX& da) {
  r.lambda = lambda;
  r.delta_e.resize(p.W_e.rows());
  r.delta_e.noalias() = p.W_e * lambda;
  r.delta_e += p.delta0_e;
  r.delta_a.resize(p.k());
  r.delta_a.noalias() = p.W_a * lambda;
  r.delta_a += p.delta0_a;
  r.delta_c.resize(p.c());
  r.delta_c.noalias() = p.W_c * lambda;
  r.delta_c += p.delta0_c;
  Hx.resize(lambda.size());
  Hx.noalias() = st.qp.H * lambda;
  r.objective = 0.5 * lambda.dot(Hx) + st.qp.g.dot(lambda) + st.constant;
  r.effector_error = r.delta_e.norm();
  r.max_violation = violation_into(p, lambda, dc, da);
}

// Is the violation small enough to call λ feasible (scaled like the QP's feasibility test)?
bool feasible_point(const QpccProblem& p, const VecX& lambda, VecX& dc, VecX& da) {
  const double scale = std::max({1.0, p.delta0_c.size() ? p.delta0_c.lpNorm<Eigen::Infinity>() : 0.0,
                                 std::isfinite(p.F_max) ? p.F_max : 0.0,
                                 lambda.size() ? lambda.lpNorm<Eigen::Infinity>() : 0.0});
  return violation_into(p, lambda, dc, da) <= 1e-8 * scale;
}

double violation_into(const QpccProblem& p, ConstRef<VecX> lambda, VecX& dc, VecX& da) {
  const int k = p.k(), c = p.c();
  HYPLAN_THROW_UNLESS(lambda.size() == k + c, "QPCC: lambda expected size " << k + c);
  dc.resize(c);
  dc.noalias() = p.W_c * lambda;
  dc += p.delta0_c;
  da.resize(k);
  da.noalias() = p.W_a * lambda;
  da += p.delta0_a;
  double v = 0;
  double sum = 0;
  for (int j = 0; j < c; ++j) {
    const double l = lambda(k + j);
    sum += l;
    v = std::max({v, -l, -dc(j), std::min(std::abs(l), std::abs(dc(j)))});
  }
  for (int i = 0; i < k; ++i) v = std::max({v, p.delta_a_lo(i) - da(i), da(i) - p.delta_a_hi(i)});
  if (std::isfinite(p.F_max)) v = std::max(v, sum - p.F_max);
  bool any = false;
  for (int j = 0; j < c; ++j) any = any || lambda(k + j) > 0;
  if (any && p.F_min > 0) v = std::max(v, p.F_min - sum);
  for (Eigen::Index i = 0; i < p.W_g.rows(); ++i) {
    const double dg = p.W_g.row(i).dot(lambda) + p.delta0_g(i);
    v = std::max({v, p.g_lo(i) - dg, dg - p.g_hi(i)});
  }
  return std::max(v, 0.0);
}

}  // namespace

double qpcc_violation(const QpccProblem& p, ConstRef<VecX> lambda) {
  VecX dc, da;
  return violation_into(p, lambda, dc, da);
}

struct QpccWorkspace::Scratch {
  Structure st;
  QpResult cur, trial, rel;
  VecX best, Hx, dc, da;
  std::vector<char> active, next, best_active, all_active;
  std::vector<std::vector<char>> alts;  // the infeasible start's fallback branches
  WorkingSet best_ws;
  VisitedBranches visited;
  std::vector<std::pair<double, int>> want;
  QpWarmStart warm;
};

QpccWorkspace::QpccWorkspace() : QpccWorkspace(QpSettings{}) {}
QpccWorkspace::QpccWorkspace(const QpSettings& qp) : solver(qp), scratch(std::make_unique<Scratch>()) {}
QpccWorkspace::~QpccWorkspace() = default;
QpccWorkspace::QpccWorkspace(QpccWorkspace&&) noexcept = default;
QpccWorkspace& QpccWorkspace::operator=(QpccWorkspace&&) noexcept = default;

QpccResult solve_qpcc_branch(const QpccProblem& problem, const std::vector<char>& active,
                             const QpccSettings& settings) {
  validate(problem);
  HYPLAN_THROW_UNLESS(static_cast<int>(active.size()) == problem.c(),
                      "QPCC: branch expected " << problem.c() << " entries, got "
                                               << active.size());
  Structure st;
  build(problem, st);
  set_branch(problem, active, st.qp);
  const QpResult qr = solve_qp(st.qp, settings.qp);
  QpccResult r;
  r.active = active;
  r.branches_solved = 1;
  r.qp_iterations = qr.iterations;
  r.qp_outer_iterations = qr.outer_iterations;
  VecX Hx, dc, da;
  fill(problem, st, qr.x, r, Hx, dc, da);
  r.feasible = qr.status == QpStatus::optimal && feasible_point(problem, qr.x, dc, da);
  r.stop = qr.status == QpStatus::optimal     ? QpccStop::converged
           : qr.status == QpStatus::infeasible ? QpccStop::infeasible
                                               : QpccStop::qp_failure;
  r.cause = qr.cause;
  const double e0 = problem.delta0_e.norm();
  r.goal_reached = r.feasible && r.effector_error <= settings.goal_rel_tol * e0 + settings.goal_abs_tol;
  return r;
}

QpccResult solve_qpcc(const QpccProblem& problem, ConstRef<VecX> lambda_c_guess,
                      const QpccSettings& settings) {
  QpccWorkspace ws(settings.qp);
  QpccResult out;
  solve_qpcc(problem, lambda_c_guess, settings, ws, out);
  return out;
}

QpccResult solve_qpcc(const QpccProblem& problem, ConstRef<VecX> lambda_c_guess,
                      const QpccSettings& settings, QpccWorkspace& workspace) {
  QpccResult out;
  solve_qpcc(problem, lambda_c_guess, settings, workspace, out);
  return out;
}

void solve_qpcc(const QpccProblem& problem, ConstRef<VecX> lambda_c_guess,
                const QpccSettings& settings, QpccWorkspace& workspace, QpccResult& out) {
  validate(problem);
  const int k = problem.k(), c = problem.c();
  HYPLAN_THROW_UNLESS(lambda_c_guess.size() == c && lambda_c_guess.allFinite(),
                      "QPCC: initial contact forces expected " << c << " finite entries, got "
                                                               << lambda_c_guess.size());
  if (!workspace.scratch) workspace.scratch = std::make_unique<QpccWorkspace::Scratch>();
  QpccWorkspace::Scratch& w = *workspace.scratch;
  Structure& st = w.st;
  build(problem, st);
  ActiveSetQp& solver = workspace.solver;
  if (workspace.k != k || workspace.c != c || !workspace.carry_working_set) workspace.working_set.reset();
  bool first = true;
  w.visited.clear(c);
  // the result is reset field by field (its vectors keep their storage)
  out.stop = QpccStop::infeasible;
  out.feasible = false;
  out.goal_reached = false;
  out.pivots = out.branches_solved = out.qp_iterations = out.qp_outer_iterations = 0;
  out.objective = out.effector_error = out.max_violation = 0;
  out.cause.clear();
  out.cause.reserve(320);
  bool have_best = false;
  double best_obj = kInf;
  // every buffer a branch can touch is sized now, so that no later branch (pivot, fallback,
  // relaxation) allocates in a frame whose sizes did not change (failure messages aside)
  {
    const int n = k + c, m = c + k + 1 + static_cast<int>(problem.W_g.rows());
    for (QpResult* r : {&w.cur, &w.trial, &w.rel}) {
      r->x.resize(n);
      r->y_A.resize(m);
      r->y_x.resize(n);
      r->working_set.rows.resize(m);
      r->working_set.bounds.resize(n);
      r->cause.reserve(160);
    }
    // at most: the start, its 4 fallbacks, and per pivot round up to c neighbours tried
    w.visited.flat.reserve((static_cast<size_t>(std::max(settings.max_pivots, 0) + 1) * c + 5) * c);
    w.want.reserve(c);
    w.alts.resize(4);
    for (auto& a : w.alts) a.reserve(c);
    w.all_active.assign(c, 1);
    w.best.resize(n);
    w.best_active.reserve(c);
    w.best_ws.rows.reserve(m);
    w.best_ws.bounds.reserve(n);
    w.next.reserve(c);
    out.active.reserve(c);
  }

  // solve one branch into r; the solver keeps H, A and hot-starts from the previous branch
  auto solve_branch = [&](const std::vector<char>& active, QpResult& r) {
    set_branch(problem, active, st.qp);
    w.visited.insert(active);
    ++out.branches_solved;
    if (first) {
      w.warm.working_set = workspace.working_set;  // the last frame's branch, or none
      solver.solve(st.qp, w.warm, r);
    } else {
      solver.hot_start(st.qp.g, st.qp.lbA, st.qp.ubA, st.qp.lb, st.qp.ub, r);
    }
    first = false;
    out.qp_iterations += r.iterations;
    out.qp_outer_iterations += r.outer_iterations;
    if (r.status == QpStatus::optimal && feasible_point(problem, r.x, w.dc, w.da)) {
      const double obj = r.objective + st.constant;  // the branch QP's ½xᵀHx + gᵀx
      if (obj < best_obj) {
        best_obj = obj;
        w.best = r.x;
        w.best_active = active;
        w.best_ws = r.working_set;
        have_best = true;
      }
    }
  };

  // starting branch from the guess; fallbacks all-active, all-inactive if it is infeasible
  std::vector<char>& active = w.active;
  active.resize(c);
  for (int j = 0; j < c; ++j) active[j] = lambda_c_guess(j) > 0 ? 1 : 0;
  QpResult& cur = w.cur;
  solve_branch(active, cur);
  bool relaxation_infeasible = false;
  if (cur.status == QpStatus::infeasible && c > 0) {
    // fallbacks: (1) the penetrating contacts active; (2) from the convex relaxation (both
    // λ_c ≥ 0 and δ_c ≥ 0, no complementarity; every branch lies inside it, so if it is
    // infeasible so is the QPCC): active where the force does more than the gap;
    // (3) all active, (4) all inactive.
    int nalt = 0;
    std::vector<char>& pen = w.alts[nalt++];
    pen.resize(c);
    for (int j = 0; j < c; ++j) pen[j] = problem.delta0_c(j) < 0 ? 1 : 0;
    set_branch(problem, w.all_active, st.qp);
    for (int j = 0; j < c; ++j) st.qp.ubA(j) = kInf;  // δ_c ≥ 0 and λ_c ≥ 0
    st.qp.lbA(c + k) = -kInf;  // the all-inactive branch has no F_min
    QpResult& rel = w.rel;
    solver.hot_start(st.qp.g, st.qp.lbA, st.qp.ubA, st.qp.lb, st.qp.ub, rel);
    out.qp_iterations += rel.iterations;
    if (rel.status == QpStatus::infeasible) {
      relaxation_infeasible = true;
    } else if (rel.status == QpStatus::optimal) {
      std::vector<char>& from_rel = w.alts[nalt++];
      from_rel.resize(c);
      for (int j = 0; j < c; ++j) {
        const double dj = st.qp.A.row(j).dot(rel.x) + problem.delta0_c(j);
        from_rel[j] = rel.x(k + j) * problem.W_c(j, k + j) >= dj ? 1 : 0;
      }
    }
    w.alts[nalt++].assign(c, 1);
    w.alts[nalt++].assign(c, 0);
    for (int a = 0; a < nalt; ++a) {
      const std::vector<char>& alt = w.alts[a];
      if (relaxation_infeasible || cur.status != QpStatus::infeasible) break;
      if (w.visited.contains(alt)) continue;
      active = alt;
      solve_branch(active, cur);
    }
  }
  if (cur.status != QpStatus::optimal) {
    out.stop = cur.status == QpStatus::infeasible ? QpccStop::infeasible : QpccStop::qp_failure;
    if (relaxation_infeasible) {
      out.cause.assign("infeasible: even the relaxation without complementarity has no point");
    } else {  // (appended into the kept capacity)
      out.cause.assign("starting branch and fallbacks: ");
      out.cause.append(to_string(cur.status));
      if (!cur.cause.empty()) out.cause.append(" (").append(cur.cause).append(")");
    }
  } else {
    std::vector<std::pair<double, int>>& want = w.want;
    std::vector<char>& next = w.next;
    QpResult& trial = w.trial;
    for (;;) {
      // contacts that want to change, by violation
      w.Hx.noalias() = st.qp.H * cur.x;
      const double gscale =
          std::max({1e-300, st.qp.g.lpNorm<Eigen::Infinity>(), w.Hx.lpNorm<Eigen::Infinity>()});
      const double tol = settings.multiplier_tol * gscale;
      const double lam_tol =
          settings.contact_tol * std::max(1.0, cur.x.tail(c).lpNorm<Eigen::Infinity>());
      const double gap_tol = settings.contact_tol *
                                 std::max(1.0, problem.delta0_c.lpNorm<Eigen::Infinity>()) +
                             10 * settings.qp.feasibility_tol;
      want.clear();
      for (int j = 0; j < c; ++j) {
        if (active[j]) {
          // active with λ_j ≈ 0: multiplier of δ_j = 0 at its upper side says "open"
          if (cur.x(k + j) > lam_tol) continue;
          const double v = -cur.y_A(j) * st.row_norm_c(j);
          if (v > tol) want.emplace_back(v, j);
        } else {
          // inactive with δ_j ≈ 0: multiplier of λ_j = 0 at its upper side says "push"
          const double dj = st.qp.A.row(j).dot(cur.x) + problem.delta0_c(j);
          if (dj > gap_tol) continue;
          const double v = -cur.y_x(k + j);
          if (v > tol) want.emplace_back(v, j);
        }
      }
      if (want.empty()) {
        out.stop = QpccStop::converged;
        break;
      }
      if (out.pivots >= settings.max_pivots) {
        out.stop = QpccStop::pivot_limit;
        break;
      }
      std::sort(want.begin(), want.end(), [](auto& a, auto& b) { return a.first > b.first; });
      bool moved = false, any_new = false;
      for (const auto& [v, j] : want) {
        next = active;
        next[j] = !next[j];
        if (w.visited.contains(next)) continue;
        any_new = true;
        solve_branch(next, trial);
        if (trial.status == QpStatus::optimal) {
          active.swap(next);
          std::swap(cur, trial);
          ++out.pivots;
          moved = true;
          break;
        }
        if (trial.status != QpStatus::infeasible) {
          // (appended into the result's kept capacity: no allocation in a frame loop)
          out.cause.assign("branch QP: ");
          out.cause.append(to_string(trial.status));
          out.cause.append(" ");
          out.cause.append(trial.cause);
        }
      }
      if (!moved) {
        out.stop = any_new ? QpccStop::no_feasible_pivot : QpccStop::cycle;
        break;
      }
    }
  }

  workspace.k = k;
  workspace.c = c;
  if (have_best && workspace.carry_working_set) workspace.working_set = w.best_ws;
  if (have_best) {
    fill(problem, st, w.best, out, w.Hx, w.dc, w.da);
    out.active = w.best_active;
    out.feasible = true;
  } else {
    out.lambda.setZero(k + c);
    out.active.assign(c, 0);
    out.feasible = false;
    w.best.setZero(k + c);
    fill(problem, st, w.best, out, w.Hx, w.dc, w.da);
    if (out.stop == QpccStop::converged) out.stop = QpccStop::infeasible;
  }
  const double e0 = problem.delta0_e.norm();
  out.goal_reached =
      out.feasible && out.effector_error <= settings.goal_rel_tol * e0 + settings.goal_abs_tol;
}

}  // namespace hyplan::qp
