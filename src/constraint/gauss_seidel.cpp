#include "hyplan/constraint/gauss_seidel.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <utility>

#include "hyplan/core/check.hpp"

namespace hyplan::constraint {

const char* to_string(GsStatus s) {
  switch (s) {
    case GsStatus::converged: return "converged";
    case GsStatus::max_iterations: return "max_iterations";
    case GsStatus::diverged: return "diverged";
    case GsStatus::infeasible: return "infeasible";
    case GsStatus::zero_diagonal: return "zero_diagonal";
  }
  return "unknown";
}

namespace {

std::string num(double v) {
  std::ostringstream o;
  o << v;
  return o.str();
}

void validate(ConstRef<MatX> W, ConstRef<VecX> delta0, const std::vector<RowType>& types) {
  const Eigen::Index n = delta0.size();
  HYPLAN_THROW_UNLESS(W.rows() == n && W.cols() == n, "Gauss-Seidel: W expected "
                                                          << n << "x" << n << ", got " << W.rows()
                                                          << "x" << W.cols());
  HYPLAN_THROW_UNLESS(static_cast<Eigen::Index>(types.size()) == n,
                      "Gauss-Seidel: expected " << n << " row types, got " << types.size());
  HYPLAN_THROW_UNLESS(W.allFinite(), "Gauss-Seidel: W has a NaN or infinite entry");
  HYPLAN_THROW_UNLESS(delta0.allFinite(), "Gauss-Seidel: delta0 has a NaN or infinite entry");
}

double residual_of(ConstRef<MatX> W, ConstRef<VecX> delta0, const std::vector<RowType>& types,
                   ConstRef<VecX> lambda, VecX& delta) {
  const Eigen::Index n = delta0.size();
  delta.resize(n);
  delta.noalias() = W * lambda;  // no temporary for the product (this runs every sweep)
  delta += delta0;
  const double s = std::max(1.0, n ? delta0.lpNorm<Eigen::Infinity>() : 0.0);
  double lmax = 1.0;
  for (Eigen::Index i = 0; i < n; ++i)
    if (types[i] == RowType::signorini) lmax = std::max(lmax, lambda(i));
  double res = 0;
  for (Eigen::Index i = 0; i < n; ++i) {
    if (types[i] == RowType::equality) {
      res = std::max(res, std::abs(delta(i)) / s);
    } else {
      res = std::max(res, std::max(-lambda(i), 0.0) / s);
      res = std::max(res, std::max(-delta(i), 0.0) / s);
      res = std::max(res, std::abs(lambda(i) * delta(i)) / (s * lmax));
    }
  }
  if (!std::isfinite(res) || !delta.allFinite()) return std::numeric_limits<double>::infinity();
  return res;
}

}  // namespace

double mcp_residual(ConstRef<MatX> W, ConstRef<VecX> delta0, const std::vector<RowType>& types,
                    ConstRef<VecX> lambda) {
  validate(W, delta0, types);
  HYPLAN_THROW_UNLESS(lambda.size() == delta0.size(),
                      "Gauss-Seidel: lambda expected size " << delta0.size() << ", got "
                                                            << lambda.size());
  VecX delta;
  return residual_of(W, delta0, types, lambda, delta);
}

GsResult solve_gauss_seidel(ConstRef<MatX> W, ConstRef<VecX> delta0,
                            const std::vector<RowType>& types, const GsSettings& settings,
                            const VecX& lambda0) {
  GsResult res;
  solve_gauss_seidel(W, delta0, types, settings, lambda0, res);
  return res;
}

void solve_gauss_seidel(ConstRef<MatX> W, ConstRef<VecX> delta0, const std::vector<RowType>& types,
                        const GsSettings& settings, const VecX& lambda0, GsResult& res) {
  validate(W, delta0, types);
  const Eigen::Index n = delta0.size();
  HYPLAN_THROW_UNLESS(lambda0.size() == 0 || lambda0.size() == n,
                      "Gauss-Seidel: warm start expected size " << n << ", got "
                                                                << lambda0.size());
  HYPLAN_THROW_UNLESS(lambda0.allFinite(), "Gauss-Seidel: warm start has a NaN or infinite entry");
  HYPLAN_THROW_UNLESS(settings.tolerance > 0 && settings.max_iterations >= 0,
                      "Gauss-Seidel: expected tolerance > 0 and max_iterations >= 0");
  res.status = GsStatus::max_iterations;
  res.iterations = 0;
  res.residual = 0;
  res.cause.clear();
  if (lambda0.size()) res.lambda = lambda0;
  else res.lambda.setZero(n);
  for (Eigen::Index i = 0; i < n; ++i)
    if (types[i] == RowType::signorini) res.lambda(i) = std::max(res.lambda(i), 0.0);
  // the status is decided on the returned point: never claim a point that fails the test
  auto done = [&](GsStatus st) {
    res.residual = residual_of(W, delta0, types, res.lambda, res.delta);
    res.status = st;
    if (st == GsStatus::converged && !(res.residual <= settings.tolerance)) {
      res.status = GsStatus::max_iterations;
      res.cause = "final residual above tolerance";
    }
  };

  // rows Gauss-Seidel cannot update: a certificate of infeasibility, or a zero diagonal
  for (Eigen::Index i = 0; i < n; ++i) {
    if (W(i, i) > 0) continue;
    const bool sig = types[i] == RowType::signorini;
    // Signorini row with δ⁰_i < 0, W_ij ≤ 0 on Signorini columns and 0 on equality columns:
    // δ_i < 0 for every admissible λ
    bool certificate = sig && delta0(i) < 0;
    for (Eigen::Index j = 0; j < n && certificate; ++j)
      certificate = types[j] == RowType::signorini ? W(i, j) <= 0 : W(i, j) == 0;
    if (!sig && W.row(i).cwiseAbs().maxCoeff() == 0 && delta0(i) != 0) certificate = true;
    if (certificate) {
      res.cause = "row " + std::to_string(i) +
                  " cannot satisfy its constraint for any admissible lambda (delta0 = " +
                  num(delta0(i)) + ")";
      return done(GsStatus::infeasible);
    }
    if (residual_of(W, delta0, types, res.lambda, res.delta) <= settings.tolerance)
      return done(GsStatus::converged);  // the start point already solves it
    res.cause = "W(" + std::to_string(i) + "," + std::to_string(i) + ") = " +
                num(W(i, i)) + " <= 0: Gauss-Seidel cannot update this row";
    return done(GsStatus::zero_diagonal);
  }

  const double scale = std::max(1.0, n ? delta0.lpNorm<Eigen::Infinity>() : 0.0);
  const double wmin = n ? W.diagonal().minCoeff() : 1.0;
  const double limit = settings.divergence_limit * scale / std::min(1.0, wmin);
  VecX& delta = res.delta;  // the sweeps' residual scratch; done() refills it at the end
  for (int it = 0; it < settings.max_iterations; ++it) {
    // one sweep: each row solved for its own λ_i with the others held, then projected
    for (Eigen::Index i = 0; i < n; ++i) {
      const double di = delta0(i) + W.row(i).dot(res.lambda);
      double li = res.lambda(i) - di / W(i, i);
      if (types[i] == RowType::signorini) li = std::max(li, 0.0);
      res.lambda(i) = li;
    }
    res.iterations = it + 1;
    if (!res.lambda.allFinite() || res.lambda.lpNorm<Eigen::Infinity>() > limit) {
      res.cause = "lambda grew beyond " + num(limit);
      return done(GsStatus::diverged);
    }
    if (residual_of(W, delta0, types, res.lambda, delta) <= settings.tolerance)
      return done(GsStatus::converged);
  }
  res.cause = "sweep cap reached";
  return done(GsStatus::max_iterations);
}

}  // namespace hyplan::constraint
