// hyplan verify lcp CASE.json: solve one LCP (reference/lcp JSON format) with projected
// Gauss-Seidel (all rows Signorini: z ≥ 0, w = M z + q ≥ 0, zᵀw = 0).
#include <cmath>
#include <memory>
#include <string>

#include "cli_json.hpp"
#include "commands.hpp"
#include "hyplan/constraint/gauss_seidel.hpp"
#include "hyplan/constraint/lcp_io.hpp"
#include "hyplan/core/check.hpp"

namespace hyplan::cli {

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
    const constraint::LcpCase c = constraint::read_lcp_case(*path);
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
