// hyplan check: read and validate a scene file without planning (docs/scene-format.md).
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include "commands.hpp"
#include "hyplan/scene/scene_io.hpp"

namespace hyplan::cli {

namespace {

struct CheckArgs {
  std::string scene;
  std::vector<std::string> overrides;
  bool print_yaml = false;
};

void run_check(const CheckArgs& a) {
  // InputError propagates to main, which prints it on stderr and exits with kExitBadInput
  const scene::SceneSpec s = scene::load_scene(a.scene, a.overrides);
  std::cout << scene::scene_summary(s);
  if (a.print_yaml) std::cout << "---\n" << scene::scene_to_yaml(s);
  exit_code = kExitOk;
}

}  // namespace

void add_check(CLI::App& app) {
  auto args = std::make_shared<CheckArgs>();
  CLI::App* cmd = app.add_subcommand(
      "check",
      "Validate a scene file without planning: prints a summary and exits 0, or prints the first "
      "error (file:line: field: expected ..., got ...) on stderr and exits 2");
  cmd->add_option("scene", args->scene, "scene file (YAML, format: 1)")->required();
  cmd->add_option("--set", args->overrides,
                  "override a field before validation: dotted.path=value, value parsed as YAML "
                  "(e.g. --set soft_part.material.young_modulus=18e6); repeatable")
      ->allow_extra_args(false)
      ->multi_option_policy(CLI::MultiOptionPolicy::TakeAll);
  cmd->add_flag("--print", args->print_yaml,
                "also print the effective scene (every field, paths resolved) as YAML");
  cmd->callback([args] { run_check(*args); });
}

}  // namespace hyplan::cli
