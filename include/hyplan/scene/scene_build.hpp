#pragma once
/// @file scene_build.hpp
/// From a validated SceneSpec to the models the planner runs on (HybridArm, Tissue, contact wall,
/// mapped targets and organ surfaces) at a given bed height, and the plan settings.

#include <memory>

#include "hyplan/planning/biopsy_plan.hpp"
#include "hyplan/scene/scene.hpp"

namespace hyplan::scene {

/// What is read from disk once per scene: the URDF chain, the organ meshes and the voxelized
/// volumes (prostate, bones), all in P.
struct SceneAssets {
  kinematics::SerialChain chain;
  std::vector<TriangleMesh> organ_meshes;  ///< in the order of patient.organs
  std::vector<HexMesh> organ_volumes;      ///< voxelized, for the prostate and bone roles (else empty)
};

SceneAssets load_scene_assets(const SceneSpec& scene);

/// The models at bed height `bed_height` (z offset of P in W), with the moduli of `variant`
/// (the robustness certificate's perturbed cases) applied.
std::unique_ptr<PlanModel> build_plan_model(const SceneSpec& scene, const SceneAssets& assets,
                                            double bed_height, const ModelVariant& variant = {});

/// The plan's model factory over the scene (the spec and assets must outlive it).
PlanModelFactory plan_model_factory(const SceneSpec& scene, const SceneAssets& assets);

/// The planner's settings from the scene (DESIGN.md §4 rules).
PlanSettings plan_settings(const SceneSpec& scene);

}  // namespace hyplan::scene
