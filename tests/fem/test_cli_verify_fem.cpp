// `hyplan verify fem` end to end: the JSON it prints for a CalculiX reference case.
#include <gtest/gtest.h>

#include <sys/wait.h>

#include <cstdio>
#include <nlohmann/json.hpp>
#include <string>

#include "test_fem_util.hpp"
#include "test_util.hpp"

using namespace hyplan;
using namespace hyplan::test;

namespace {
}  // namespace

TEST(CliVerifyFem, PrintsTheCalculixDisplacements) {
  const std::string path = data_path("reference/fem/cantilever_linear.json");
  std::string out;
  ASSERT_EQ(run(std::string(HYPLAN_CLI) + " verify fem " + path + " 2>/dev/null", out), 0);
  const auto j = nlohmann::json::parse(out);
  EXPECT_EQ(j["status"], "ok");
  EXPECT_EQ(j["model"], "linear");
  const MatX3 u = rows_to_matrix(j["displacements"]);
  const MatX3 ccx = rows_to_matrix(load_json(path)["displacements_ccx"]);
  ASSERT_EQ(u.rows(), ccx.rows());
  EXPECT_LE((u - ccx).cwiseAbs().maxCoeff(), 1e-6 * ccx.cwiseAbs().maxCoeff());
  // the nlgeom case through the co-rotational model
  const std::string nl = data_path("reference/fem/cantilever_nlgeom.json");
  ASSERT_EQ(run(std::string(HYPLAN_CLI) + " verify fem " + nl + " 2>/dev/null", out), 0);
  const auto k = nlohmann::json::parse(out);
  EXPECT_EQ(k["model"], "corotational-polar");
  const int tip = load_json(nl)["results_summary"]["tip_center_node"].get<int>();
  const double uz = k["displacements"][tip][2].get<double>();
  EXPECT_NEAR(uz, -3.017546e-2, 5e-3 * 3.017546e-2);  // CalculiX tip uz (reference README)
  // bad input: exit code 2
  EXPECT_EQ(run(std::string(HYPLAN_CLI) + " verify fem /nonexistent.json 2>/dev/null", out), 2);
}
