// Regression test of the whole plan on the shipped default scene (paper §V): every target reached
// at the nominal bed height with the probe kept in the rectum, the force cap never exceeded, and
// the report reproducible bit for bit apart from its timing section; the bed-height search and the
// withdrawal rule on a probe whose needle guide cannot reach the targets from inside.
#include <gtest/gtest.h>

#include <algorithm>
#include <nlohmann/json.hpp>

#include "hyplan/scene/scene_build.hpp"
#include "hyplan/scene/scene_io.hpp"

using namespace hyplan;

namespace {
struct PlanRun {
  PlanReport report;
  std::string json;
};
PlanRun run_default(const std::vector<std::string>& overrides = {}) {
  const std::string path = std::string(HYPLAN_SOURCE_DIR) + "/data/scenes/prostate_biopsy.yaml";
  const scene::SceneSpec sc = scene::load_scene(path, overrides);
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
  // the probe meets no wall force while inserted: the tissue stays at rest, its one factor is kept
  EXPECT_EQ(r.insertion.max_contact_force_sum, 0.0);
  EXPECT_EQ(r.insertion.tissue_factorizations, 1);
  ASSERT_EQ(r.targets.size(), 4u);
  for (const TargetReport& t : r.targets) {
    std::printf("  %s: %s, alignment %.3e m, miss %.3e m, depth %.4f m, bed %+.4f m, max sum F %.4f N,"
                " withdrawal %.4f m\n",
                t.name.c_str(), t.status.c_str(), t.alignment_error, t.needle.miss_distance,
                t.needle.depth, t.bed_height, t.max_contact_force_sum, t.alignment.max_withdrawal);
    EXPECT_EQ(t.status, "reached") << t.name << ": " << t.cause;
    EXPECT_TRUE(t.needle.hit) << t.name;
    EXPECT_LE(t.needle.miss_distance, t.radius) << t.name;
    EXPECT_LE(t.max_contact_force_sum, r.force_limit + 1e-9) << t.name;
    EXPECT_LE(t.insertion.max_contact_force_sum, r.force_limit + 1e-9);
    EXPECT_LE(t.alignment_error, 1e-4) << t.name;  // DESIGN §4: 0.1 mm
    // the needle starts well inside the rectum: the tip withdrew less than 30 mm of its 60 mm
    // insertion (README; planning.max_withdrawal alone would only guarantee 40 mm)
    EXPECT_LE(t.alignment.max_withdrawal, 0.03) << t.name;
    EXPECT_EQ(t.bed_height, 0.0) << t.name;  // no bed change needed with the 40° guide
    EXPECT_TRUE(t.bed_search.empty()) << t.name;
  }
  // a second run gives the same report, bit for bit, apart from the timing section
  const PlanRun b = run_default();
  EXPECT_EQ(a.json, b.json);
  const auto j = nlohmann::json::parse(a.json);
  EXPECT_FALSE(j.contains("timing"));
  EXPECT_EQ(j["totals"]["reached"], 4);
}

// The tissue factor kept while no element turns more than 0.05 rad (modified Newton steps,
// Tissue::assemble): the same plan outcome, and since the forces are exact the same physical
// result — every needle entry point within the 0.1 mm alignment tolerance of the exact run's.
// Each run stops at the first frame within that tolerance, and the needle's direction about the
// target is free, so two runs that stop at different frames may differ by up to about it.
// So: within 0.01 mm (a tenth of the tolerance) when both stop at the same frame, within the
// tolerance otherwise. Measured: ≤ 0.0006 mm in the Release build (the same frame counts); in
// the -O1 sanitized build rounding made T2's exact run stop three frames earlier, 0.053 mm apart.
TEST(BiopsyPlan, KeptTissueTangentGivesTheSamePlan) {
  const PlanRun exact = run_default();
  const PlanRun kept = run_default({"patient.tangent_refresh_angle=0.05"});
  ASSERT_EQ(kept.report.targets.size(), exact.report.targets.size());
  double max_d = 0;
  for (size_t i = 0; i < exact.report.targets.size(); ++i) {
    const TargetReport &a = exact.report.targets[i], &b = kept.report.targets[i];
    SCOPED_TRACE(a.name);
    EXPECT_EQ(b.status, a.status) << b.cause;
    EXPECT_LE(b.alignment_error, 1e-4);
    EXPECT_LE(b.max_contact_force_sum, kept.report.force_limit + 1e-9);
    ASSERT_TRUE(a.needle.entry_P.has_value() && b.needle.entry_P.has_value());
    const double d = (*b.needle.entry_P - *a.needle.entry_P).norm();
    std::printf("  %s: entry points %.2e m apart, alignment %.3e / %.3e m\n", a.name.c_str(), d,
                a.alignment_error, b.alignment_error);
    EXPECT_LE(d, a.alignment.frames == b.alignment.frames ? 1e-5 : 1e-4)
        << a.alignment.frames << " / " << b.alignment.frames << " alignment frames";
    max_d = std::max(max_d, d);
    std::printf("     tissue factorizations over %d / %d alignment frames: %d exact, %d kept\n",
                a.alignment.frames, b.alignment.frames, a.alignment.tissue_factorizations,
                b.alignment.tissue_factorizations);
    EXPECT_LT(b.alignment.tissue_factorizations, a.alignment.tissue_factorizations / 2);
  }
  EXPECT_GT(max_d, 0.0);  // the option took effect: other steps, the same result
}

// A 15° guide (the earlier default) reaches the anterior targets only with the tip pulled back to
// the entry: the alignment stops as "withdrawn", the bed search runs its evaluations (each a fresh
// insertion and alignment) and the target is reported unreachable with the cause, never "reached"
// from outside the rectum. Two evaluations per target keep the test short.
TEST(BiopsyPlan, WithdrawnProbeIsUnreachableAfterTheBedSearch) {
  const PlanRun a = run_default({"probe.needle_direction=[-0.25881904510252074, 0, 0.9659258262890683]",
                                 "planning.bed_search_evaluations=2"});
  const PlanReport& r = a.report;
  ASSERT_EQ(r.targets.size(), 4u);
  int withdrawn = 0;
  for (const TargetReport& t : r.targets) {
    std::printf("  15 deg guide: %s %s, withdrawal %.4f m, %zu bed evaluations\n", t.name.c_str(),
                t.status.c_str(), t.alignment.max_withdrawal, t.bed_search.size());
    EXPECT_LE(t.max_contact_force_sum, r.force_limit + 1e-9) << t.name;
    if (t.status == "reached") {
      EXPECT_LE(t.alignment.max_withdrawal, 0.04) << t.name;
      continue;
    }
    ++withdrawn;
    EXPECT_EQ(t.status, "unreachable") << t.name;
    EXPECT_NE(t.cause.find("max_withdrawal"), std::string::npos) << t.cause;
    EXPECT_EQ(t.alignment.status, "withdrawn") << t.name;
    EXPECT_GT(t.alignment.max_withdrawal, 0.04) << t.name;
    // the nominal height plus the evaluations the search was allowed; withdrawn runs score 1
    ASSERT_GE(t.bed_search.size(), 2u) << t.name;
    EXPECT_LE(t.bed_search.size(), 3u) << t.name;
    for (const BedEvaluation& e : t.bed_search) {
      EXPECT_FALSE(e.hit && e.objective < 1.0) << t.name;  // such a height would have been taken
      EXPECT_GE(e.bed_height, -0.05 - 1e-12);
      EXPECT_LE(e.bed_height, 0.05 + 1e-12);
    }
  }
  EXPECT_GE(withdrawn, 1);  // measured: T2, T3, T4 withdraw past 40 mm, T1 is reached (38 mm)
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
