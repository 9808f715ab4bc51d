// The planning subcommands end to end: exit codes, outputs, sweep determinism across thread
// counts, the direct simulation, bad input, and an interrupted plan.
#include <gtest/gtest.h>

#include <sys/wait.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>
#include <vector>
#include "test_util.hpp"

namespace fs = std::filesystem;

using namespace hyplan::test;

namespace {
const std::string kCli = HYPLAN_CLI;
const std::string kScene = std::string(HYPLAN_SOURCE_DIR) + "/data/scenes/prostate_biopsy.yaml";
// quick settings: no bed search, short alignment
const std::string kQuick =
    " --set planning.bed_search=false --set planning.alignment_frame_cap=40 --set planning.insertion_frame_cap=120"
    " --set planning.robustness.enabled=false";

int run(const std::string& cmd) {
  const int rc = std::system((cmd + " > /dev/null 2>&1").c_str());
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}


fs::path tmpdir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("hyplan_cli_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  return d;
}
}  // namespace

TEST(CliPlan, WritesReportVtkAndGltfAndExitsWithTheStatus) {
  const fs::path out = tmpdir("plan");
  const int rc = run(kCli + " plan " + kScene + " --out " + out.string() + kQuick + " --vtk-every 20 --quiet");
  const auto j = nlohmann::json::parse(slurp(out / "report.json"));
  EXPECT_EQ(report_schema_violations(out / "report.json"), "");
  EXPECT_EQ(j["format"], 2);
  EXPECT_TRUE(j["complete"].get<bool>());
  int counted = 0, expected_rc = 0;
  for (const auto& [word, n] : j["totals"]["by_status"].items()) counted += n.get<int>();
  EXPECT_EQ(counted, 4);
  for (const auto& t : j["targets"]) {
    const std::string status = t["status"];
    const int code = status == "reached" ? 0 : status == "failed" ? 3 : status == "interrupted" ? 130 : 1;
    expected_rc = std::max(expected_rc, code);
  }
  EXPECT_EQ(rc, expected_rc);
  EXPECT_EQ(rc, j["exit_code"].get<int>());
  for (const auto& t : j["targets"]) {
    EXPECT_LE(t["max_contact_force_sum_N"].get<double>(), j["force_limit_N"].get<double>() + 1e-9);
    EXPECT_TRUE(fs::exists(out / ("final_" + t["name"].get<std::string>() + ".glb")));
  }
  EXPECT_TRUE(fs::exists(out / "vtk" / "insertion_cylinder.pvd"));
  EXPECT_TRUE(fs::exists(out / "vtk" / "insertion" / "grid_00000.vtu"));
  EXPECT_TRUE(fs::exists(out / "vtk" / "T1_probe.pvd"));
  fs::remove_all(out);
}

// The outcome does not depend on the processor: the default plan with the vectorized kernels
// this machine picks and with HYPLAN_KERNELS=portable (the code any x86-64 runs) gives the same
// statuses and final joints within 0.1° (measured: 1e-10°, the kernels' rounding).
TEST(CliPlan, PortableKernelsGiveTheSamePlan) {
  const fs::path a = tmpdir("kernels_native"), b = tmpdir("kernels_portable");
  const std::string args = " plan " + kScene + " --no-vtk --quiet --set planning.robustness.enabled=false";
  const int rc_a = run(kCli + args + " --out " + a.string());
  const int rc_b = run("HYPLAN_KERNELS=portable " + kCli + args + " --out " + b.string());
  EXPECT_EQ(rc_a, rc_b);
  EXPECT_EQ(report_schema_violations(a / "report.json"), "");
  // the switch is in force: with it the kernels choose from no AVX feature (hyplan bench prints
  // what they chose from); without it, whatever this processor has (/proc/cpuinfo)
  std::string printed;
  ASSERT_EQ(run("HYPLAN_KERNELS=portable " + kCli + " bench " + kScene + " --frames 2", printed), 0);
  const auto jp = nlohmann::json::parse(printed);
  EXPECT_FALSE(jp["cpu"]["avx2_fma"].get<bool>());
  EXPECT_FALSE(jp["cpu"]["avx512f"].get<bool>());
  ASSERT_EQ(run(kCli + " bench " + kScene + " --frames 2", printed), 0);
  const std::string cpuinfo = slurp("/proc/cpuinfo");
  const bool has_avx2 = cpuinfo.find(" avx2") != std::string::npos && cpuinfo.find(" fma") != std::string::npos;
  EXPECT_EQ(nlohmann::json::parse(printed)["cpu"]["avx2_fma"].get<bool>(), has_avx2);
  if (!has_avx2) std::printf("  (no AVX2 here: both runs use the portable kernels)\n");
  const auto ja = nlohmann::json::parse(slurp(a / "report.json"));
  const auto jb = nlohmann::json::parse(slurp(b / "report.json"));
  ASSERT_EQ(ja["targets"].size(), jb["targets"].size());
  for (size_t i = 0; i < ja["targets"].size(); ++i) {
    const auto &ta = ja["targets"][i], &tb = jb["targets"][i];
    EXPECT_EQ(ta["status"], tb["status"]) << ta["name"];
    ASSERT_EQ(ta["joint_angles_rad"].size(), tb["joint_angles_rad"].size());
    for (size_t q = 0; q < ta["joint_angles_rad"].size(); ++q)
      EXPECT_NEAR(ta["joint_angles_rad"][q].get<double>(), tb["joint_angles_rad"][q].get<double>(),
                  0.1 * M_PI / 180)
          << ta["name"] << " joint " << q;
  }
  fs::remove_all(a);
  fs::remove_all(b);
}

// A numerical failure still writes a report: a time step of 1e-6 s makes W ~ h^2 so small that
// the insertion's branch QP runs out of iterations (docs/validation.md, "numerical faults"): exit
// 3, the insertion failed with the solver's cause, every target failed with it, schema-valid.
TEST(CliPlan, NumericalFailureWritesAReport) {
  const fs::path out = tmpdir("numerical_failure");
  const int rc = run(kCli + " plan " + kScene + " --out " + out.string() +
                     " --no-vtk --quiet --no-certificate --set planning.bed_search=false --set time_step=1e-6");
  EXPECT_EQ(rc, 3);
  ASSERT_TRUE(fs::exists(out / "report.json"));
  EXPECT_EQ(report_schema_violations(out / "report.json"), "");
  const auto j = nlohmann::json::parse(slurp(out / "report.json"));
  EXPECT_EQ(j["exit_code"], 3);
  EXPECT_EQ(j["status"], "insertion_failed");
  EXPECT_EQ(j["insertion"]["status"], "failed");
  EXPECT_NE(j["insertion"]["cause"].get<std::string>().find("QPCC"), std::string::npos);
  for (const auto& t : j["targets"]) {
    EXPECT_EQ(t["status"], "failed") << t["name"];
    EXPECT_EQ(t["cause"], j["insertion"]["cause"]);
  }
  fs::remove_all(out);
}

// hyplan diff: a report agrees with itself; a joint moved by more than the tolerance, a changed
// status or a missing target is a difference (exit 1, the field named); a tolerance that covers
// the change agrees again; a file that is not a format 2 report is bad input (exit 2).
TEST(CliDiff, ComparesReportsWithinTolerances) {
  const fs::path out = tmpdir("diff");
  ASSERT_NE(run(kCli + " plan " + kScene + " --out " + out.string() + kQuick + " --no-vtk --quiet"), 2);
  const fs::path a = out / "report.json";
  EXPECT_EQ(report_schema_violations(a), "");
  std::string printed;
  EXPECT_EQ(hyplan::test::run(kCli + " diff " + a.string() + " " + a.string(), printed), 0) << printed;
  auto write = [&](const std::string& name, const nlohmann::json& j) {
    std::ofstream(out / name) << j.dump(2);
    return (out / name).string();
  };
  auto j = nlohmann::json::parse(slurp(a));
  j["targets"][0]["joint_angles_rad"][2] = j["targets"][0]["joint_angles_rad"][2].get<double>() + 0.01;
  const std::string moved = write("moved.json", j);
  EXPECT_EQ(hyplan::test::run(kCli + " diff " + a.string() + " " + moved, printed), 1);
  EXPECT_NE(printed.find("DIFF  " + j["targets"][0]["name"].get<std::string>() + " joint_angles_rad"),
            std::string::npos) << printed;
  EXPECT_EQ(run(kCli + " diff " + a.string() + " " + moved + " --tol joints=0.02"), 0);
  j = nlohmann::json::parse(slurp(a));
  j["targets"][1]["status"] = "missed";
  EXPECT_EQ(hyplan::test::run(kCli + " diff " + a.string() + " " + write("status.json", j), printed), 1);
  EXPECT_NE(printed.find("status: "), std::string::npos);
  j = nlohmann::json::parse(slurp(a));
  j["targets"].erase(j["targets"].begin() + 3);
  EXPECT_EQ(run(kCli + " diff " + a.string() + " " + write("missing.json", j)), 1);
  j["format"] = 1;
  EXPECT_EQ(run(kCli + " diff " + a.string() + " " + write("format1.json", j)), 2);
  EXPECT_EQ(run(kCli + " diff " + a.string() + " " + (out / "nothing.json").string()), 2);
  EXPECT_EQ(run(kCli + " diff " + a.string() + " " + a.string() + " --tol joints=-1"), 2);
  fs::remove_all(out);
}

// Reports of the other outcomes validate too: an insertion stopped by its frame cap (every
// target insertion_failed, the alignment still run), a bed search (tests/data/scenes/
// limited_elbow.yaml) with its certificate; and the validator is no rubber stamp: a report with
// an unknown status word, a missing field or a reached target whose needle misses is refused.
TEST(CliPlan, EveryReportValidatesAgainstTheSchema) {
  const fs::path out = tmpdir("schema");
  EXPECT_EQ(run(kCli + " plan " + kScene + " --out " + (out / "cap").string() + kQuick +
                " --no-vtk --quiet --set planning.insertion_frame_cap=30"),
            1);
  EXPECT_EQ(report_schema_violations(out / "cap" / "report.json"), "");
  const auto cap = nlohmann::json::parse(slurp(out / "cap" / "report.json"));
  EXPECT_EQ(cap["status"], "insertion_failed");
  const std::string limited = std::string(HYPLAN_TEST_DATA_DIR) + "/scenes/limited_elbow.yaml";
  EXPECT_EQ(run(kCli + " plan " + limited + " --out " + (out / "bed").string() + " --no-vtk --quiet"), 0);
  EXPECT_EQ(report_schema_violations(out / "bed" / "report.json"), "");
  auto j = nlohmann::json::parse(slurp(out / "bed" / "report.json"));
  EXPECT_FALSE(j["targets"][0]["bed_search"].empty());
  EXPECT_TRUE(j["targets"][0]["robustness"]["run"].get<bool>());
  auto refused = [&](nlohmann::json broken, const std::string& name) {
    std::ofstream(out / name) << broken.dump();
    return !report_schema_violations(out / name).empty();
  };
  auto k = j;
  k["targets"][0]["status"] = "almost";
  EXPECT_TRUE(refused(k, "word.json"));
  k = j;
  k["targets"][0].erase("margins");
  EXPECT_TRUE(refused(k, "missing.json"));
  k = j;
  k["targets"][0]["needle"]["hit"] = false;
  EXPECT_TRUE(refused(k, "lie.json"));
  fs::remove_all(out);
}

TEST(CliPlan, BadSceneIsExitCode2AndNamesTheField) {
  const fs::path out = tmpdir("bad");
  EXPECT_EQ(run(kCli + " plan " + kScene + " --out " + out.string() +
                " --set soft_part.material.young_modulus=-5"),
            2);
  EXPECT_FALSE(fs::exists(out / "report.json"));
  EXPECT_EQ(run(kCli + " plan /nonexistent/scene.yaml --out " + out.string()), 2);
  fs::remove_all(out);
}

TEST(CliSweep, SameSummaryWithOneAndTwoThreads) {
  const fs::path a = tmpdir("sweep1"), b = tmpdir("sweep2");
  const std::string set = " --set soft_part.material.young_modulus=18e6,0.08e6" + kQuick;
  const int rc1 = run(kCli + " sweep " + kScene + set + " --threads 1 --quiet --out " + a.string());
  const int rc2 = run(kCli + " sweep " + kScene + set + " --threads 2 --quiet --out " + b.string());
  EXPECT_EQ(rc1, rc2);
  const std::string s1 = slurp(a / "summary.json"), s2 = slurp(b / "summary.json");
  EXPECT_FALSE(s1.empty());
  EXPECT_EQ(s1, s2);
  const auto j = nlohmann::json::parse(s1);
  ASSERT_EQ(j["variants"].size(), 2u);
  // variant reports are identical too apart from timing
  for (int i = 0; i < 2; ++i) {
    EXPECT_EQ(report_schema_violations(a / ("variant_" + std::to_string(i)) / "report.json"), "");
    auto r1 = nlohmann::json::parse(slurp(a / ("variant_" + std::to_string(i)) / "report.json"));
    auto r2 = nlohmann::json::parse(slurp(b / ("variant_" + std::to_string(i)) / "report.json"));
    r1.erase("timing");
    r2.erase("timing");
    EXPECT_EQ(r1, r2);
  }
  fs::remove_all(a);
  fs::remove_all(b);
}

TEST(CliSimulate, FollowsTheTrajectoryAndRejectsBadFiles) {
  const fs::path out = tmpdir("sim");
  fs::create_directories(out);
  // hold the start pose for 20 frames, then move the shoulder (the probe is still outside the body)
  std::ofstream csv(out / "joints.csv");
  csv << "t,q0,q1,q2,q3,q4\n";
  for (int f = 0; f < 60; ++f) csv << f * 0.01 << ",0," << (f < 20 ? 0.0 : 0.0005 * (f - 20)) << ",0,0,0\n";
  csv.close();
  const int rc = run(kCli + " simulate " + kScene + " --joints " + (out / "joints.csv").string() +
                     " --out " + out.string() + " --no-vtk");
  EXPECT_EQ(rc, 0);
  const auto j = nlohmann::json::parse(slurp(out / "simulation.json"));
  EXPECT_EQ(j["frames"].size(), 60u);
  EXPECT_EQ(j["status"], "ok");
  // the joints follow the prescribed trajectory (actuator equality rows)
  const auto& last = j["frames"].back()["joints_rad"];
  EXPECT_NEAR(last[1].get<double>(), 0.0005 * 39, 1e-9);
  EXPECT_NEAR(last[0].get<double>(), 0.0, 1e-9);
  // bad trajectories: wrong column count, non-numeric cell
  std::ofstream bad(out / "bad.csv");
  bad << "0,0,0\n";
  bad.close();
  EXPECT_EQ(run(kCli + " simulate " + kScene + " --joints " + (out / "bad.csv").string() + " --out " + out.string()), 2);
  std::ofstream bad2(out / "bad2.csv");
  bad2 << "0,0,x,0,0\n";
  bad2.close();
  EXPECT_EQ(run(kCli + " simulate " + kScene + " --joints " + (out / "bad2.csv").string() + " --out " + out.string()), 2);
  fs::remove_all(out);
}

namespace {
// Runs the CLI with `args` in a child, sends it SIGINT after 2.5 s and returns its wait status
// (-1, which is not WIFEXITED, if the fork failed).
int interrupted_cli(const std::vector<std::string>& args) {
  const pid_t pid = fork();
  if (pid < 0) return -1;
  if (pid == 0) {
    std::vector<char*> argv{const_cast<char*>(kCli.c_str())};
    for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    execv(kCli.c_str(), argv.data());
    _exit(127);
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(2500));
  kill(pid, SIGINT);
  int status = 0;
  waitpid(pid, &status, 0);
  return status;
}
}  // namespace

TEST(CliPlan, SigintWritesAnIncompleteReport) {
  const fs::path out = tmpdir("sigint");
  // a rest window no plan fills and a stall count no plan reaches keep every target running to
  // its frame cap, here 100000 frames (minutes at ~1 ms a frame): the signal after 2.5 s always
  // finds the plan running, whatever the frame time
  const int status = interrupted_cli({"plan", kScene, "--out", out.string(), "--no-vtk", "--quiet",
                                      "--set", "planning.rest_frames=100000000", "--set",
                                      "planning.stall_frames=100000000", "--set",
                                      "planning.alignment_frame_cap=100000", "--set",
                                      "planning.bed_search=false"});
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 130);
  const auto j = nlohmann::json::parse(slurp(out / "report.json"));  // complete JSON, not half-written
  EXPECT_EQ(report_schema_violations(out / "report.json"), "");
  EXPECT_FALSE(j["complete"].get<bool>());
  EXPECT_EQ(j["status"], "interrupted");
  EXPECT_EQ(j["exit_code"], 130);
  // every target is listed, those not planned as interrupted
  ASSERT_EQ(j["targets"].size(), 4u);
  EXPECT_EQ(j["targets"][3]["status"], "interrupted");
  EXPECT_FALSE(fs::exists(out / "report.json.tmp"));
  fs::remove_all(out);
}

// Ctrl-C during a sweep: exit 130, summary.json complete JSON (written atomically) saying which
// variants finished, no temporary file left.
TEST(CliSweep, SigintWritesAnIncompleteSummary) {
  const fs::path out = tmpdir("sweep_sigint");
  const int status = interrupted_cli(
      {"sweep", kScene, "--out", out.string(), "--quiet", "--threads", "1", "--set",
       "soft_part.material.young_modulus=0.8e6,18e6", "--set", "planning.rest_frames=100000000",
       "--set", "planning.stall_frames=100000000", "--set", "planning.alignment_frame_cap=100000",
       "--set", "planning.bed_search=false"});
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 130);
  const auto j = nlohmann::json::parse(slurp(out / "summary.json"));
  EXPECT_FALSE(j["complete"].get<bool>());
  ASSERT_EQ(j["variants"].size(), 2u);
  EXPECT_FALSE(j["variants"][0]["complete"].get<bool>());  // the first was running at the signal
  EXPECT_FALSE(fs::exists(out / "summary.json.tmp"));
  fs::remove_all(out);
}

// hyplan bench: the JSON it prints counts the frames it ran (--frames 12 stops inside the
// insertion, --frames 80 in the first target's alignment, which runs on the insertion's copied
// analyses), gives non-negative split parts and names the factor kernels of a factorized
// workspace; a bad scene is exit code 2. (Its figures are speeds: not asserted.)
TEST(CliBench, PrintsTheFramesItRanAndRejectsBadScenes) {
  const fs::path out = tmpdir("bench");
  fs::create_directories(out);
  std::string printed;
  ASSERT_EQ(hyplan::test::run(kCli + " bench " + kScene + " --frames 12", printed), 0);
  const auto j = nlohmann::json::parse(printed);
  EXPECT_EQ(j["frames"], 12);
  const double median = j["median_frame_ms"], p90 = j["p90_frame_ms"];
  EXPECT_GT(median, 0.0);
  EXPECT_GE(p90, median);
  double parts = 0;
  for (const auto& [k, v] : j["split_median_ms"].items()) {
    EXPECT_GE(v.get<double>(), 0.0) << k;
    parts += v.get<double>();
  }
  EXPECT_GT(parts, 0.0);
  // the factorization's two sides: the arm factorizes every frame; a frame that kept the tissue's
  // factor (all of the untouched insertion's) adds no tissue time
  EXPECT_GT(j["split_median_ms"]["factorization_arm"].get<double>(), 0.0);
  ASSERT_TRUE(j["split_median_ms"]["factorization_tissue"].is_number());
  if (j["tissue_factorizations"].get<long>() == 0) {
    EXPECT_EQ(j["split_median_ms"]["factorization_tissue"].get<double>(), 0.0);
  }
  EXPECT_EQ(j["tissue_factorizations"].get<long>() + j["tissue_assemblies_skipped"].get<long>(),
            j["frames_tried"].get<long>())
      << "each frame tried assembles the tissue once: factorized or returned at once";
  EXPECT_EQ(j["frames_tried"].get<long>(), 12);  // (the insertion rejects no frame)
  for (const char* side : {"arm", "tissue"}) {
    EXPECT_GT(j["factors"][side]["nnz_L"].get<double>(), 0.0) << side;
    EXPECT_NE(j["factors"][side]["kernel"].get<std::string>().find("supernodal"), std::string::npos) << side;
    EXPECT_FALSE(j["factors"][side]["ordering"].get<std::string>().empty()) << side;
  }
  // the processor features the kernels chose from; the AVX-512 tiles in the factor kernel's name
  // exactly when 512-bit FMAs pay (and only with AVX-512F)
  ASSERT_TRUE(j["cpu"]["avx2_fma"].is_boolean() && j["cpu"]["avx512f"].is_boolean() && j["cpu"]["wide_fma_pays"].is_boolean());
  const bool wide = j["cpu"]["wide_fma_pays"];
  EXPECT_TRUE(!wide || j["cpu"]["avx512f"].get<bool>());
  EXPECT_EQ(j["factors"]["tissue"]["kernel"].get<std::string>().find("avx512f") != std::string::npos,
            wide && j["cpu"]["avx2_fma"].get<bool>());
  // into the first alignment (the insertion takes 72 frames): the factors are the target's; the
  // alignment's step control may try more frames than it keeps
  ASSERT_EQ(hyplan::test::run(kCli + " bench " + kScene + " --frames 80", printed), 0);
  const auto j80 = nlohmann::json::parse(printed);
  EXPECT_EQ(j80["frames"], 80);
  EXPECT_EQ(j80["tissue_factorizations"].get<long>() + j80["tissue_assemblies_skipped"].get<long>(),
            j80["frames_tried"].get<long>());
  EXPECT_GE(j80["frames_tried"].get<long>(), 80);
  for (const char* side : {"arm", "tissue"}) EXPECT_GT(j80["factors"][side]["nnz_L"].get<double>(), 0.0) << side;
  EXPECT_EQ(run(kCli + " bench " + kScene + " --set patient.grid_nodes=[1,2,3]"), 2);
  EXPECT_EQ(run(kCli + " bench " + (out / "missing.yaml").string()), 2);
  fs::remove_all(out);
}
