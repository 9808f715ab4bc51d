// Runs the hyplan binary (`hyplan verify fk`) on a reference configuration and checks its JSON.
#include <gtest/gtest.h>

#include <sys/wait.h>
#include <array>
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

namespace {

struct RunResult {
  int exit_code = -1;
  std::string out;
};

RunResult run(const std::string& args) {
  const std::string cmd = std::string(HYPLAN_CLI) + " verify fk " + args + " 2>/dev/null";
  RunResult r;
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return r;
  std::array<char, 4096> buf{};
  std::size_t k;
  while ((k = fread(buf.data(), 1, buf.size(), p)) > 0) r.out.append(buf.data(), k);
  const int st = pclose(p);
  r.exit_code = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  return r;
}

const std::string kUrdf = std::string(HYPLAN_TEST_DATA_DIR) + "/reference/urdf/so100.urdf";

}  // namespace

TEST(CliVerifyFk, MatchesKdlReferenceConfig) {
  std::ifstream in(std::string(HYPLAN_TEST_DATA_DIR) + "/reference/urdf/fk_so100.json");
  const nlohmann::json ref = nlohmann::json::parse(in);
  const nlohmann::json& c = ref["configs"][3];
  std::ostringstream q;
  q.precision(17);
  for (std::size_t i = 0; i < c["q"].size(); ++i) q << (i ? "," : "") << c["q"][i].get<double>();
  const RunResult r = run(kUrdf + " --base base --tip gripper --jacobian --joints=" + q.str());
  ASSERT_EQ(r.exit_code, 0) << r.out;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["joint_names"], ref["joint_names"]);
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(j["position"][i].get<double>(), c["position"][i].get<double>(), 1e-9);
    for (int k = 0; k < 3; ++k)
      EXPECT_NEAR(j["rotation"][i][k].get<double>(), c["rotation"][3 * i + k].get<double>(), 1e-9);
  }
  for (int i = 0; i < 4; ++i)
    EXPECT_NEAR(j["quaternion"][i].get<double>(), c["quaternion_wxyz"][i].get<double>(), 1e-9);
  EXPECT_GE(j["quaternion"][0].get<double>(), 0.0);
  ASSERT_EQ(j["jacobian"].size(), 6u);
  for (int i = 0; i < 6; ++i) {
    ASSERT_EQ(j["jacobian"][i].size(), 5u);
    for (int k = 0; k < 5; ++k)
      EXPECT_NEAR(j["jacobian"][i][k].get<double>(), c["jacobian"][i][k].get<double>(), 1e-9);
  }
}

TEST(CliVerifyFk, NoJacobianUnlessAsked) {
  const RunResult r = run(kUrdf + " --base base --tip gripper --joints 0,1,-1,0,0");
  ASSERT_EQ(r.exit_code, 0);
  EXPECT_FALSE(nlohmann::json::parse(r.out).contains("jacobian"));
}

TEST(CliVerifyFk, BadInputExitsWithTwo) {
  EXPECT_EQ(run(kUrdf + " --base base --tip gripper --joints 1,2").exit_code, 2);
  EXPECT_EQ(run(kUrdf + " --base base --tip gripper --joints 1,a,3,4,5").exit_code, 2);
  EXPECT_EQ(run(kUrdf + " --base base --tip nowhere").exit_code, 2);
  EXPECT_EQ(run("/no/such.urdf --base base --tip gripper").exit_code, 2);
  EXPECT_EQ(run(kUrdf + " --tip gripper").exit_code, 2);
}
