// Regression test of the whole plan on the shipped default scene (paper §V): every target reached,
// the hard one only after the automatic bed-height change, the force cap never exceeded, and the
// report reproducible bit for bit apart from its timing section.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "hyplan/scene/scene_build.hpp"
#include "hyplan/scene/scene_io.hpp"

using namespace hyplan;

namespace {
struct PlanRun {
  PlanReport report;
  std::string json;
};
PlanRun run_default() {
  const std::string path = std::string(HYPLAN_SOURCE_DIR) + "/data/scenes/prostate_biopsy.yaml";
  const scene::SceneSpec sc = scene::load_scene(path);
  const scene::SceneAssets assets = scene::load_scene_assets(sc);
  const PlanReport r = run_biopsy_plan(
      [&](double bed) { return scene::build_plan_model(sc, assets, bed); }, scene::plan_settings(sc));
  return {r, report_to_json(r, "prostate_biopsy.yaml", false)};
}
}  // namespace

TEST(BiopsyPlan, DefaultSceneReachesEveryTargetWithinTheForceCap) {
  const PlanRun a = run_default();
  const PlanReport& r = a.report;
  EXPECT_TRUE(r.complete);
  EXPECT_EQ(r.insertion.status, "converged");
  EXPECT_LE(r.insertion.final_error, 1e-3);
  ASSERT_EQ(r.targets.size(), 4u);
  int moved_bed = 0;
  for (const TargetReport& t : r.targets) {
    std::printf("  %s: %s, alignment %.3e m, miss %.3e m, depth %.4f m, bed %+.4f m, max sum F %.4f N\n",
                t.name.c_str(), t.status.c_str(), t.alignment_error, t.needle.miss_distance,
                t.needle.depth, t.bed_height, t.max_contact_force_sum);
    EXPECT_EQ(t.status, "reached") << t.name << ": " << t.cause;
    EXPECT_TRUE(t.needle.hit) << t.name;
    EXPECT_LE(t.needle.miss_distance, t.radius) << t.name;
    EXPECT_LE(t.max_contact_force_sum, r.force_limit + 1e-9) << t.name;
    EXPECT_LE(t.insertion.max_contact_force_sum, r.force_limit + 1e-9);
    EXPECT_LE(t.alignment_error, 1e-4) << t.name;  // DESIGN §4: 0.1 mm
    moved_bed += t.bed_height != 0.0;
  }
  // three targets at the nominal bed height, the fourth (T4, the most anterior) after the search
  EXPECT_EQ(r.targets[3].name, "T4");
  EXPECT_NE(r.targets[3].bed_height, 0.0);
  EXPECT_EQ(moved_bed, 1);
  // a second run gives the same report, bit for bit, apart from the timing section
  const PlanRun b = run_default();
  EXPECT_EQ(a.json, b.json);
  const auto j = nlohmann::json::parse(a.json);
  EXPECT_FALSE(j.contains("timing"));
  EXPECT_EQ(j["totals"]["reached"], 4);
}

// The paper's Fig. 9 design study: the same plan with the 18 MPa and 0.08 MPa cylinders.
class BiopsyPlanModulus : public ::testing::TestWithParam<const char*> {};

TEST_P(BiopsyPlanModulus, ReachesEveryTargetWithinTheForceCap) {
  const std::string path = std::string(HYPLAN_SOURCE_DIR) + "/data/scenes/prostate_biopsy.yaml";
  const scene::SceneSpec sc =
      scene::load_scene(path, {std::string("soft_part.material.young_modulus=") + GetParam()});
  const scene::SceneAssets assets = scene::load_scene_assets(sc);
  const PlanReport r = run_biopsy_plan(
      [&](double bed) { return scene::build_plan_model(sc, assets, bed); }, scene::plan_settings(sc));
  ASSERT_EQ(r.targets.size(), 4u);
  for (const TargetReport& t : r.targets) {
    std::printf("  E %s: %s %s, alignment %.3e m, bed %+.4f m, max sum F %.4f N\n", GetParam(),
                t.name.c_str(), t.status.c_str(), t.alignment_error, t.bed_height,
                t.max_contact_force_sum);
    EXPECT_EQ(t.status, "reached") << t.name << ": " << t.cause;
    EXPECT_LE(t.max_contact_force_sum, r.force_limit + 1e-9);
    EXPECT_LE(t.alignment_error, 1e-4) << t.name;
  }
}

INSTANTIATE_TEST_SUITE_P(PaperFig9, BiopsyPlanModulus, ::testing::Values("18e6", "0.08e6"));
