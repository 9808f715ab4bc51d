// hyplan verify lcp CASE.json: solve one LCP (reference/lcp JSON format) with projected
// Gauss-Seidel (all rows Signorini: z ≥ 0, w = M z + q ≥ 0, zᵀw = 0).
#include <cmath>
#include <fstream>
#include <memory>
#include <string>

#include "cli_json.hpp"
#include "commands.hpp"
#include "hyplan/constraint/gauss_seidel.hpp"
#include "hyplan/core/check.hpp"

namespace hyplan::cli {

namespace {

struct LcpCase {
  MatX M;
  VecX q;
};

LcpCase read_lcp(const std::string& path) {
  std::ifstream in(path);
  HYPLAN_THROW_UNLESS(in.good(), path << ": cannot open file");
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(in);
  } catch (const nlohmann::json::exception& e) {
    HYPLAN_THROW_UNLESS(false, path << ": not valid JSON: " << e.what());
  }
  HYPLAN_THROW_UNLESS(j.is_object() && j.contains("q") && j["q"].is_array(),
                      path << ": field \"q\": expected a list of numbers");
  HYPLAN_THROW_UNLESS(j.contains("M") && j["M"].is_array(),
                      path << ": field \"M\": expected a list of rows");
  const auto& q = j["q"];
  const auto& M = j["M"];
  const Eigen::Index n = static_cast<Eigen::Index>(q.size());
  HYPLAN_THROW_UNLESS(static_cast<Eigen::Index>(M.size()) == n,
                      path << ": field \"M\": expected " << n << " rows, got " << M.size());
  LcpCase c{MatX(n, n), VecX(n)};
  for (Eigen::Index i = 0; i < n; ++i) {
    HYPLAN_THROW_UNLESS(q[i].is_number(), path << ": field \"q[" << i << "]\": expected a number");
    c.q(i) = q[i].get<double>();
    HYPLAN_THROW_UNLESS(M[i].is_array() && static_cast<Eigen::Index>(M[i].size()) == n,
                        path << ": field \"M[" << i << "]\": expected a row of " << n
                             << " numbers");
    for (Eigen::Index k = 0; k < n; ++k) {
      HYPLAN_THROW_UNLESS(M[i][k].is_number(),
                          path << ": field \"M[" << i << "][" << k << "]\": expected a number");
      c.M(i, k) = M[i][k].get<double>();
    }
  }
  HYPLAN_THROW_UNLESS(c.M.allFinite() && c.q.allFinite(), path << ": fields \"M\"/\"q\": not finite");
  return c;
}

}  // namespace

void add_verify_lcp(CLI::App& verify) {
  auto path = std::make_shared<std::string>();
  auto tol = std::make_shared<double>(1e-10);
  auto iters = std::make_shared<int>(100000);
  CLI::App* cmd = verify.add_subcommand(
      "lcp", "Solve an LCP (reference/lcp JSON format) with projected Gauss-Seidel");
  cmd->add_option("CASE", *path, "problem file NAME.json")->required();
  cmd->add_option("--tol", *tol, "tolerance on the scaled residual")->capture_default_str();
  cmd->add_option("--max-iterations", *iters, "sweep cap")->capture_default_str();
  cmd->callback([path, tol, iters] {
    const LcpCase c = read_lcp(*path);
    constraint::GsSettings st;
    st.tolerance = *tol;
    st.max_iterations = *iters;
    const std::vector<constraint::RowType> types(c.q.size(), constraint::RowType::signorini);
    const constraint::GsResult r = constraint::solve_gauss_seidel(c.M, c.q, types, st);
    nlohmann::json out;
    out["z"] = vector_list(r.lambda);
    out["w"] = vector_list(r.delta);
    out["status"] = constraint::to_string(r.status);
    out["iterations"] = r.iterations;
    out["residual"] = std::isfinite(r.residual) ? nlohmann::json(r.residual) : nlohmann::json();
    if (!r.cause.empty()) out["cause"] = r.cause;
    print_json(out);
    exit_code = r.status == constraint::GsStatus::converged ? kExitOk : kExitFailed;
  });
}

}  // namespace hyplan::cli
