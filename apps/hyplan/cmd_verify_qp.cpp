// hyplan verify qp CASE.json: solve one Maros-Meszaros JSON case with the in-house active-set QP.
#include <memory>
#include <string>

#include "cli_json.hpp"
#include "commands.hpp"
#include "hyplan/qp/active_set_qp.hpp"
#include "hyplan/qp/qp_problem_io.hpp"

namespace hyplan::cli {

void add_verify_qp(CLI::App& verify) {
  auto path = std::make_shared<std::string>();
  CLI::App* cmd = verify.add_subcommand(
      "qp", "Solve a Maros-Meszaros QP case (reference/qp JSON format) with the active-set QP");
  cmd->add_option("CASE", *path, "problem file NAME.json")->required();
  cmd->callback([path] {
    const qp::QpCase c = qp::read_qp_case(*path);
    const qp::QpResult res = qp::solve_qp(c.problem);
    nlohmann::json out;
    out["x"] = vector_list(res.x);
    out["objective"] = res.objective + c.r;
    out["status"] = qp::to_string(res.status);
    out["iterations"] = res.iterations;
    out["outer_iterations"] = res.outer_iterations;
    out["constraint_violation"] = qp::constraint_violation(c, res.x, false);
    out["kkt"] = {{"stationarity", res.kkt.stationarity},
                  {"primal_feasibility", res.kkt.primal_feasibility},
                  {"dual_feasibility", res.kkt.dual_feasibility},
                  {"complementarity", res.kkt.complementarity}};
    if (!res.cause.empty()) out["cause"] = res.cause;
    print_json(out);
    exit_code = res.status == qp::QpStatus::optimal ? kExitOk : kExitFailed;
  });
}

}  // namespace hyplan::cli
