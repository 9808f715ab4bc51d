#pragma once
// Subcommands of the hyplan CLI. Each add_* function registers one subcommand on its parent and
// binds a callback that sets `exit_code`. The CLI is thin: it parses, calls the library, prints.

#include <CLI/CLI.hpp>

namespace hyplan::cli {

/// Exit codes (docs/report-format.md has the table of target statuses behind them).
enum ExitCode : int {
  kExitOk = 0,
  kExitSomeUnreachable = 1,  ///< a plan outcome short of reached; `diff`: the reports differ
  kExitDiffers = 1,
  kExitBadInput = 2,
  kExitFailed = 3,
  kExitInterrupted = 130,
};

/// Set by the subcommand callbacks; returned by main.
extern int exit_code;

void add_verify_fem(CLI::App& verify);
void add_fem_demo(CLI::App& app);
/// `hyplan verify fk URDF --base LINK --tip LINK [--joints a,b,...] [--jacobian]` (cmd_verify_fk.cpp)
void add_verify_fk(CLI::App& verify);
/// `hyplan verify qp CASE.json` (apps/hyplan/cmd_verify_qp.cpp).
void add_verify_qp(CLI::App& verify);
/// `hyplan verify lcp CASE.json` (apps/hyplan/cmd_verify_lcp.cpp).
void add_verify_lcp(CLI::App& verify);
/// `hyplan check SCENE.yaml [--set path=value ...] [--print]` (cmd_check.cpp)
void add_check(CLI::App& app);
/// `hyplan phantom --out DIR [--format stl|obj|ply]` (cmd_phantom.cpp)
void add_phantom(CLI::App& app);
void add_plan(CLI::App& app);
void add_sweep(CLI::App& app);
void add_simulate(CLI::App& app);
/// `hyplan bench SCENE.yaml [--set path=value ...] [--frames N]` (cmd_bench.cpp)
void add_bench(CLI::App& app);
/// `hyplan diff A.json B.json [--tol KEY=VALUE ...] [--json]` (cmd_diff.cpp)
void add_diff(CLI::App& app);


}  // namespace hyplan::cli
