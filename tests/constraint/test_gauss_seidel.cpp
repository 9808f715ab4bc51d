#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include "hyplan/constraint/gauss_seidel.hpp"
#include "hyplan/constraint/lcp_io.hpp"
#include "hyplan/core/check.hpp"
#include "test_util.hpp"

using namespace hyplan;
using namespace hyplan::constraint;

using namespace hyplan::test;

namespace {

const std::string kLcpDir = std::string(HYPLAN_TEST_DATA_DIR) + "/reference/lcp/";

struct Lcp {
  std::string name;
  MatX M;
  VecX q;
  bool solvable = false, symmetric_psd = false, p_matrix = false;
  VecX z;  // stored solution (empty if none)
};

Lcp load(const std::string& name) {
  const std::string path = kLcpDir + name + ".json";
  const LcpCase lcp = read_lcp_case(path);  // the reader of `hyplan verify lcp`
  std::ifstream in(path);
  const nlohmann::json j = nlohmann::json::parse(in);  // the reference's own metadata
  Lcp c;
  c.name = name;
  c.M = lcp.M;
  c.q = lcp.q;
  EXPECT_EQ(c.q.size(), j["n"].get<int>()) << name;
  c.solvable = j["solvable"].get<bool>();
  c.symmetric_psd = j["symmetric_psd"].get<bool>();
  c.p_matrix = j["P_matrix"].is_boolean() && j["P_matrix"].get<bool>();
  if (j["z"].is_array()) {
    c.z.resize(c.q.size());
    for (Eigen::Index i = 0; i < c.q.size(); ++i) c.z(i) = j["z"][i].get<double>();
  }
  return c;
}

std::vector<std::string> names() {
  std::ifstream in(kLcpDir + "index.json");
  const nlohmann::json j = nlohmann::json::parse(in);
  std::vector<std::string> out;
  for (const auto& p : j["problems"]) out.push_back(p["name"].get<std::string>());
  return out;
}

// The reference README's test, written out independently of mcp_residual.
bool readme_check(const MatX& M, const VecX& q, const VecX& z) {
  const VecX w = M * z + q;
  const double s = std::max(1.0, q.lpNorm<Eigen::Infinity>());
  const double zmax = std::max(1.0, z.maxCoeff());
  for (Eigen::Index i = 0; i < z.size(); ++i) {
    if (z(i) < -1e-9 * s || w(i) < -1e-9 * s) return false;
    if (std::abs(z(i) * w(i)) > 1e-9 * s * zmax) return false;
  }
  return true;
}

}  // namespace

class ReferenceLcp : public ::testing::TestWithParam<std::string> {};

TEST_P(ReferenceLcp, ConvergesOrReportsHonestly) {
  const Lcp c = load(GetParam());
  const std::vector<RowType> types(c.q.size(), RowType::signorini);
  const GsResult r = solve_gauss_seidel(c.M, c.q, types);
  const bool ok = readme_check(c.M, c.q, r.lambda);
  double zerr = std::nan("");
  if (c.p_matrix && c.z.size()) zerr = (r.lambda - c.z).lpNorm<Eigen::Infinity>();
  std::printf("[ LCP ] %-32s n=%2d psd=%d P=%d solvable=%d %-15s sweeps=%6d residual=%.1e "
              "readme_check=%d |z-z_ref|=%.1e %s\n",
              c.name.c_str(), static_cast<int>(c.q.size()), c.symmetric_psd, c.p_matrix,
              c.solvable, to_string(r.status), r.iterations, r.residual, ok, zerr,
              r.cause.c_str());
  // never claim convergence for a point that fails the README test
  if (r.status == GsStatus::converged) {
    EXPECT_TRUE(ok);
  }
  if (c.symmetric_psd) {
    EXPECT_EQ(r.status, GsStatus::converged) << r.cause;
    EXPECT_TRUE(ok);
  }
  if (c.p_matrix && c.z.size() && r.status == GsStatus::converged) {
    EXPECT_LE(zerr, 1e-7 * std::max(1.0, c.z.lpNorm<Eigen::Infinity>()));
  }
  if (!c.solvable) {
    EXPECT_NE(r.status, GsStatus::converged);
    EXPECT_EQ(r.status, GsStatus::infeasible) << r.cause;
  }
  if (r.status != GsStatus::converged) {
    EXPECT_FALSE(r.cause.empty());
  }
}

INSTANTIATE_TEST_SUITE_P(Siconos, ReferenceLcp, ::testing::ValuesIn(names()),
                         [](const auto& info) { return info.param; });

TEST(GaussSeidel, MixedEqualityAndSignoriniRowsSolveTheMcp) {
  // W = H A⁻¹ Hᵀ from random H and SPD A: 3 actuator (equality) rows, 8 contact rows
  std::mt19937 gen(5);
  std::normal_distribution<double> N(0.0, 1.0);
  for (int trial = 0; trial < 20; ++trial) {
    const int dofs = 30, ne = 3, nc = 8, n = ne + nc;
    MatX B = MatX::NullaryExpr(dofs, dofs, [&] { return N(gen); });
    const MatX A = B * B.transpose() + dofs * MatX::Identity(dofs, dofs);
    const MatX H = MatX::NullaryExpr(n, dofs, [&] { return N(gen); });
    const MatX W = H * A.llt().solve(H.transpose());
    const VecX d0 = VecX::NullaryExpr(n, [&] { return N(gen); });
    std::vector<RowType> types(n, RowType::signorini);
    for (int i = 0; i < ne; ++i) types[i] = RowType::equality;
    const GsResult r = solve_gauss_seidel(W, d0, types);
    ASSERT_EQ(r.status, GsStatus::converged) << r.cause;
    EXPECT_LE(r.residual, 1e-10);
    EXPECT_LE(r.delta.head(ne).lpNorm<Eigen::Infinity>(), 1e-9);
    EXPECT_GE(r.lambda.tail(nc).minCoeff(), 0.0);
    EXPECT_GE(r.delta.tail(nc).minCoeff(), -1e-9);
    // warm start from the solution: converges at once
    const GsResult w = solve_gauss_seidel(W, d0, types, {}, r.lambda);
    EXPECT_EQ(w.status, GsStatus::converged);
    EXPECT_LE(w.iterations, 1);
  }
}

TEST(GaussSeidel, SweepCapIsNotConvergence) {
  const Lcp c = load("lcp_mmc");
  const std::vector<RowType> types(c.q.size(), RowType::signorini);
  GsSettings st;
  st.max_iterations = 3;
  const GsResult r = solve_gauss_seidel(c.M, c.q, types, st);
  EXPECT_EQ(r.status, GsStatus::max_iterations);
  EXPECT_GT(r.residual, st.tolerance);
}

TEST(GaussSeidel, ZeroDiagonalIsNotConverged) {
  MatX W(2, 2);
  W << 0, 1, 1, 1;
  VecX d0(2);
  d0 << -1, 1;
  const std::vector<RowType> types(2, RowType::signorini);
  const GsResult r = solve_gauss_seidel(W, d0, types);
  EXPECT_EQ(r.status, GsStatus::zero_diagonal);
  EXPECT_NE(r.cause.find("W(0,0)"), std::string::npos) << r.cause;
}

TEST(GaussSeidel, DivergenceReported) {
  // indefinite symmetric equality system: Gauss-Seidel oscillates and grows
  MatX W(2, 2);
  W << 1, 3, 3, 1;
  VecX d0(2);
  d0 << 1, 1;
  const std::vector<RowType> types(2, RowType::equality);
  GsSettings st;
  st.divergence_limit = 1e6;
  const GsResult r = solve_gauss_seidel(W, d0, types, st);
  EXPECT_EQ(r.status, GsStatus::diverged) << r.cause;
}

TEST(GaussSeidel, BadInputThrows) {
  MatX W = MatX::Identity(2, 2);
  VecX d0 = VecX::Zero(2);
  EXPECT_THROW(solve_gauss_seidel(W, VecX::Zero(3), std::vector<RowType>(3)), InputError);
  EXPECT_THROW(solve_gauss_seidel(W, d0, std::vector<RowType>(1)), InputError);
  W(0, 1) = std::nan("");
  EXPECT_THROW(solve_gauss_seidel(W, d0, std::vector<RowType>(2)), InputError);
}

namespace {
}  // namespace

TEST(VerifyLcpCli, PrintsJsonAndExitCodes) {
  std::string out;
  ASSERT_EQ(run(std::string(HYPLAN_CLI) + " verify lcp " + kLcpDir + "lcp_mmc.json", out), 0);
  nlohmann::json j = nlohmann::json::parse(out);
  EXPECT_EQ(j["status"], "converged");
  EXPECT_EQ(j["z"].size(), 26u);
  EXPECT_EQ(j["w"].size(), 26u);
  EXPECT_LE(j["residual"].get<double>(), 1e-10);
  EXPECT_TRUE(j.contains("iterations"));
  EXPECT_EQ(run(std::string(HYPLAN_CLI) + " verify lcp " + kLcpDir +
                    "lcp_Pang_isolated_sol_perturbed.json",
                out),
            3);
  j = nlohmann::json::parse(out);
  EXPECT_EQ(j["status"], "infeasible");
  EXPECT_EQ(run(std::string(HYPLAN_CLI) + " verify lcp " + kLcpDir + "index.json 2>/dev/null",
                out),
            2);
}

// The LCP reader rejects every malformed case with an InputError naming the field; the message
// is checked for the field so a wrong diagnosis fails too.
TEST(LcpReader, MalformedCasesNameTheField) {
  struct Bad {
    const char* text;
    const char* field;
  };
  const Bad bad[] = {
      {"", "not valid JSON"},
      {"[1, 2]", "\"q\""},
      {R"({"q": [1]})", "\"M\""},
      {R"({"q": [], "M": []})", "at least one"},
      {R"({"q": [1, 2], "M": [[1, 0]]})", "expected 2 rows"},
      {R"({"q": [1, "a"], "M": [[1, 0], [0, 1]]})", "q[1]"},
      {R"({"q": [1, 2], "M": [[1, 0], [0]]})", "M[1]"},
      {R"({"q": [1, 2], "M": [[1, 0], [0, null]]})", "M[1][1]"},
      {R"({"q": [1e999], "M": [[1]]})", "not valid JSON"},  // beyond double: nlohmann out_of_range
  };
  for (const Bad& b : bad) {
    try {
      parse_lcp_case(b.text, "case.json");
      ADD_FAILURE() << "accepted: " << b.text;
    } catch (const InputError& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find("case.json"), std::string::npos) << what;
      EXPECT_NE(what.find(b.field), std::string::npos) << b.text << " -> " << what;
    }
  }
}

// n = 20 000 declared by q with empty rows of M: rejected before any n×n matrix (3.2 GB) exists.
// The parse runs in a child limited to 1 GiB of address space, so allocating the matrix first
// (what the reader did before) ends in std::bad_alloc there instead of an InputError.
TEST(LcpReader, DeclaredSizeDoesNotAllocateBeforeTheRowsAreChecked) {
#if defined(__SANITIZE_ADDRESS__)
  GTEST_SKIP() << "ASan reserves terabytes of shadow memory: no address-space limit under it";
#else
  const int n = 20000;
  std::string text = "{\"q\": [";
  for (int i = 0; i < n; ++i) text += i ? ",0" : "0";
  text += "], \"M\": [";
  for (int i = 0; i < n; ++i) text += i ? ",[]" : "[]";
  text += "]}";
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    const rlimit lim{1ul << 30, 1ul << 30};
    setrlimit(RLIMIT_AS, &lim);
    int code = 3;
    try {
      parse_lcp_case(text, "big.json");
      code = 0;
    } catch (const InputError&) {
      code = 1;
    } catch (const std::bad_alloc&) {
      code = 2;
    } catch (...) {
    }
    _exit(code);
  }
  int status = 0;
  waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 1) << "0: accepted, 2: bad_alloc (allocated first), 3: other";
#endif
}

TEST(LcpReader, ReadsTheSameAsTheReferenceText) {
  const LcpCase c = parse_lcp_case(R"({"q": [-1, 2.5], "M": [[2, 1], [1, 3]]})", "x.json");
  ASSERT_EQ(c.q.size(), 2);
  EXPECT_EQ(c.q(0), -1.0);
  EXPECT_EQ(c.q(1), 2.5);
  EXPECT_EQ(c.M(0, 1), 1.0);
  EXPECT_EQ(c.M(1, 1), 3.0);
}

// The in-place form with one result reused over problems of changing sizes gives the value form's
// answers bit for bit (the frame loop reuses one result).
TEST(GaussSeidel, ReusedResultGivesTheSameAnswers) {
  std::mt19937 gen(6);
  std::normal_distribution<double> N(0.0, 1.0);
  GsResult reused;
  for (int trial = 0; trial < 20; ++trial) {
    const int dofs = 20, n = 2 + trial % 9;
    MatX B = MatX::NullaryExpr(dofs, dofs, [&] { return N(gen); });
    const MatX A = B * B.transpose() + dofs * MatX::Identity(dofs, dofs);
    const MatX H = MatX::NullaryExpr(n, dofs, [&] { return N(gen); });
    const MatX W = H * A.llt().solve(H.transpose());
    const VecX d0 = VecX::NullaryExpr(n, [&] { return N(gen); });
    const std::vector<RowType> types(n, RowType::signorini);
    GsSettings st;
    st.max_iterations = trial % 4 == 3 ? 2 : 100000;  // some end at the sweep cap
    const VecX warm = trial % 2 ? VecX(VecX::Constant(n, 0.1)) : VecX();
    const GsResult ref = solve_gauss_seidel(W, d0, types, st, warm);
    solve_gauss_seidel(W, d0, types, st, warm, reused);
    EXPECT_EQ(ref.status, reused.status) << trial;
    EXPECT_EQ(ref.iterations, reused.iterations) << trial;
    EXPECT_EQ(ref.residual, reused.residual) << trial;
    EXPECT_EQ(ref.cause, reused.cause) << trial;
    ASSERT_EQ(ref.lambda.size(), reused.lambda.size());
    for (int i = 0; i < n; ++i) EXPECT_EQ(ref.lambda(i), reused.lambda(i)) << trial;
  }
}
