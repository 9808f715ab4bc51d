// The bed-height search (docs/design.md, "the bed search"): for a target not reached at the
// scene's bed height, the smallest bed move, to within planning.bed_tolerance, at which it is
// reached with the required force headroom and lesion margin.
//
// Each bed height is a whole plan of the target (insertion, alignment, shot) on a fresh model;
// the shortfall φ(b) ≥ 0 measures how far that plan is from "reached with margin" and is 0
// exactly there. The search brackets the smallest move with an outward scan (offsets ±Δ, ±2Δ,
// … in order of size), then closes each bracket found at that size (both sides when both reach)
// with NLopt's COBYLA (minimize |b − b₀| subject to φ(b) ≤ 0), and finishes by bisection if COBYLA
// leaves it wider than the tolerance. Deterministic: the same heights in the same order every run.

#include <nlopt.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <sstream>

#include "plan_steps.hpp"

namespace hyplan::detail {

namespace {

constexpr double kForceToMetres = 1e-3;  // 1 N of missing force headroom counts as 1 mm of margin

// φ ≥ 0: 0 iff reached with both margins. Continuous where the plan's figures cross a status
// boundary that has a measure — the lesion margin (reached ↔ missed), the alignment error
// (reached ↔ stalled out of tolerance), the withdrawal (↔ withdrawn) — and positive for every
// status short of reached: an alignment stopped unconverged within tolerance (frame cap, cycle)
// scores at least 1e-3 of the tolerance; a plan that got no usable needle line (infeasible
// alignment, failed insertion or numerics) scores a fixed step above every other.
double shortfall(const TargetReport& t, const PlanSettings& s) {
  const double tol = s.alignment_tolerance;
  const double lesion = std::max(0.0, s.min_lesion_margin - t.lesion_margin);
  const double force = kForceToMetres * std::max(0.0, s.min_force_margin - t.force_margin);
  const double line = std::max(0.0, t.alignment_error - tol);
  switch (t.status) {
    case TargetStatus::reached: return lesion + force;
    case TargetStatus::hit_not_converged:
    case TargetStatus::missed: return std::max(1e-3 * tol, lesion + force + line);
    case TargetStatus::withdrawn:
      return std::max(1e-3 * tol, lesion + force + line + std::max(0.0, t.alignment.max_withdrawal - s.max_withdrawal));
    case TargetStatus::unreachable:
      return 0.1 + lesion + kForceToMetres * s.min_force_margin + t.alignment.final_error;
    case TargetStatus::insertion_failed: return 1.0 + t.insertion.final_error;
    default: return 10.0;  // failed, interrupted
  }
}

struct Search {
  const PlanModelFactory& factory;
  const PlanSettings& s;
  int target;
  const PlanOptions& o;
  std::map<double, TargetReport> cache;  // by absolute bed height
  std::vector<BedEvaluation> evals;      // in the order tried
  int budget;

  bool exhausted() const { return budget <= 0 || interrupted(o); }
  bool cached(double bed) const {
    auto it = cache.lower_bound(bed - 1e-6);
    return it != cache.end() && it->first <= bed + 1e-6;
  }
  const TargetReport& at(double bed) {
    // a height within a micrometre of one already planned is that one (COBYLA and the bisection
    // may ask for the same height up to rounding)
    auto it = cache.lower_bound(bed - 1e-6);
    if (it != cache.end() && it->first <= bed + 1e-6) return it->second;
    --budget;
    TargetReport t;
    try {
      t = plan_target_at(factory, s, target, bed, o);
    } catch (const std::exception& e) {
      // (e.g. a model that cannot be built at this height): this height fails, the search goes on
      t.status = TargetStatus::failed;
      t.bed_height = bed - s.bed_height;
      t.cause = std::string("bed height ") + std::to_string((bed - s.bed_height) * 1e3) + " mm: " + e.what();
    }
    it = cache.emplace(bed, std::move(t)).first;
    add(it->second);
    return it->second;
  }
  void add(const TargetReport& t) {
    BedEvaluation e;
    e.bed_height = t.bed_height;
    e.objective = shortfall(t, s);
    e.status = t.status;
    e.alignment_error = t.alignment_error;
    e.miss_distance = t.needle.miss_distance;
    e.force_margin = t.force_margin;
    e.lesion_margin = t.lesion_margin;
    e.cause = t.cause;
    evals.push_back(e);
  }
  bool feasible(double bed) { return shortfall(at(bed), s) == 0.0; }
};

}  // namespace

TargetReport search_bed_height(const PlanModelFactory& factory, const PlanSettings& s, int target,
                               const TargetReport& at_nominal, const PlanOptions& o) {
  const double b0 = s.bed_height;
  Search q{factory, s, target, o, {}, {}, std::max(1, s.bed_search_evaluations)};
  q.cache.emplace(b0, at_nominal);
  q.add(at_nominal);
  const double lo = s.bed_height_min, hi = s.bed_height_max;
  const double step = std::max(s.bed_step, s.bed_tolerance);

  // 1. bracket: the first scan level with a feasible height; each feasible side's `inside` is
  // the level before it (nearer b₀)
  std::vector<std::pair<double, double>> brackets;  // (feasible, inside)
  double prev_pos = b0, prev_neg = b0;
  for (int k = 1; !q.exhausted(); ++k) {
    const double up = std::min(hi, b0 + k * step), down = std::max(lo, b0 - k * step);
    const bool can_up = up > prev_pos, can_down = down < prev_neg;
    if (!can_up && !can_down) break;  // both ends of the range tried
    if (can_up && q.feasible(up)) brackets.push_back({up, prev_pos});
    if (can_down && !q.exhausted() && q.feasible(down)) brackets.push_back({down, prev_neg});
    if (!brackets.empty()) break;
    prev_pos = up;
    prev_neg = down;
  }

  // 2. the smallest move in each (inside, feasible]: COBYLA on min |b − b₀| s.t. φ(b) ≤ 0, then
  // bisection; the choice below takes the smaller of the two sides
  for (auto [feas, inside] : brackets) {
    if (std::abs(feas - inside) <= s.bed_tolerance || q.exhausted()) continue;
    struct Ctx {
      Search* q;
      double b0;
      std::exception_ptr error;  // an exception inside a callback, rethrown after NLopt returns
    } ctx{&q, b0, nullptr};
    try {
      nlopt::opt opt(nlopt::LN_COBYLA, 1);
      opt.set_lower_bounds(std::vector<double>{std::min(inside, feas)});
      opt.set_upper_bounds(std::vector<double>{std::max(inside, feas)});
      opt.set_min_objective(
          [](unsigned, const double* x, double* grad, void* d) -> double {
            const Ctx& c = *static_cast<Ctx*>(d);
            if (grad) grad[0] = x[0] >= c.b0 ? 1.0 : -1.0;
            return std::abs(x[0] - c.b0);
          },
          &ctx);
      opt.add_inequality_constraint(
          [](unsigned, const double* x, double*, void* d) -> double {
            Ctx& c = *static_cast<Ctx*>(d);
            if (c.q->exhausted()) throw nlopt::forced_stop();  // the budget: the bisection decides
            try {
              return shortfall(c.q->at(x[0]), c.q->s) / c.q->s.alignment_tolerance;
            } catch (...) {  // (plan_target_at's own errors are statuses; this is e.g. bad_alloc)
              c.error = std::current_exception();
              throw nlopt::forced_stop();
            }
          },
          &ctx, 1e-9);
      opt.set_xtol_abs(0.5 * s.bed_tolerance);
      opt.set_initial_step(0.5 * std::abs(feas - inside));
      opt.set_maxeval(std::max(1, q.budget));
      std::vector<double> x{feas};
      double f = 0;
      opt.optimize(x, f);
    } catch (const nlopt::forced_stop&) {
      // the budget ran out (or the error kept in ctx, rethrown below): the cache holds every
      // height planned so far, which is all the bisection and the choice use
    } catch (const nlopt::roundoff_limited&) {
      // COBYLA stopped on round-off: the same; the bisection finishes the bracket
    }
    if (ctx.error) std::rethrow_exception(ctx.error);
    // the tightest bracket the cache now holds: the feasible height nearest b₀ on feas's side and
    // the infeasible one just inside it; bisection while it is wider than the tolerance
    for (;;) {
      const double sgn = feas > b0 ? 1.0 : -1.0;
      for (const auto& [b, t] : q.cache) {
        const double d = sgn * (b - b0);
        if (d < 0) continue;
        if (shortfall(t, s) == 0.0) {
          if (d < sgn * (feas - b0)) feas = b;
        }
      }
      for (const auto& [b, t] : q.cache) {
        const double d = sgn * (b - b0);
        if (d < 0 || d >= sgn * (feas - b0)) continue;
        if (shortfall(t, s) > 0.0 && d > sgn * (inside - b0)) inside = b;
      }
      const double mid = 0.5 * (feas + inside);
      // (a midpoint already planned — a bracket narrower than the cache's micrometre — ends it)
      if (std::abs(feas - inside) <= s.bed_tolerance || q.exhausted() || q.cached(mid)) break;
      q.at(mid);
    }
  }

  // 3. the choice: the smallest move reached with both margins; else the smallest move reached
  // at all (its margins then say what is short); else unreachable, with the nominal figures
  const TargetReport* best = nullptr;
  for (int pass = 0; pass < 2 && !best; ++pass)
    for (const auto& [b, t] : q.cache) {
      const bool ok = pass == 0 ? shortfall(t, s) == 0.0 : t.status == TargetStatus::reached;
      if (!ok) continue;
      const double d = std::abs(b - b0), db = best ? std::abs(best->bed_height) : 0.0;
      if (!best || d < db || (d == db && b - b0 > best->bed_height)) best = &t;  // ties: the higher bed
    }
  TargetReport out = best ? *best : at_nominal;
  if (!best) {
    const TargetStatus was = at_nominal.status;
    out.status = was == TargetStatus::insertion_failed ? was : TargetStatus::unreachable;
    if (was == TargetStatus::interrupted || interrupted(o)) out.status = TargetStatus::interrupted;
    std::ostringstream why;
    why << "no bed height tried in [" << (lo - b0) * 1e3 << ", " << (hi - b0) * 1e3 << "] mm reaches it ("
        << q.evals.size() << " tried";
    if (interrupted(o)) why << ", interrupted";
    else if (q.budget <= 0) why << ", the budget of planning.bed_search_evaluations spent";
    why << "); at the nominal height: " << to_string(was) << ": " << at_nominal.cause;
    out.cause = why.str();
  }
  out.bed_search = q.evals;
  return out;
}

}  // namespace hyplan::detail
