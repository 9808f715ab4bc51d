// The whole plan on the shipped default scene (paper §V) and on scenes made to exercise its
// rules: every target reached with the alignment converged at rest, the force cap never
// exceeded, the report reproducible bit for bit; a perturbation battery (the answer is a
// continuous function of the inputs); the bed search's smallest move; honest statuses; the
// robustness certificate.
#include <gtest/gtest.h>

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "hyplan/scene/scene_build.hpp"
#include "hyplan/scene/scene_io.hpp"
#include "test_util.hpp"

using namespace hyplan;

namespace {
const std::string kPlanScene = std::string(HYPLAN_SOURCE_DIR) + "/data/scenes/prostate_biopsy.yaml";

struct PlanRun {
  PlanReport report;
  std::string json;
};
// Plans the scene; every report is also checked against docs/report.schema.json.
PlanRun run_scene(const std::string& path, const std::vector<std::string>& overrides = {},
                  int certificate_threads = 0) {
  const scene::SceneSpec sc = scene::load_scene(path, overrides);
  const scene::SceneAssets assets = scene::load_scene_assets(sc);
  PlanSettings ps = scene::plan_settings(sc);
  ps.robustness.threads = certificate_threads;
  const PlanReport r = run_biopsy_plan(scene::plan_model_factory(sc, assets), ps);
  PlanRun run{r, report_to_json(r, "scene.yaml", false)};
  const std::filesystem::path f = hyplan::test::scratch_dir("biopsy_plan") / "report.json";
  std::ofstream(f) << run.json;
  EXPECT_EQ(hyplan::test::report_schema_violations(f), "") << path;
  return run;
}
PlanRun run_default(const std::vector<std::string>& overrides = {}, int certificate_threads = 0) {
  return run_scene(kPlanScene, overrides, certificate_threads);
}

// A targets file (the format of targets_file) holding `targets`, each centre moved by `shift`.
void write_targets_file(const std::filesystem::path& f, const std::vector<scene::TargetSpec>& targets,
                        const Vec3& shift = Vec3::Zero()) {
  nlohmann::json list = nlohmann::json::array();
  for (const scene::TargetSpec& t : targets) {
    const Vec3 c = t.center_P + shift;
    list.push_back({{"name", t.name}, {"center", {c.x(), c.y(), c.z()}}, {"radius", t.radius}});
  }
  std::ofstream(f) << nlohmann::json{{"targets", list}}.dump(2);
}

// What "reached" promises, checked on every target that claims it.
void expect_reached_means_it(const TargetReport& t, const PlanSettings& s) {
  if (t.status != TargetStatus::reached) return;
  SCOPED_TRACE(t.name);
  EXPECT_EQ(t.alignment.status, StepStatus::converged);
  EXPECT_TRUE(t.needle.hit);
  EXPECT_LE(t.needle.miss_distance, t.radius);
  EXPECT_LE(t.alignment_error, s.alignment_tolerance);
  EXPECT_LE(t.alignment.rest_joint_step, s.rest_velocity_tol * s.h);
  EXPECT_LE(t.alignment.rest_tip_step, s.rest_tip_step);
  EXPECT_LE(t.alignment.rest_target_step, s.rest_target_step);
}
}  // namespace

// The default plan: 4/4 reached at the nominal bed height, each alignment converged at rest (the
// probe tip moving ≤ 0.01 mm per frame over its last 10 frames), the wall never deeper than
// 0.1 mm in the probe after a frame, force headroom on every target, and the certificate: each
// target replayed on the tissue and prostate moduli ×0.5 and ×2 and shot with 2 mm registration
// errors. The report is the same bit for bit twice, and the certificate does not change the plan.
TEST(BiopsyPlan, DefaultSceneReachesEveryTargetAtRest) {
  const PlanRun a = run_default();
  const PlanReport& r = a.report;
  const PlanSettings s = scene::plan_settings(scene::load_scene(kPlanScene));
  EXPECT_TRUE(r.complete);
  EXPECT_EQ(r.status, "planned");
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_EQ(r.insertion.status, StepStatus::converged) << r.insertion.cause;
  EXPECT_LE(r.insertion.final_error, s.insertion_tolerance);
  EXPECT_EQ(r.insertion.max_contact_force_sum, 0.0);  // the probe meets no wall force while inserted
  ASSERT_EQ(r.targets.size(), 4u);
  for (const TargetReport& t : r.targets) {
    const StepReport& al = t.alignment;
    std::printf("  %s: %s, alignment %.3e m (%d frames, %d rejected), miss %.3e m, depth %.4f m, force "
                "%.3f N (headroom %.3f N), rest: joints %.1e rad, tip %.1e m, target %.1e m per frame, "
                "deepest penetration %.3e m, certificate %d/%zu hit, worst miss %.2e m\n",
                t.name.c_str(), to_string(t.status), t.alignment_error, al.frames, al.rejected_frames,
                t.needle.miss_distance, t.needle.depth, al.final_contact_force, t.force_margin,
                al.rest_joint_step, al.rest_tip_step, al.rest_target_step, al.max_penetration,
                t.robustness.hits, t.robustness.cases.size(), t.robustness.worst_miss);
    EXPECT_EQ(t.status, TargetStatus::reached) << t.name << ": " << t.cause;
    expect_reached_means_it(t, s);
    EXPECT_LE(al.rest_tip_step, 1e-5) << t.name;  // issue: tip speed ≤ 0.01 mm per frame at the end
    EXPECT_LE(t.max_contact_force_sum, r.force_limit + 1e-9) << t.name;
    EXPECT_LE(al.max_penetration, s.max_penetration) << t.name;
    EXPECT_GT(t.force_margin, 0.0) << t.name;  // none ends at the cap (measured 2.2 N or more)
    // the needle starts well inside the rectum: the tip withdrew less than 30 mm of its 60 mm
    EXPECT_LE(al.max_withdrawal, 0.03) << t.name;
    EXPECT_EQ(t.bed_height, 0.0) << t.name;
    EXPECT_TRUE(t.bed_search.empty()) << t.name;
    // the certificate: nominal replay, 4 moduli, 6 registration errors
    ASSERT_TRUE(t.robustness.run) << t.name;
    ASSERT_EQ(t.robustness.cases.size(), 11u) << t.name;
    EXPECT_EQ(t.robustness.failed, 0) << t.name;
    const RobustnessCase& nominal = t.robustness.cases.front();
    EXPECT_EQ(nominal.name, "nominal");
    // the direct problem replaying the plan lands where the inverse one said (the frames are the
    // same mechanics; the Gauss-Seidel contact forces differ from the QPCC's at round-off)
    EXPECT_NEAR(nominal.miss_distance, t.needle.miss_distance, 1e-5) << t.name;
    EXPECT_EQ(t.robustness.hits, 11) << t.name;  // measured: every case hits, worst miss ≤ 2.03 mm
    for (const RobustnessCase& c : t.robustness.cases) {
      if (c.kind != "registration") continue;
      // a 2 mm displacement moves the centre at most 2 mm off the needle
      EXPECT_LE(c.miss_distance, nominal.miss_distance + 0.002 + 1e-12) << c.name;
    }
  }
  // the same plan again without the certificate: identical but for the robustness sections, and
  // a third run identical to the second bit for bit
  const PlanRun b = run_default({"planning.robustness.enabled=false"});
  const PlanRun c = run_default({"planning.robustness.enabled=false"});
  EXPECT_EQ(b.json, c.json);
  auto ja = nlohmann::json::parse(a.json), jb = nlohmann::json::parse(b.json);
  for (auto* j : {&ja, &jb})
    for (auto& t : (*j)["targets"]) t.erase("robustness");
  EXPECT_EQ(ja, jb);
  EXPECT_FALSE(ja.contains("timing"));
  EXPECT_EQ(ja["format"], 2);
  EXPECT_EQ(ja["totals"]["by_status"]["reached"], 4);
}

// The perturbation battery (12 runs): targets moved 0.3 mm along ±x, ±y, ±z, the cylinder's
// modulus ±0.7 %, the tissue's ±1 %, the force cap ±0.8 %. Each keeps every target's status at
// the nominal bed height, converges every alignment at rest, and lands within 1° of the
// unperturbed final joints and 1.5 mm of its needle entry point. Measured on the development
// machine: worst 0.65° and 0.37 mm (docs/validation.md has the wider study of
// scripts/perturbation_study.py).
TEST(BiopsyPlan, PerturbationBatteryGivesTheSameAnswer) {
  const std::vector<std::string> base{"planning.bed_search=false", "planning.robustness.enabled=false"};
  const PlanRun nominal = run_default(base);
  const PlanSettings s = scene::plan_settings(scene::load_scene(kPlanScene));
  const scene::SceneSpec sc = scene::load_scene(kPlanScene);
  std::vector<std::vector<std::string>> cases;
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("hyplan_battery_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  for (int axis = 0; axis < 3; ++axis)
    for (double sign : {1.0, -1.0}) {
      // the scene's targets, each moved 0.3 mm, in a targets file of their own
      const std::filesystem::path f = dir / ("targets_" + std::to_string(axis) + (sign > 0 ? "p" : "m") + ".json");
      write_targets_file(f, sc.targets, sign * 3e-4 * Vec3::Unit(axis));
      cases.push_back({"targets_file=" + f.string()});
    }
  cases.push_back({"soft_part.material.young_modulus=805600"});
  cases.push_back({"soft_part.material.young_modulus=794400"});
  cases.push_back({"patient.tissue.young_modulus=5050"});
  cases.push_back({"patient.tissue.young_modulus=4950"});
  cases.push_back({"planning.force_max=5.04"});
  cases.push_back({"planning.force_max=4.96"});
  ASSERT_GE(cases.size(), 12u);
  double worst_q = 0, worst_entry = 0;
  for (auto o : cases) {
    o.insert(o.end(), base.begin(), base.end());
    const PlanRun p = run_default(o);
    ASSERT_EQ(p.report.targets.size(), nominal.report.targets.size());
    for (size_t i = 0; i < p.report.targets.size(); ++i) {
      const TargetReport &a = nominal.report.targets[i], &b = p.report.targets[i];
      SCOPED_TRACE(b.name + " with " + o.front());
      EXPECT_EQ(b.status, a.status) << b.cause;
      EXPECT_EQ(b.alignment.status, StepStatus::converged) << b.alignment.cause;
      expect_reached_means_it(b, s);
      ASSERT_EQ(b.joint_angles.size(), a.joint_angles.size());
      const double dq = (b.joint_angles - a.joint_angles).cwiseAbs().maxCoeff() * 180 / M_PI;
      ASSERT_TRUE(a.needle.entry_P && b.needle.entry_P);
      const double de = (*b.needle.entry_P - *a.needle.entry_P).norm();
      EXPECT_LE(dq, 1.0);
      EXPECT_LE(de, 1.5e-3);
      worst_q = std::max(worst_q, dq);
      worst_entry = std::max(worst_entry, de);
    }
  }
  std::printf("  %zu perturbed plans: worst joint change %.3f deg, worst entry point %.3f mm\n", cases.size(),
              worst_q, worst_entry * 1e3);
  std::filesystem::remove_all(dir);
}

// The certificate does not depend on its thread count: T4 alone (5 mechanical cases), certified
// with 1 thread and with 3, gives the same report bit for bit.
TEST(BiopsyPlan, CertificateDoesNotDependOnTheThreadCount) {
  const scene::SceneSpec sc = scene::load_scene(kPlanScene);
  const std::filesystem::path f = hyplan::test::scratch_dir("certificate_threads") / "targets.json";
  write_targets_file(f, {sc.targets.back()});
  const std::vector<std::string> o{"targets_file=" + f.string(), "planning.bed_search=false"};
  const PlanRun one = run_default(o, 1), three = run_default(o, 3);
  ASSERT_EQ(one.report.targets.size(), 1u);
  EXPECT_TRUE(one.report.targets[0].robustness.run);
  EXPECT_EQ(one.report.targets[0].robustness.cases.size(), 11u);
  EXPECT_EQ(one.json, three.json);
}

// The tissue factor kept while no element turns more than 0.05 rad (modified Newton steps,
// Tissue::assemble): the same statuses and, the forces being exact, the same answer to well within
// the battery's spread (measured: entry points ≤ 0.01 mm apart).
TEST(BiopsyPlan, KeptTissueTangentGivesTheSamePlan) {
  const std::vector<std::string> base{"planning.bed_search=false", "planning.robustness.enabled=false"};
  const PlanRun exact = run_default(base);
  std::vector<std::string> o = base;
  o.push_back("patient.tangent_refresh_angle=0.05");
  const PlanRun kept = run_default(o);
  ASSERT_EQ(kept.report.targets.size(), exact.report.targets.size());
  double max_d = 0;
  for (size_t i = 0; i < exact.report.targets.size(); ++i) {
    const TargetReport &a = exact.report.targets[i], &b = kept.report.targets[i];
    SCOPED_TRACE(a.name);
    EXPECT_EQ(b.status, a.status) << b.cause;
    ASSERT_TRUE(a.needle.entry_P.has_value() && b.needle.entry_P.has_value());
    const double d = (*b.needle.entry_P - *a.needle.entry_P).norm();
    std::printf("  %s: entry points %.2e m apart; tissue factorizations over %d / %d frames: %d exact, %d kept\n",
                a.name.c_str(), d, a.alignment.frames, b.alignment.frames, a.alignment.tissue_factorizations,
                b.alignment.tissue_factorizations);
    EXPECT_LE(d, 1e-4);
    max_d = std::max(max_d, d);
    EXPECT_LT(b.alignment.tissue_factorizations, a.alignment.tissue_factorizations);
  }
  EXPECT_GT(max_d, 0.0);  // the option took effect: other steps, the same result
}

// A scene whose first target is out of reach at the nominal bed height: the elbow held at or
// above −0.32 rad and the wrist pitch within ±0.01 rad (tests/data/scenes/limited_elbow.yaml) stall
// T1's alignment 0.44 mm off the needle line at the force cap. The bed search brackets the smallest
// move with its outward scan and closes it to 1 mm: T1 is reached 5 mm lower, with force headroom
// and lesion margin; every evaluation is listed, with distinct objective values where the plans
// differ. (Measured: 0 mm hit_not_converged, +10 mm insertion_failed, −10 mm reached, −5 mm reached,
// −3.7 and −4.8 mm hit_not_converged.)
TEST(BiopsyPlan, BedSearchFindsTheSmallestMove) {
  const std::string scene = std::string(HYPLAN_TEST_DATA_DIR) + "/scenes/limited_elbow.yaml";
  const PlanRun p = run_scene(scene, {"planning.robustness.enabled=false"});
  const PlanSettings s = scene::plan_settings(scene::load_scene(scene));
  ASSERT_EQ(p.report.targets.size(), 1u);
  const TargetReport& t = p.report.targets[0];
  for (const BedEvaluation& e : t.bed_search)
    std::printf("  bed %+.4f m: %s, objective %.4e, alignment %.3e m, force headroom %.3f N, lesion margin %.4f m\n",
                e.bed_height, to_string(e.status), e.objective, e.alignment_error, e.force_margin, e.lesion_margin);
  ASSERT_GE(t.bed_search.size(), 3u);
  EXPECT_NE(t.bed_search.front().status, TargetStatus::reached);  // the nominal height
  EXPECT_EQ(t.bed_search.front().bed_height, 0.0);
  EXPECT_EQ(t.status, TargetStatus::reached) << t.cause;
  expect_reached_means_it(t, s);
  EXPECT_NE(t.bed_height, 0.0);
  EXPECT_GE(t.force_margin, s.min_force_margin);
  EXPECT_GE(t.lesion_margin, s.min_lesion_margin);
  // the smallest move, to the tolerance: a height tried at most 1 mm nearer the nominal one is
  // not reached with margin
  bool bracketed = false;
  for (const BedEvaluation& e : t.bed_search) {
    const bool nearer = std::abs(e.bed_height) < std::abs(t.bed_height) && e.bed_height * t.bed_height >= 0;
    if (nearer && e.objective > 0) bracketed = bracketed || std::abs(t.bed_height - e.bed_height) <= s.bed_tolerance + 1e-12;
    if (nearer) { EXPECT_GT(e.objective, 0.0) << e.bed_height; }
  }
  EXPECT_TRUE(bracketed);
  // the objective tells heights apart: every status short of reached scores above zero, and the
  // evaluations do not all share one value
  std::vector<double> objectives;
  for (const BedEvaluation& e : t.bed_search) {
    EXPECT_EQ(e.objective == 0.0, e.status == TargetStatus::reached && e.force_margin >= s.min_force_margin &&
                                      e.lesion_margin >= s.min_lesion_margin);
    objectives.push_back(e.objective);
  }
  std::sort(objectives.begin(), objectives.end());
  EXPECT_GE(std::unique(objectives.begin(), objectives.end()) - objectives.begin(), 3);
  EXPECT_LE(static_cast<int>(t.bed_search.size()), s.bed_search_evaluations + 1);
}

// A 15° guide (an earlier default) reaches the anterior targets only with the tip pulled back to
// the entry: such alignments stop as "withdrawn", the bed search runs (two evaluations here) and
// a target none of them reaches is reported unreachable with the cause, never "reached" from
// outside the rectum.
TEST(BiopsyPlan, WithdrawnProbeIsNeverReached) {
  const PlanRun a = run_default({"probe.needle_direction=[-0.25881904510252074, 0, 0.9659258262890683]",
                                 "planning.bed_search_evaluations=2", "planning.robustness.enabled=false"});
  const PlanReport& r = a.report;
  const PlanSettings s = scene::plan_settings(scene::load_scene(kPlanScene));
  ASSERT_EQ(r.targets.size(), 4u);
  int not_reached = 0;
  for (const TargetReport& t : r.targets) {
    std::printf("  15 deg guide: %s %s, withdrawal %.4f m, %zu bed evaluations\n", t.name.c_str(),
                to_string(t.status), t.alignment.max_withdrawal, t.bed_search.size());
    EXPECT_LE(t.max_contact_force_sum, r.force_limit + 1e-9) << t.name;
    expect_reached_means_it(t, s);
    if (t.status == TargetStatus::reached) {
      EXPECT_LE(t.alignment.max_withdrawal, s.max_withdrawal) << t.name;
      continue;
    }
    ++not_reached;
    EXPECT_FALSE(t.cause.empty()) << t.name;
    ASSERT_FALSE(t.bed_search.empty()) << t.name;
    EXPECT_LE(static_cast<int>(t.bed_search.size()), 3) << t.name;  // the nominal height + 2
    for (const BedEvaluation& e : t.bed_search) {
      if (e.status == TargetStatus::withdrawn) { EXPECT_GT(e.objective, 0.0); }
      EXPECT_GE(e.bed_height, -0.05 - 1e-12);
      EXPECT_LE(e.bed_height, 0.05 + 1e-12);
    }
  }
  EXPECT_GE(not_reached, 1);
  // what stopped them: a tip pulled back past planning.max_withdrawal, at some height tried
  int withdrawn = 0;
  for (const TargetReport& t : r.targets)
    for (const BedEvaluation& e : t.bed_search) withdrawn += e.status == TargetStatus::withdrawn ? 1 : 0;
  EXPECT_GE(withdrawn, 1);
  EXPECT_EQ(r.exit_code, 1);
}

// Statuses say what happened. No contact force allowed (force_max 0): a target the needle cannot
// reach without pushing is not "reached", whatever its needle does, and the exit code says so;
// an insertion stopped by its frame cap is a plan-level status every target shows.
TEST(BiopsyPlan, StatusesSayWhatHappened) {
  {
    const PlanRun p = run_default({"planning.force_max=0", "planning.bed_search=false",
                                   "planning.robustness.enabled=false"});
    const PlanSettings s = scene::plan_settings(scene::load_scene(kPlanScene, {"planning.force_max=0"}));
    for (const TargetReport& t : p.report.targets) {
      std::printf("  force_max 0: %s %s, alignment %s, miss %.3e m (%s)\n", t.name.c_str(), to_string(t.status),
                  to_string(t.alignment.status), t.needle.miss_distance, t.cause.c_str());
      expect_reached_means_it(t, s);
      EXPECT_LE(t.max_contact_force_sum, 1e-9) << t.name;
      if (t.needle.miss_distance > t.radius) {
        EXPECT_NE(t.status, TargetStatus::reached) << t.name;
      }
      if (t.status == TargetStatus::reached) continue;
      // not reached: the alignment came to rest short of the line (the wall holds the probe
      // where no force may move it) and the status and cause say so with the distance
      EXPECT_FALSE(t.cause.empty()) << t.name;
      EXPECT_TRUE(t.status == TargetStatus::hit_not_converged || t.status == TargetStatus::missed) << t.name;
      EXPECT_EQ(t.alignment.status, StepStatus::stalled) << t.name;
      EXPECT_GT(t.alignment_error, s.alignment_tolerance) << t.name;
    }
    // the nominal plan takes up to 2.8 N on some targets (measured: T1, T3 need force): without
    // it at least one of them is not reached, and the exit code says so
    EXPECT_LT(p.report.counts.at("reached"), 4);
    EXPECT_EQ(p.report.exit_code, 1);
  }
  {
    const PlanRun p = run_default({"planning.insertion_frame_cap=30", "planning.bed_search=false",
                                   "planning.robustness.enabled=false"});
    EXPECT_EQ(p.report.status, "insertion_failed");
    EXPECT_EQ(p.report.insertion.status, StepStatus::frame_cap);
    EXPECT_FALSE(p.report.cause.empty());
    for (const TargetReport& t : p.report.targets) EXPECT_EQ(t.status, TargetStatus::insertion_failed) << t.name;
    EXPECT_EQ(p.report.exit_code, 1);
    const auto j = nlohmann::json::parse(p.json);
    EXPECT_EQ(j["status"], "insertion_failed");
    EXPECT_EQ(j["totals"]["by_status"]["insertion_failed"], 4);
  }
}

// The paper's Fig. 9 design study: the 18 MPa and 0.08 MPa cylinders (the 0.08 MPa insertion
// used to end at its frame cap 1.2° off the axis; it converges now).
class BiopsyPlanModulus : public ::testing::TestWithParam<const char*> {};

TEST_P(BiopsyPlanModulus, ReachesEveryTargetWithinTheForceCap) {
  const PlanRun p = run_default({std::string("soft_part.material.young_modulus=") + GetParam(),
                                 "planning.robustness.enabled=false"});
  const PlanSettings s = scene::plan_settings(scene::load_scene(kPlanScene));
  const PlanReport& r = p.report;
  EXPECT_EQ(r.insertion.status, StepStatus::converged) << r.insertion.cause;
  ASSERT_EQ(r.targets.size(), 4u);
  for (const TargetReport& t : r.targets) {
    std::printf("  E %s: %s %s, alignment %.3e m, bed %+.4f m, force %.3f N\n", GetParam(), t.name.c_str(),
                to_string(t.status), t.alignment_error, t.bed_height, t.alignment.final_contact_force);
    EXPECT_EQ(t.status, TargetStatus::reached) << t.name << ": " << t.cause;
    expect_reached_means_it(t, s);
    EXPECT_LE(t.max_contact_force_sum, r.force_limit + 1e-9);
  }
}

INSTANTIATE_TEST_SUITE_P(PaperFig9, BiopsyPlanModulus, ::testing::Values("18e6", "0.08e6"));
