#include "hyplan/qp/active_set_qp.hpp"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

#include "hyplan/core/check.hpp"

namespace hyplan::qp {

const char* to_string(QpStatus s) {
  switch (s) {
    case QpStatus::optimal: return "optimal";
    case QpStatus::infeasible: return "infeasible";
    case QpStatus::unbounded: return "unbounded";
    case QpStatus::max_iterations: return "max_iterations";
  }
  return "unknown";
}

namespace {


bool all_finite(const MatX& M) { return M.allFinite(); }

// inner (Goldfarb-Idnani) outcome
enum class GiOutcome { optimal, infeasible, iteration_limit };

}  // namespace

namespace {

// The residuals with caller-owned scratch for A x and the stationarity vector (no allocation
// once they have their sizes).
KktResiduals kkt_residuals_into(const QpProblem& p, ConstRef<VecX> x, ConstRef<VecX> y_A,
                                ConstRef<VecX> y_x, VecX& Ax, VecX& st) {
  KktResiduals k;
  Ax.resize(p.m());
  Ax.noalias() = p.A * x;
  st.resize(p.n());
  st.noalias() = p.H * x;
  st += p.g;
  st -= y_x;
  if (p.m() > 0) st.noalias() -= p.A.transpose() * y_A;
  k.stationarity = st.size() ? st.lpNorm<Eigen::Infinity>() : 0.0;
  auto one = [&k](double v, double lo, double hi, double y) {
    if (std::isfinite(lo)) k.primal_feasibility = std::max(k.primal_feasibility, lo - v);
    if (std::isfinite(hi)) k.primal_feasibility = std::max(k.primal_feasibility, v - hi);
    // y > 0 pushes against the lower bound, y < 0 against the upper one
    if (y > 0) {
      if (!std::isfinite(lo)) k.dual_feasibility = std::max(k.dual_feasibility, y);
      else k.complementarity = std::max(k.complementarity, std::abs(y * (v - lo)));
    } else if (y < 0) {
      if (!std::isfinite(hi)) k.dual_feasibility = std::max(k.dual_feasibility, -y);
      else k.complementarity = std::max(k.complementarity, std::abs(y * (hi - v)));
    }
  };
  for (int i = 0; i < p.m(); ++i) one(Ax(i), p.lbA(i), p.ubA(i), y_A(i));
  for (int j = 0; j < p.n(); ++j) one(x(j), p.lb(j), p.ub(j), y_x(j));
  return k;
}

}  // namespace

KktResiduals kkt_residuals(const QpProblem& p, ConstRef<VecX> x, ConstRef<VecX> y_A,
                           ConstRef<VecX> y_x) {
  VecX Ax, st;
  return kkt_residuals_into(p, x, y_A, y_x, Ax, st);
}

// -------------------------------------------------------------------------------------------
// Goldfarb-Idnani state. Constraint ids: 0..m-1 the rows of A, m..m+n-1 the variable bounds.
// A working-set entry enforces sign·a_idᵀ x ≥ sign·bound (sign +1: lower bound, −1: upper).
struct ActiveSetQp::Impl {
  struct Entry {
    int id;
    int sign;
    bool eq;
  };

  QpProblem p;
  int n = 0, m = 0;
  double rho = 0;
  bool regularized = false;
  Eigen::LLT<MatX> llt;
  MatX J;  // L⁻ᵀ Q
  MatX R;  // upper triangular, leading q×q block used
  int q = 0;
  std::vector<Entry> ws;
  VecX u;  // multipliers of ws (first q entries)
  VecX x;
  VecX rownorm;
  std::vector<std::int8_t> in_ws;  // per id: 0, +1, −1
  std::vector<char> ignored;       // redundant dependent constraints skipped this solve
  int iterations = 0;
  int max_iterations = 0;
  int adds_since_refresh = 0;
  static constexpr int kRefreshEvery = 8;
  bool infeasible_input = false;
  std::string cause;

  // scratch (sized by solve(); the frame loop reuses it, so a solve of an unchanged size does
  // not allocate)
  VecX d, z, r, Ax, wy, wjg;
  VecX Hx, kkt_Ax, kkt_st, anchor, gk, step, Ad;
  MatX Hr;
  WorkingSet guess;
  char cause_buf[160];

  Impl() { cause.reserve(sizeof cause_buf); }
  void set_cause(const char* text) { cause.assign(text); }

  double lower(int id) const { return id < m ? p.lbA(id) : p.lb(id - m); }
  double upper(int id) const { return id < m ? p.ubA(id) : p.ub(id - m); }
  double bound(int id, int sign) const { return sign > 0 ? lower(id) : -upper(id); }
  bool is_eq(int id) const { return lower(id) == upper(id); }
  double norm_of(int id) const { return id < m ? rownorm(id) : 1.0; }
  // aᵀv for constraint id (without sign)
  double dot(int id, const VecX& v) const { return id < m ? p.A.row(id).dot(v) : v(id - m); }
  // d = sign · Jᵀ a_id
  void jt_normal(int id, int sign, VecX& out) const {
    if (id < m)
      out.noalias() = J.transpose() * p.A.row(id).transpose();
    else
      out = J.row(id - m).transpose();
    if (sign < 0) out = -out;
  }
  double feas_tol(double b, double tol) const { return tol * std::max(1.0, std::abs(b)); }

  // Append the normal with d = Jᵀn to the factorization (Givens from the bottom up).
  void add_factor(VecX& dd) {
    for (int j = n - 1; j > q; --j) {
      const double a = dd(j - 1), b = dd(j);
      if (b == 0.0) continue;
      const double h = std::hypot(a, b);
      const double c = a / h, s = b / h;
      dd(j - 1) = h;
      dd(j) = 0.0;
      for (int i = 0; i < n; ++i) {
        const double x1 = J(i, j - 1), x2 = J(i, j);
        J(i, j - 1) = c * x1 + s * x2;
        J(i, j) = -s * x1 + c * x2;
      }
    }
    for (int i = 0; i <= q; ++i) R(i, q) = dd(i);
    for (int i = q + 1; i < n; ++i) R(i, q) = 0.0;
    ++q;
  }

  // Remove working-set position k and restore R's triangularity.
  void drop_factor(int k) {
    for (int c = k; c < q - 1; ++c) R.col(c).head(q) = R.col(c + 1).head(q);
    R.col(q - 1).setZero();
    for (int j = k; j < q - 1; ++j) {
      const double a = R(j, j), b = R(j + 1, j);
      if (b == 0.0) continue;
      const double h = std::hypot(a, b);
      const double c = a / h, s = b / h;
      for (int col = j; col < q - 1; ++col) {
        const double r1 = R(j, col), r2 = R(j + 1, col);
        R(j, col) = c * r1 + s * r2;
        R(j + 1, col) = -s * r1 + c * r2;
      }
      R(j + 1, j) = 0.0;
      for (int i = 0; i < n; ++i) {
        const double x1 = J(i, j), x2 = J(i, j + 1);
        J(i, j) = c * x1 + s * x2;
        J(i, j + 1) = -s * x1 + c * x2;
      }
    }
    in_ws[ws[k].id] = 0;
    ws.erase(ws.begin() + k);
    for (int i = k; i < q - 1; ++i) u(i) = u(i + 1);
    --q;
  }

  // x, u of the equality-constrained minimum on the working set:
  // x = J₁R⁻ᵀb − J₂J₂ᵀg, u = R⁻¹(R⁻ᵀb + J₁ᵀg).
  void compute_xu(const VecX& g) {
    const auto Rq = R.topLeftCorner(q, q).triangularView<Eigen::Upper>();
    auto y1 = wy.head(q);
    for (int i = 0; i < q; ++i) y1(i) = bound(ws[i].id, ws[i].sign);
    Rq.transpose().solveInPlace(y1);
    wjg.noalias() = J.transpose() * g;
    x.noalias() = J.leftCols(q) * y1;
    x.noalias() -= J.rightCols(n - q) * wjg.tail(n - q);
    auto uq = u.head(q);
    uq = y1 + wjg.head(q);
    Rq.solveInPlace(uq);
  }

  // Drop inequality entries with negative multipliers until (x, ws) is an S-pair.
  void make_dual_feasible(const VecX& g) {
    for (;;) {
      compute_xu(g);
      int k = -1;
      double worst = 0;
      const double scale = q ? std::max(1.0, u.head(q).lpNorm<Eigen::Infinity>()) : 1.0;
      for (int i = 0; i < q; ++i)
        if (!ws[i].eq && u(i) < -1e-14 * scale && u(i) < worst) worst = u(i), k = i;
      if (k < 0) break;
      drop_factor(k);
      ++iterations;
    }
    for (int i = 0; i < q; ++i)
      if (!ws[i].eq) u(i) = std::max(u(i), 0.0);
  }

  // Try to put a normal into the factorization without a step (warm start); false if dependent.
  bool push_without_step(int id, int sign, double dep_tol) {
    if (in_ws[id] != 0 || q >= n) return false;
    jt_normal(id, sign, d);
    const double dn = d.norm();
    if (dn == 0.0 || d.tail(n - q).norm() <= dep_tol * dn) return false;
    add_factor(d);
    ws.push_back({id, sign, is_eq(id)});
    in_ws[id] = static_cast<std::int8_t>(sign);
    return true;
  }

  // The Goldfarb-Idnani add step for constraint (id, sign): primal/dual steps, dropping blocking
  // constraints, until it is in the working set.
  GiOutcome add_constraint(int id, int sign, const VecX& g, const QpSettings& st) {
    const bool eq = is_eq(id);
    const double b = bound(id, sign);
    const double tol = feas_tol(b, st.feasibility_tol);
    double up = 0.0;
    for (;;) {
      if (iterations >= max_iterations) return GiOutcome::iteration_limit;
      jt_normal(id, sign, d);
      const double dn = d.norm();
      const double d2 = q < n ? d.tail(n - q).norm() : 0.0;
      const bool dependent = dn == 0.0 || d2 <= st.dependence_tol * dn;
      const double s = sign * dot(id, x) - b;
      // dual step direction r = R⁻¹d₁
      auto rq = r.head(q);
      rq = d.head(q);
      R.topLeftCorner(q, q).triangularView<Eigen::Upper>().solveInPlace(rq);
      double t1 = kInf;
      int k = -1;
      const double r_tol = q ? 1e-15 * std::max(1.0, rq.lpNorm<Eigen::Infinity>()) : 0.0;
      for (int i = 0; i < q; ++i) {
        if (ws[i].eq || rq(i) <= r_tol) continue;
        const double ratio = u(i) / rq(i);
        if (ratio < t1) t1 = ratio, k = i;
      }
      const double t2 = dependent ? kInf : std::max(0.0, -s) / (d2 * d2);
      if (t1 == kInf && t2 == kInf) {
        if (std::abs(s) <= tol) {
          ignored[id] = 1;  // redundant: dependent on the working set and satisfied
          return GiOutcome::optimal;
        }
        std::snprintf(cause_buf, sizeof cause_buf,
                      "constraint %d cannot be satisfied together with the working set (infeasible)", id);
        set_cause(cause_buf);
        return GiOutcome::infeasible;
      }
      ++iterations;
      if (!dependent) z.noalias() = J.rightCols(n - q) * d.tail(n - q);
      if (t2 <= t1) {
        // full step: the constraint becomes active
        x += t2 * z;
        u.head(q) -= t2 * rq;
        up += t2;
        add_factor(d);
        ws.push_back({id, sign, eq});
        in_ws[id] = static_cast<std::int8_t>(sign);
        u(q - 1) = up;
        // recompute x, u on the new working set now and then (removes drift)
        if (++adds_since_refresh >= kRefreshEvery) {
          adds_since_refresh = 0;
          make_dual_feasible(g);
        }
        return GiOutcome::optimal;
      }
      // partial step: a blocking constraint's multiplier reaches zero; drop it
      if (!dependent) x += t1 * z;
      u.head(q) -= t1 * rq;
      up += t1;
      drop_factor(k);
    }
  }

  // Pick the most violated constraint (violation / ‖a‖). Returns false if none.
  bool most_violated(const QpSettings& st, int& id_out, int& sign_out) {
    Ax.noalias() = p.A * x;
    double best = 0;
    id_out = -1;
    auto consider = [&](int id, double v, double nrm) {
      if (in_ws[id] != 0 || ignored[id] || nrm == 0.0) return;
      const double lo = lower(id), hi = upper(id);
      if (std::isfinite(lo) && lo - v > feas_tol(lo, st.feasibility_tol)) {
        const double sc = (lo - v) / nrm;
        if (sc > best) best = sc, id_out = id, sign_out = +1;
      }
      if (std::isfinite(hi) && v - hi > feas_tol(hi, st.feasibility_tol)) {
        const double sc = (v - hi) / nrm;
        if (sc > best) best = sc, id_out = id, sign_out = -1;
      }
    };
    for (int i = 0; i < m; ++i) consider(i, Ax(i), rownorm(i));
    for (int j = 0; j < n; ++j) consider(m + j, x(j), 1.0);
    return id_out >= 0;
  }

  // Solve the (regularized) subproblem with linear term g from the current factorization state.
  GiOutcome run(const VecX& g, const QpSettings& st) {
    std::fill(ignored.begin(), ignored.end(), 0);
    // working entries whose bound has become infinite cannot stay
    for (int i = q - 1; i >= 0; --i)
      if (!std::isfinite(bound(ws[i].id, ws[i].sign))) drop_factor(i);
    for (int i = 0; i < q; ++i) ws[i].eq = is_eq(ws[i].id);
    make_dual_feasible(g);
    // equalities first (never dropped afterwards)
    for (int id = 0; id < m + n; ++id) {
      if (!is_eq(id) || in_ws[id] != 0 || (id < m && rownorm(id) == 0.0)) continue;
      const int sign = dot(id, x) - lower(id) <= 0 ? +1 : -1;
      const GiOutcome o = add_constraint(id, sign, g, st);
      if (o != GiOutcome::optimal) return o;
    }
    int id = -1, sign = 0;
    for (;;) {
      while (most_violated(st, id, sign)) {
        const GiOutcome o = add_constraint(id, sign, g, st);
        if (o != GiOutcome::optimal) return o;
      }
      // final refresh of x, u from the factors; done unless it uncovers a violation
      adds_since_refresh = 0;
      make_dual_feasible(g);
      if (!most_violated(st, id, sign)) return GiOutcome::optimal;
    }
  }

  void reset_factor() {
    J.setIdentity(n, n);  // L⁻ᵀ = U⁻¹ with U = Lᵀ
    llt.matrixU().solveInPlace(J);
    R.setZero(n, n);
    q = 0;
    ws.clear();
    u.setZero(n);
    d.setZero(n);
    z.setZero(n);
    r.setZero(n);
    wy.setZero(n);
    wjg.setZero(n);
    Ax.setZero(m);
    std::fill(in_ws.begin(), in_ws.end(), 0);
  }

  void working_set(WorkingSet& w) const {
    w.rows.assign(m, 0);
    w.bounds.assign(n, 0);
    for (const Entry& e : ws) {
      const std::int8_t s = e.eq ? 1 : static_cast<std::int8_t>(e.sign);
      if (e.id < m) w.rows[e.id] = s;
      else w.bounds[e.id - m] = s;
    }
  }

  // Is d a direction of unbounded descent: H d ≈ 0, gᵀd < 0, feasible for all t ≥ 0?
  bool recession_direction(const VecX& dir) {
    const double dn = dir.lpNorm<Eigen::Infinity>();
    if (dn == 0.0) return false;
    const double hn = std::max(1.0, p.H.cwiseAbs().rowwise().sum().maxCoeff());
    Hx.noalias() = p.H * dir;
    if (Hx.lpNorm<Eigen::Infinity>() > 1e-9 * hn * dn) return false;
    if (p.g.dot(dir) >= -1e-12 * std::max(1.0, p.g.lpNorm<Eigen::Infinity>()) * dn) return false;
    Ad.resize(m);
    Ad.noalias() = p.A * dir;
    auto ok = [&](double v, double lo, double hi, double nrm) {
      const double t = 1e-9 * nrm * dn;
      if (std::isfinite(lo) && v < -t) return false;
      if (std::isfinite(hi) && v > t) return false;
      return true;
    };
    for (int i = 0; i < m; ++i)
      if (!ok(Ad(i), p.lbA(i), p.ubA(i), rownorm(i))) return false;
    for (int j = 0; j < n; ++j)
      if (!ok(dir(j), p.lb(j), p.ub(j), 1.0)) return false;
    return true;
  }

  void finish(QpStatus status, int outer_iterations, QpResult& res) {
    res.status = status;
    res.iterations = iterations;
    res.outer_iterations = outer_iterations;
    res.x = x;
    res.y_A.setZero(m);
    res.y_x.setZero(n);
    for (int i = 0; i < q; ++i) {
      const double y = ws[i].sign * u(i);
      if (ws[i].id < m) res.y_A(ws[i].id) = y;
      else res.y_x(ws[i].id - m) = y;
    }
    Hx.noalias() = p.H * x;
    res.objective = 0.5 * x.dot(Hx) + p.g.dot(x);
    res.kkt = kkt_residuals_into(p, res.x, res.y_A, res.y_x, kkt_Ax, kkt_st);
    working_set(res.working_set);
    res.regularized = regularized;
    res.cause.assign(cause);
  }

  // The proximal-point outer loop (a single pass when H ≻ 0). anchor0: the first proximal anchor
  // (null: 0).
  void outer(const QpSettings& st, const VecX* anchor0, QpResult& res) {
    iterations = 0;
    cause.clear();
    max_iterations = st.max_iterations > 0 ? st.max_iterations : 50 * (n + m) + 5000;
    if (infeasible_input) {
      x.setZero(n);
      finish(QpStatus::infeasible, 0, res);
      return;
    }
    if (anchor0) anchor = *anchor0;
    else anchor.setZero(n);
    gk = p.g;
    if (regularized) gk -= rho * anchor;
    int outer_it = 0;
    double prev_step = kInf;
    for (;;) {
      ++outer_it;
      const GiOutcome o = run(gk, st);
      if (o != GiOutcome::optimal) {
        if (o == GiOutcome::iteration_limit) set_cause("iteration cap reached");
        finish(o == GiOutcome::infeasible ? QpStatus::infeasible : QpStatus::max_iterations,
               outer_it, res);
        return;
      }
      if (!regularized) break;
      step = x - anchor;
      const double sn = step.lpNorm<Eigen::Infinity>();
      // converged: the step is negligible, or the stationarity residual of the original
      // problem, ρ‖x_{k+1} − x_k‖, is at rounding level (x itself carries cond(H+ρI)·eps noise)
      if (sn <= st.prox_step_tol * std::max(1.0, x.lpNorm<Eigen::Infinity>())) break;
      Hx.noalias() = p.H * x;
      const double gscale = std::max({1.0, p.g.lpNorm<Eigen::Infinity>(), Hx.lpNorm<Eigen::Infinity>()});
      if (rho * sn <= st.prox_stationarity_tol * gscale) break;
      if (outer_it >= 3 && sn >= 0.5 * prev_step && recession_direction(step)) {
        set_cause("unbounded: recession direction with zero curvature and descent found");
        finish(QpStatus::unbounded, outer_it, res);
        return;
      }
      if (outer_it >= st.max_outer_iterations || !x.allFinite() ||
          x.lpNorm<Eigen::Infinity>() > 1e30) {
        const bool blow = !x.allFinite() || x.lpNorm<Eigen::Infinity>() > 1e30;
        set_cause(blow ? "iterates diverge (probably unbounded, not certified)"
                       : "proximal outer-iteration cap reached");
        finish(QpStatus::max_iterations, outer_it, res);
        return;
      }
      prev_step = sn;
      anchor = x;
      gk = p.g;
      gk -= rho * anchor;
    }
    finish(QpStatus::optimal, outer_it, res);
  }
};

namespace {

void validate_bounds(ConstRef<VecX> lo, ConstRef<VecX> hi, const char* name_lo, const char* name_hi) {
  for (Eigen::Index i = 0; i < lo.size(); ++i) {
    HYPLAN_THROW_UNLESS(!std::isnan(lo(i)) && !std::isnan(hi(i)),
                        name_lo << "/" << name_hi << "[" << i << "]: expected a number, got NaN");
    HYPLAN_THROW_UNLESS(lo(i) <= hi(i), name_lo << "[" << i << "] = " << lo(i) << " > " << name_hi
                                                << "[" << i << "] = " << hi(i));
    HYPLAN_THROW_UNLESS(lo(i) < kInf && hi(i) > -kInf,
                        name_lo << "/" << name_hi << "[" << i << "]: bound on the wrong infinity");
  }
}

void validate(const QpProblem& p) {
  const Eigen::Index n = p.g.size();
  HYPLAN_THROW_UNLESS(p.H.rows() == n && p.H.cols() == n,
                      "QP: H expected " << n << "x" << n << ", got " << p.H.rows() << "x"
                                        << p.H.cols());
  HYPLAN_THROW_UNLESS(p.A.cols() == n || p.A.rows() == 0,
                      "QP: A expected " << n << " columns, got " << p.A.cols());
  HYPLAN_THROW_UNLESS(p.lbA.size() == p.A.rows() && p.ubA.size() == p.A.rows(),
                      "QP: lbA/ubA expected size " << p.A.rows() << ", got " << p.lbA.size()
                                                   << "/" << p.ubA.size());
  HYPLAN_THROW_UNLESS(p.lb.size() == n && p.ub.size() == n,
                      "QP: lb/ub expected size " << n << ", got " << p.lb.size() << "/"
                                                 << p.ub.size());
  HYPLAN_THROW_UNLESS(all_finite(p.H), "QP: H has a NaN or infinite entry");
  HYPLAN_THROW_UNLESS(p.g.allFinite(), "QP: g has a NaN or infinite entry");
  HYPLAN_THROW_UNLESS(all_finite(p.A), "QP: A has a NaN or infinite entry");
  if (n > 0) {  // (maxCoeff of an empty matrix is undefined)
    const double hn = std::max(1.0, p.H.cwiseAbs().maxCoeff());
    HYPLAN_THROW_UNLESS((p.H - p.H.transpose()).cwiseAbs().maxCoeff() <= 1e-12 * hn,
                        "QP: H expected symmetric, max |H - H^T| = "
                            << (p.H - p.H.transpose()).cwiseAbs().maxCoeff());
  }
  validate_bounds(p.lbA, p.ubA, "lbA", "ubA");
  validate_bounds(p.lb, p.ub, "lb", "ub");
}

}  // namespace

ActiveSetQp::ActiveSetQp(QpSettings settings) : settings_(settings), impl_(new Impl) {}
ActiveSetQp::~ActiveSetQp() = default;
ActiveSetQp::ActiveSetQp(ActiveSetQp&&) noexcept = default;
ActiveSetQp& ActiveSetQp::operator=(ActiveSetQp&&) noexcept = default;

QpResult ActiveSetQp::solve(const QpProblem& problem, const QpWarmStart& warm) {
  QpResult res;
  solve(problem, warm, res);
  return res;
}

void ActiveSetQp::solve(const QpProblem& problem, const QpWarmStart& warm, QpResult& result) {
  validate(problem);
  // every input check before the solver's state changes: a throw leaves the last solve intact
  if (warm.x)
    HYPLAN_THROW_UNLESS(warm.x->size() == problem.n() && warm.x->allFinite(),
                        "QP warm start: x expected " << problem.n() << " finite entries");
  if (warm.working_set)
    HYPLAN_THROW_UNLESS(static_cast<int>(warm.working_set->rows.size()) == problem.m() &&
                            static_cast<int>(warm.working_set->bounds.size()) == problem.n(),
                        "QP warm start: working set expected sizes " << problem.m() << "/"
                                                                     << problem.n());
  Impl& s = *impl_;
  s.p = problem;
  if (s.p.A.rows() == 0) s.p.A.resize(0, problem.n());
  s.n = problem.n();
  s.m = problem.m();
  s.rownorm.resize(s.m);
  for (int i = 0; i < s.m; ++i) s.rownorm(i) = s.p.A.row(i).norm();
  s.in_ws.assign(s.m + s.n, 0);
  s.ignored.assign(s.m + s.n, 0);
  s.ws.reserve(s.m + s.n);
  s.adds_since_refresh = 0;
  s.infeasible_input = false;
  for (int i = 0; i < s.m; ++i)  // an empty row must hold 0 within its bounds
    if (s.rownorm(i) == 0.0 && (s.p.lbA(i) > 0.0 || s.p.ubA(i) < 0.0)) s.infeasible_input = true;
  // factorize H, or H + ρI when H is only semidefinite
  // scale of H: the largest diagonal entry (relative, so that a uniformly scaled problem is
  // treated the same way); an all-zero H (an LP) uses 1
  double hdiag = s.n ? s.p.H.diagonal().cwiseAbs().maxCoeff() : 1.0;
  if (!(hdiag > 0)) hdiag = 1.0;
  s.llt.compute(s.p.H);
  bool pd = s.llt.info() == Eigen::Success;
  if (pd && s.n > 0) pd = s.llt.matrixLLT().diagonal().cwiseAbs2().minCoeff() >= 1e-9 * hdiag;
  s.regularized = !pd;
  s.rho = 0;
  if (!pd) {
    s.rho = settings_.prox_rho > 0 ? settings_.prox_rho : 1e-7 * hdiag;
    s.Hr = s.p.H;
    s.Hr.diagonal().array() += s.rho;
    s.llt.compute(s.Hr);
    if (s.llt.info() != Eigen::Success) {
      s.J.resize(0, 0);  // no usable factorization: a hot start now says "no previous solve"
      HYPLAN_THROW_UNLESS(false, "QP: H expected positive semidefinite; Cholesky of H + rho I failed");
    }
  }
  s.reset_factor();
  s.x.setZero(s.n);

  // guessed working set: given, or the constraints active at the given x
  const WorkingSet* guess = nullptr;
  if (warm.working_set) {
    guess = &*warm.working_set;
  } else if (warm.x) {
    s.guess.rows.assign(s.m, 0);
    s.guess.bounds.assign(s.n, 0);
    s.Ax.noalias() = s.p.A * *warm.x;
    auto side = [&](double v, double lo, double hi) -> std::int8_t {
      if (std::isfinite(lo) && std::abs(v - lo) <= s.feas_tol(lo, 1e-9)) return 1;
      if (std::isfinite(hi) && std::abs(v - hi) <= s.feas_tol(hi, 1e-9)) return -1;
      return 0;
    };
    for (int i = 0; i < s.m; ++i) s.guess.rows[i] = side(s.Ax(i), s.p.lbA(i), s.p.ubA(i));
    for (int j = 0; j < s.n; ++j) s.guess.bounds[j] = side((*warm.x)(j), s.p.lb(j), s.p.ub(j));
    guess = &s.guess;
  }
  if (guess && (!guess->rows.empty() || !guess->bounds.empty())) {
    for (int pass = 0; pass < 2; ++pass)  // equalities first
      for (int id = 0; id < s.m + s.n; ++id) {
        const int sg = id < s.m ? guess->rows[id] : guess->bounds[id - s.m];
        if (sg == 0 || (pass == 0) != s.is_eq(id)) continue;
        if (!std::isfinite(s.bound(id, sg))) continue;
        s.push_without_step(id, sg, settings_.dependence_tol);
      }
  }
  s.outer(settings_, warm.x ? &*warm.x : nullptr, result);
}

QpResult ActiveSetQp::hot_start(ConstRef<VecX> g, ConstRef<VecX> lbA, ConstRef<VecX> ubA,
                                ConstRef<VecX> lb, ConstRef<VecX> ub) {
  QpResult res;
  hot_start(g, lbA, ubA, lb, ub, res);
  return res;
}

void ActiveSetQp::hot_start(ConstRef<VecX> g, ConstRef<VecX> lbA, ConstRef<VecX> ubA,
                            ConstRef<VecX> lb, ConstRef<VecX> ub, QpResult& result) {
  Impl& s = *impl_;
  HYPLAN_THROW_UNLESS(s.J.rows() == s.n && s.n > 0, "QP hot start: no previous solve");
  HYPLAN_THROW_UNLESS(g.size() == s.n && lb.size() == s.n && ub.size() == s.n &&
                          lbA.size() == s.m && ubA.size() == s.m,
                      "QP hot start: sizes differ from the previous solve (n = " << s.n << ", m = "
                                                                               << s.m << ")");
  HYPLAN_THROW_UNLESS(g.allFinite(), "QP hot start: g has a NaN or infinite entry");
  validate_bounds(lbA, ubA, "lbA", "ubA");
  validate_bounds(lb, ub, "lb", "ub");
  s.p.g = g;
  s.p.lbA = lbA;
  s.p.ubA = ubA;
  s.p.lb = lb;
  s.p.ub = ub;
  s.infeasible_input = false;
  for (int i = 0; i < s.m; ++i)
    if (s.rownorm(i) == 0.0 && (s.p.lbA(i) > 0.0 || s.p.ubA(i) < 0.0)) s.infeasible_input = true;
  // semidefinite H: the proximal iteration continues from the last point (outer copies it)
  s.outer(settings_, s.regularized ? &s.x : nullptr, result);
}

QpResult solve_qp(const QpProblem& problem, const QpSettings& settings, const QpWarmStart& warm) {
  ActiveSetQp solver(settings);
  return solver.solve(problem, warm);
}

}  // namespace hyplan::qp
