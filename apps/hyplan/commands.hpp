#pragma once
// Subcommands of the hyplan CLI. Each add_* function registers one subcommand on its parent and
// binds a callback that sets `exit_code`. The CLI is thin: it parses, calls the library, prints.

#include <CLI/CLI.hpp>

namespace hyplan::cli {

/// Exit codes of DESIGN.md §4.
enum ExitCode : int {
  kExitOk = 0,
  kExitSomeUnreachable = 1,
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
/// `hyplan phantom --out DIR [--format stl|obj|ply]` (cmd_phantom.cpp)
void add_phantom(CLI::App& app);


}  // namespace hyplan::cli
