#pragma once
/// @file scene_io.hpp
/// Reading and writing YAML scene files (docs/scene-format.md, `format: 1`).
///
/// Every error is a hyplan::InputError whose message names the file, the 1-based line, the dotted
/// field path, what was expected and what came, e.g.
///   `scene.yaml:17: soft_part.material.young_modulus: expected a number > 0 Pa, got -5`.
/// Unknown fields are errors (the message lists the allowed keys). Values that came from an
/// override are reported as `scene.yaml: --set soft_part.material.young_modulus=-5: ...`.

#include <string>
#include <vector>

#include "hyplan/scene/scene.hpp"

namespace hyplan::scene {

/// Reads, overrides and validates a scene file. Relative paths in it are resolved against the
/// file's directory; mesh, URDF and targets files must exist; the URDF chain base_link → tip_link
/// is loaded to check the link names, the joint count of initial_joints and limit overrides, and
/// that the initial joints lie within the limits.
///
/// @param overrides  `dotted.path=value` strings (the CLI's `--set`), applied in order to the YAML
///   tree before validation. The value is parsed as YAML (`18e6`, `.nan`, `[0, 0, 1]`, `polar`).
///   Path components are map keys or sequence indices (`targets.0.radius=0.004`); a missing map key
///   is created (so defaults can be overridden) and then checked like any field, so a misspelt key
///   is an unknown-field error naming the override; an index past the end is an error.
SceneSpec load_scene(const std::string& path, const std::vector<std::string>& overrides = {});

/// Same from YAML text (tests, fuzzing). `source_path` names the text in messages and gives the
/// directory relative paths are resolved against ("" = the current directory, named "<string>").
SceneSpec parse_scene(const std::string& yaml_text, const std::string& source_path,
                      const std::vector<std::string>& overrides = {});

/// The effective scene as YAML: every field, paths absolute, rotations as 3×3 `rotation` rows,
/// numbers printed so that they read back to the same double. Targets are written inline (never as
/// targets_file). load(scene_to_yaml(s)) reproduces s exactly (and so does writing it again).
std::string scene_to_yaml(const SceneSpec& scene);

/// One-paragraph human summary (robot, joints, cylinder and grid nodes, organs, targets,
/// waypoints, force cap) as printed by `hyplan check`.
std::string scene_summary(const SceneSpec& scene);

}  // namespace hyplan::scene
