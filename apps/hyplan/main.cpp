// hyplan: planning of soft-rigid hybrid arms in contact with compliant tissue.
#include <exception>
#include <iostream>

#include "commands.hpp"
#include "hyplan/core/check.hpp"
#include "hyplan/version.hpp"

namespace hyplan::cli {
int exit_code = kExitOk;
}

int main(int argc, char** argv) {
  using namespace hyplan::cli;
  CLI::App app{
      "hyplan: plans robot-assisted transrectal prostate biopsy with a soft-rigid hybrid arm\n"
      "(rigid arm + soft silicone cylinder + ultrasound probe with a biopsy needle) in contact with\n"
      "a deformable patient model, under a cap on the total contact force.\n\n"
      "Exit codes: 0 success / every target reached, 1 some target not reached (its status says\n"
      "why; `diff`: the reports differ), 2 bad input, 3 numerical failure, 130 interrupted\n"
      "(docs/report-format.md).",
      "hyplan"};
  app.set_version_flag("--version", std::string("hyplan ") + hyplan::kVersion);
  app.require_subcommand(1);

  CLI::App* verify = app.add_subcommand(
      "verify", "Check hyplan's numerics against other tools' inputs/outputs (prints JSON)");
  verify->require_subcommand(1);
  add_verify_fem(*verify);
  add_fem_demo(app);
  add_verify_fk(*verify);
  add_verify_qp(*verify);
  add_verify_lcp(*verify);
  add_check(app);
  add_phantom(app);
  add_plan(app);
  add_sweep(app);
  add_simulate(app);
  add_bench(app);
  add_diff(app);

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    return rc == 0 ? kExitOk : kExitBadInput;
  } catch (const hyplan::InputError& e) {
    std::cerr << "hyplan: error: " << e.what() << "\n";
    return kExitBadInput;
  } catch (const std::exception& e) {
    std::cerr << "hyplan: failed: " << e.what() << "\n";
    return kExitFailed;
  }
  return exit_code;
}
