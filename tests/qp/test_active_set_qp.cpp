#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <random>

#include "hyplan/core/check.hpp"
#include "hyplan/qp/active_set_qp.hpp"
#include "hyplan/qp/qp_problem_io.hpp"
#include "test_util.hpp"

using namespace hyplan;
using namespace hyplan::qp;

using namespace hyplan::test;

namespace {

const std::string kQpDir = std::string(HYPLAN_TEST_DATA_DIR) + "/reference/qp/";

std::vector<std::string> problem_names() {
  std::ifstream in(kQpDir + "index.json");
  const nlohmann::json j = nlohmann::json::parse(in);
  std::vector<std::string> names;
  for (const auto& p : j["problems"]) names.push_back(p["name"].get<std::string>());
  return names;
}

double p_min_eig(const std::string& name) {
  std::ifstream in(kQpDir + name + ".json");
  const nlohmann::json j = nlohmann::json::parse(in);
  return j["P_min_eig"].get<double>();
}

double f_cvxopt(const std::string& name) {
  std::ifstream in(kQpDir + name + ".json");
  const nlohmann::json j = nlohmann::json::parse(in);
  return j["f_cvxopt"].get<double>();
}

// Is (x, y) a KKT point of p (convex QP: then optimal)? tolerances absolute, scaled by data.
void expect_kkt(const QpProblem& p, const QpResult& r, double tol) {
  const double s = std::max({1.0, p.g.lpNorm<Eigen::Infinity>(), p.H.cwiseAbs().maxCoeff()});
  EXPECT_LE(r.kkt.stationarity, tol * s);
  EXPECT_LE(r.kkt.primal_feasibility, tol);
  EXPECT_LE(r.kkt.dual_feasibility, tol * s);
  EXPECT_LE(r.kkt.complementarity, tol * s);
}

QpProblem random_qp(std::mt19937& gen, int n, int m, int rank, bool with_eq) {
  std::normal_distribution<double> N(0.0, 1.0);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  QpProblem p;
  MatX B = MatX::NullaryExpr(rank, n, [&] { return N(gen); });
  p.H = B.transpose() * B;
  p.g = VecX::NullaryExpr(n, [&] { return N(gen); });
  p.A = MatX::NullaryExpr(m, n, [&] { return N(gen); });
  // bounds around a random point x0, so the problem is feasible
  const VecX x0 = VecX::NullaryExpr(n, [&] { return N(gen); });
  const VecX a0 = p.A * x0;
  p.lbA.resize(m);
  p.ubA.resize(m);
  for (int i = 0; i < m; ++i) {
    const double w = U(gen);
    p.lbA(i) = w < 0.3 ? -kInf : a0(i) - U(gen);
    p.ubA(i) = w > 0.7 ? kInf : a0(i) + U(gen);
    if (with_eq && i == 0) p.lbA(i) = p.ubA(i) = a0(i);
  }
  p.lb = VecX::Constant(n, -kInf);
  p.ub = VecX::Constant(n, kInf);
  for (int j = 0; j < n; ++j) {
    p.lb(j) = x0(j) - 1.0 - U(gen);
    p.ub(j) = x0(j) + 1.0 + U(gen);
  }
  return p;
}

// Brute force: every assignment {inactive, lower, upper} of the constraints, KKT system solved
// densely; the best feasible, dual-feasible candidate is the optimum (H ≻ 0: unique).
double brute_force(const QpProblem& p, VecX& x_best) {
  const int n = p.n(), m = p.m(), nc = m + n;
  double best = kInf;
  std::vector<int> side(nc, 0);
  MatX Afull(nc, n);
  Afull << p.A, MatX::Identity(n, n);
  VecX lo(nc), hi(nc);
  lo << p.lbA, p.lb;
  hi << p.ubA, p.ub;
  for (;;) {
    std::vector<int> act;
    bool ok = true;
    for (int i = 0; i < nc; ++i) {
      if (side[i] == 1 && !std::isfinite(lo(i))) ok = false;
      if (side[i] == 2 && !std::isfinite(hi(i))) ok = false;
      if (side[i]) act.push_back(i);
    }
    if (ok && static_cast<int>(act.size()) <= n) {
      const int q = static_cast<int>(act.size());
      MatX K = MatX::Zero(n + q, n + q);
      VecX rhs(n + q);
      K.topLeftCorner(n, n) = p.H;
      rhs.head(n) = -p.g;
      for (int a = 0; a < q; ++a) {
        K.block(0, n + a, n, 1) = Afull.row(act[a]).transpose();
        K.block(n + a, 0, 1, n) = Afull.row(act[a]);
        rhs(n + a) = side[act[a]] == 1 ? lo(act[a]) : hi(act[a]);
      }
      Eigen::FullPivLU<MatX> lu(K);
      if (lu.rank() == n + q) {
        const VecX sol = lu.solve(rhs);
        const VecX x = sol.head(n);
        const VecX Ax = Afull * x;
        bool feas = true;
        for (int i = 0; i < nc; ++i)
          feas = feas && Ax(i) >= lo(i) - 1e-9 && Ax(i) <= hi(i) + 1e-9;
        if (feas) {
          const double f = 0.5 * x.dot(p.H * x) + p.g.dot(x);
          if (f < best) best = f, x_best = x;
        }
      }
    }
    int i = 0;
    while (i < nc && side[i] == 2) side[i++] = 0;
    if (i == nc) break;
    ++side[i];
  }
  return best;
}

}  // namespace

// ---- Maros-Meszaros reference problems ------------------------------------------------------

class MarosMeszaros : public ::testing::TestWithParam<std::string> {};

TEST_P(MarosMeszaros, MatchesReferenceOptimum) {
  const std::string name = GetParam();
  const QpCase c = read_qp_case(kQpDir + name + ".json");
  ASSERT_TRUE(c.f_opt.has_value());
  const auto t0 = std::chrono::steady_clock::now();
  const QpResult r = solve_qp(c.problem);
  const double ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  const double f = r.objective + c.r;
  const double ferr = std::abs(f - *c.f_opt) / std::max(1.0, std::abs(*c.f_opt));
  const double viol = constraint_violation(c, r.x, false);
  const double viol_scaled = constraint_violation(c, r.x, true);
  double xerr = std::numeric_limits<double>::quiet_NaN(), xtol = xerr;
  const bool pd = c.positive_definite.value_or(false);
  if (pd && c.x_ref) {
    // f(x) − f* ≥ ½ λ_min ‖x − x*‖² bounds how far CVXOPT's point may be from the optimum
    const double gap = std::max(0.0, f_cvxopt(name) - f);
    xerr = (r.x - *c.x_ref).norm();
    // (5 % slack: our x is optimal only to rounding)
    xtol = 1.05 * std::sqrt(2.0 * gap / p_min_eig(name)) + 1e-6 * std::max(1.0, c.x_ref->norm());
  }
  std::printf("[ MM ] %-9s n=%3d m=%4d %-8s it=%4d outer=%3d |f-f_opt|/max(1,|f_opt|)=%.1e "
              "viol=%.1e (scaled %.1e) |x-x_cvx|=%.1e (allowed %.1e) stat=%.1e %.2f ms\n",
              name.c_str(), c.problem.n(), c.problem.m(), to_string(r.status), r.iterations,
              r.outer_iterations, ferr, viol, viol_scaled, xerr, xtol, r.kkt.stationarity, ms);
  EXPECT_EQ(r.status, QpStatus::optimal) << r.cause;
  EXPECT_LE(ferr, 1e-6);
  EXPECT_LE(viol_scaled, 1e-8);
  if (pd && c.x_ref) {
    EXPECT_LE(xerr, xtol);
  }
}

INSTANTIATE_TEST_SUITE_P(Reference, MarosMeszaros, ::testing::ValuesIn(problem_names()),
                         [](const auto& info) { return info.param; });

// ---- random problems -----------------------------------------------------------------------

TEST(ActiveSetQp, RandomStrictlyConvexMatchesBruteForce) {
  std::mt19937 gen(7);
  for (int trial = 0; trial < 60; ++trial) {
    const int n = 2 + trial % 3, m = 1 + trial % 4;
    const QpProblem p = random_qp(gen, n, m, n, trial % 5 == 0);
    VecX xb;
    const double fb = brute_force(p, xb);
    const QpResult r = solve_qp(p);
    ASSERT_EQ(r.status, QpStatus::optimal) << "trial " << trial << ": " << r.cause;
    EXPECT_NEAR(r.objective, fb, 1e-9 * std::max(1.0, std::abs(fb))) << "trial " << trial;
    EXPECT_LE((r.x - xb).lpNorm<Eigen::Infinity>(), 1e-7) << "trial " << trial;
    expect_kkt(p, r, 1e-9);
  }
}

TEST(ActiveSetQp, RandomSemidefiniteSatisfiesKkt) {
  std::mt19937 gen(11);
  for (int trial = 0; trial < 40; ++trial) {
    const int n = 5 + trial % 20, m = 3 + (trial * 7) % 30;
    const int rank = trial % 3 == 0 ? 0 : 1 + trial % n;  // rank 0: an LP
    const QpProblem p = random_qp(gen, n, m, rank, trial % 4 == 0);
    const QpResult r = solve_qp(p);
    ASSERT_EQ(r.status, QpStatus::optimal) << "trial " << trial << ": " << r.cause;
    EXPECT_TRUE(r.regularized || rank == n);
    expect_kkt(p, r, 1e-8);
  }
}

TEST(ActiveSetQp, LargerRandomProblem) {
  // n = 200 variables, m = 2000 rows: the size the solver is meant for (a few hundred/thousand)
  std::mt19937 gen(21);
  for (int rank : {200, 120}) {
    const QpProblem p = random_qp(gen, 200, 2000, rank, true);
    const auto t0 = std::chrono::steady_clock::now();
    const QpResult r = solve_qp(p);
    const double ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    std::printf("[ large ] n=200 m=2000 rank(H)=%d: %s, %d iterations, %d outer, %.1f ms\n", rank,
                to_string(r.status), r.iterations, r.outer_iterations, ms);
    ASSERT_EQ(r.status, QpStatus::optimal) << r.cause;
    expect_kkt(p, r, 1e-8);
  }
}

TEST(ActiveSetQp, DegenerateRedundantConstraints) {
  // duplicated and linearly dependent rows, all active at the optimum
  QpProblem p;
  p.H = MatX::Identity(3, 3);
  p.g = VecX::Constant(3, -1.0);
  p.A.resize(4, 3);
  p.A << 1, 1, 1, 1, 1, 1, 2, 2, 2, 1, 0, 0;
  p.lbA = VecX::Constant(4, -kInf);
  p.ubA.resize(4);
  p.ubA << 1, 1, 2, 1.0 / 3.0;
  p.lb = VecX::Constant(3, -kInf);
  p.ub = VecX::Constant(3, kInf);
  const QpResult r = solve_qp(p);
  ASSERT_EQ(r.status, QpStatus::optimal);
  EXPECT_NEAR(r.x.sum(), 1.0, 1e-12);
  EXPECT_NEAR(r.x(0), 1.0 / 3.0, 1e-12);
  expect_kkt(p, r, 1e-10);
  // same with an equality duplicated
  p.lbA = p.ubA;
  const QpResult r2 = solve_qp(p);
  ASSERT_EQ(r2.status, QpStatus::optimal);
  expect_kkt(p, r2, 1e-10);
}

TEST(ActiveSetQp, HighlyDegenerateVertex) {
  // 60 constraints, all tight at the same point x* in R^5, the unconstrained minimum beyond all
  // of them: far more active constraints than variables (primal degeneracy), ties in every ratio
  std::mt19937 gen(17);
  std::normal_distribution<double> N(0.0, 1.0);
  for (int trial = 0; trial < 10; ++trial) {
    const int n = 5, m = 60;
    QpProblem p;
    p.H = MatX::Identity(n, n);
    const VecX xs = VecX::NullaryExpr(n, [&] { return N(gen); });
    const VecX v = VecX::NullaryExpr(n, [&] { return N(gen); }).normalized();
    p.g = -(xs + 3.0 * v);  // unconstrained minimum xs + 3v
    p.A.resize(m, n);
    for (int i = 0; i < m; ++i)
      p.A.row(i) = (v + 0.4 * VecX::NullaryExpr(n, [&] { return N(gen); })).transpose();
    if (trial % 2) p.A.row(1) = 2.0 * p.A.row(0);  // also an exactly dependent pair
    p.lbA = VecX::Constant(m, -kInf);
    p.ubA = p.A * xs;
    p.lb = VecX::Constant(n, -kInf);
    p.ub = VecX::Constant(n, kInf);
    const QpResult r = solve_qp(p);
    ASSERT_EQ(r.status, QpStatus::optimal) << "trial " << trial << ": " << r.cause;
    expect_kkt(p, r, 1e-9);
  }
}

// ---- warm and hot starts -------------------------------------------------------------------

TEST(ActiveSetQp, WarmStartFromWorkingSetSameAnswerFewerIterations) {
  const QpCase c = read_qp_case(kQpDir + "QPCBLEND.json");
  const QpResult cold = solve_qp(c.problem);
  ASSERT_EQ(cold.status, QpStatus::optimal);
  QpWarmStart ws;
  ws.working_set = cold.working_set;
  const QpResult warm = solve_qp(c.problem, {}, ws);
  ASSERT_EQ(warm.status, QpStatus::optimal);
  EXPECT_LE((warm.x - cold.x).lpNorm<Eigen::Infinity>(), 1e-9);
  EXPECT_LT(warm.iterations, cold.iterations / 4);
  std::printf("[ warm ] QPCBLEND cold %d iterations, warm (working set) %d\n", cold.iterations,
              warm.iterations);
  // primal warm start: the active set is guessed from x
  QpWarmStart wx;
  wx.x = cold.x;
  const QpResult warm_x = solve_qp(c.problem, {}, wx);
  ASSERT_EQ(warm_x.status, QpStatus::optimal);
  EXPECT_LE((warm_x.x - cold.x).lpNorm<Eigen::Infinity>(), 1e-9);
  EXPECT_LT(warm_x.iterations, cold.iterations);
}

TEST(ActiveSetQp, HotStartSequenceSameAnswerFewerIterations) {
  for (const char* name : {"DUAL1", "QPCBLEND", "CVXQP1_S", "QSHARE2B"}) {
    const QpCase c = read_qp_case(kQpDir + std::string(name) + ".json");
    ActiveSetQp solver;
    const QpResult first = solver.solve(c.problem);
    ASSERT_EQ(first.status, QpStatus::optimal) << name;
    std::mt19937 gen(3);
    std::normal_distribution<double> N(0.0, 1.0);
    int hot_total = 0, cold_total = 0;
    for (int step = 0; step < 5; ++step) {
      QpProblem p = c.problem;
      // a related QP: g perturbed by 1e-3 relative
      const double gs = std::max(1e-3, p.g.lpNorm<Eigen::Infinity>());
      for (int j = 0; j < p.n(); ++j) p.g(j) += 1e-3 * gs * N(gen);
      const QpResult hot = solver.hot_start(p.g, p.lbA, p.ubA, p.lb, p.ub);
      const QpResult cold = solve_qp(p);
      ASSERT_EQ(hot.status, QpStatus::optimal) << name << " " << hot.cause;
      ASSERT_EQ(cold.status, QpStatus::optimal) << name;
      EXPECT_NEAR(hot.objective, cold.objective, 1e-8 * std::max(1.0, std::abs(cold.objective)))
          << name;
      if (!cold.regularized) {
        EXPECT_LE((hot.x - cold.x).lpNorm<Eigen::Infinity>(), 1e-7) << name;
      }
      hot_total += hot.iterations;
      cold_total += cold.iterations;
    }
    std::printf("[ hot ] %s: 5 related QPs, hot-start iterations %d vs cold %d\n", name,
                hot_total, cold_total);
    EXPECT_LT(hot_total, cold_total) << name;
  }
}

// ---- infeasible and unbounded -----------------------------------------------------------------

TEST(ActiveSetQp, InfeasibleReported) {
  QpProblem p;
  p.H = MatX::Identity(2, 2);
  p.g = VecX::Zero(2);
  p.A.resize(1, 2);
  p.A << 1, 1;
  p.lbA = VecX::Constant(1, 3.0);
  p.ubA = VecX::Constant(1, kInf);
  p.lb = VecX::Zero(2);
  p.ub = VecX::Ones(2);
  EXPECT_EQ(solve_qp(p).status, QpStatus::infeasible);
  // inconsistent equalities, semidefinite H
  p.H.setZero();
  p.A.resize(2, 2);
  p.A << 1, 1, 2, 2;
  p.lbA = VecX::Constant(2, 1.0);
  p.ubA = VecX::Constant(2, 1.0);
  p.lb = VecX::Constant(2, -kInf);
  p.ub = VecX::Constant(2, kInf);
  EXPECT_EQ(solve_qp(p).status, QpStatus::infeasible);
}

TEST(ActiveSetQp, UnboundedReported) {
  // min ½x₀² − x₁ with x₁ ≥ 0 only
  QpProblem p;
  p.H = MatX::Zero(2, 2);
  p.H(0, 0) = 1;
  p.g = VecX(2);
  p.g << 0, -1;
  p.A.resize(1, 2);
  p.A << 1, -1;
  p.lbA = VecX::Constant(1, -kInf);
  p.ubA = VecX::Constant(1, 5.0);  // x₀ − x₁ ≤ 5 does not stop x₁ → ∞
  p.lb = VecX(2);
  p.lb << -kInf, 0;
  p.ub = VecX::Constant(2, kInf);
  const QpResult r = solve_qp(p);
  EXPECT_EQ(r.status, QpStatus::unbounded) << r.cause;
  // an LP unbounded below
  p.H.setZero();
  p.g << 1, -2;
  p.lb << 0, 0;
  p.A << 1, -1;
  p.ubA(0) = kInf;
  p.lbA(0) = -kInf;
  EXPECT_EQ(solve_qp(p).status, QpStatus::unbounded);
}

// ---- bad input -------------------------------------------------------------------------------

TEST(ActiveSetQp, BadInputThrows) {
  QpProblem p;
  p.H = MatX::Identity(2, 2);
  p.g = VecX::Zero(2);
  p.A = MatX::Ones(1, 2);
  p.lbA = VecX::Zero(1);
  p.ubA = VecX::Ones(1);
  p.lb = VecX::Constant(2, -1);
  p.ub = VecX::Constant(2, 1);
  EXPECT_NO_THROW(solve_qp(p));
  QpProblem bad = p;
  bad.g(1) = std::nan("");
  EXPECT_THROW(solve_qp(bad), InputError);
  bad = p;
  bad.lb(0) = 2;
  EXPECT_THROW(solve_qp(bad), InputError);
  bad = p;
  bad.lbA(0) = 2;
  EXPECT_THROW(solve_qp(bad), InputError);
  bad = p;
  bad.ub.resize(3);
  bad.ub.setOnes();
  EXPECT_THROW(solve_qp(bad), InputError);
  bad = p;
  bad.H(0, 1) = 1;  // not symmetric
  EXPECT_THROW(solve_qp(bad), InputError);
  bad = p;
  bad.H(0, 0) = -1;  // indefinite
  EXPECT_THROW(solve_qp(bad), InputError);
  ActiveSetQp fresh;
  EXPECT_THROW(fresh.hot_start(p.g, p.lbA, p.ubA, p.lb, p.ub), InputError);
}

TEST(QpProblemIo, ErrorsNameFileAndField) {
  const std::string path = std::string(::testing::TempDir()) + "/bad_qp.json";
  {
    std::ofstream out(path);
    out << R"({"n": 2, "m": 1, "P": {"rows": 2, "cols": 2, "nnz": 0, "i": [], "j": [], "v": []},
      "A": {"rows": 1, "cols": 2, "nnz": 1, "i": [0], "j": [0], "v": [1.0]},
      "q": [1.0], "l": [0.0], "u": [null], "r": 0.0})";
  }
  try {
    read_qp_case(path);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("bad_qp.json"), std::string::npos) << what;
    EXPECT_NE(what.find("\"q\""), std::string::npos) << what;
  }
  EXPECT_THROW(read_qp_case(path + ".missing"), InputError);
}

// ---- CLI -------------------------------------------------------------------------------------

namespace {
}  // namespace

TEST(VerifyQpCli, PrintsJsonAndExitCodes) {
  std::string out;
  ASSERT_EQ(run(std::string(HYPLAN_CLI) + " verify qp " + kQpDir + "HS21.json", out), 0);
  const nlohmann::json j = nlohmann::json::parse(out);
  EXPECT_EQ(j["status"], "optimal");
  EXPECT_NEAR(j["objective"].get<double>(), -99.96, 1e-9);
  EXPECT_EQ(j["x"].size(), 2u);
  for (const char* k : {"stationarity", "primal_feasibility", "dual_feasibility", "complementarity"})
    EXPECT_TRUE(j["kkt"].contains(k)) << k;
  EXPECT_TRUE(j.contains("iterations"));
  EXPECT_EQ(run(std::string(HYPLAN_CLI) + " verify qp /nonexistent.json 2>/dev/null", out), 2);
  // an infeasible case: JSON still printed, exit 3 (numerical failure)
  const std::string path = std::string(::testing::TempDir()) + "/infeasible_qp.json";
  {
    std::ofstream f(path);
    f << R"({"n": 2, "m": 3, "P": {"rows": 2, "cols": 2, "nnz": 2, "i": [0, 1], "j": [0, 1],
      "v": [1.0, 1.0]}, "A": {"rows": 3, "cols": 2, "nnz": 4, "i": [0, 0, 1, 2], "j": [0, 1, 0, 1],
      "v": [1.0, 1.0, 1.0, 1.0]}, "q": [0.0, 0.0], "l": [3.0, 0.0, 0.0], "u": [null, 1.0, 1.0],
      "r": 0.0})";
  }
  ASSERT_EQ(run(std::string(HYPLAN_CLI) + " verify qp " + path, out), 3);
  EXPECT_EQ(nlohmann::json::parse(out)["status"], "infeasible");
  // crossing single-variable rows (x0 >= 2, x0 <= 1): infeasible, not bad input
  {
    std::ofstream f(path);
    f << R"({"n": 1, "m": 2, "P": {"rows": 1, "cols": 1, "nnz": 1, "i": [0], "j": [0],
      "v": [1.0]}, "A": {"rows": 2, "cols": 1, "nnz": 2, "i": [0, 1], "j": [0, 0],
      "v": [1.0, 1.0]}, "q": [0.0], "l": [2.0, null], "u": [null, 1.0], "r": 0.0})";
  }
  ASSERT_EQ(run(std::string(HYPLAN_CLI) + " verify qp " + path, out), 3);
  EXPECT_EQ(nlohmann::json::parse(out)["status"], "infeasible");
  // a malformed case: exit 2
  {
    std::ofstream f(path);
    f << R"({"n": 2})";
  }
  EXPECT_EQ(run(std::string(HYPLAN_CLI) + " verify qp " + path + " 2>/dev/null", out), 2);
}

// A declared size beyond what the dense solver can hold is rejected before any allocation (it used
// to allocate the n×n Hessian first: 3.2 GB for n = 20 000).
TEST(QpCaseReader, OversizedProblemIsRejectedBeforeAllocating) {
  const auto path = scratch_dir("qp") / "huge.json";
  std::ofstream(path) << R"({"name": "huge", "n": 20000, "m": 0, "P": {"i": [], "j": [], "x": []},
    "q": [], "A": {"i": [], "j": [], "x": []}, "l": [], "u": [], "r": 0})";
  try {
    read_qp_case(path.string());
    ADD_FAILURE() << "accepted n = 20000";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("n <= 4000"), std::string::npos) << e.what();
  }
}

namespace {
bool same_bits(const VecX& a, const VecX& b) {
  return a.size() == b.size() && (a.size() == 0 || std::memcmp(a.data(), b.data(), sizeof(double) * a.size()) == 0);
}
void expect_same(const QpResult& a, const QpResult& b, const std::string& what) {
  EXPECT_EQ(a.status, b.status) << what;
  EXPECT_EQ(a.iterations, b.iterations) << what;
  EXPECT_EQ(a.outer_iterations, b.outer_iterations) << what;
  EXPECT_TRUE(same_bits(a.x, b.x)) << what;
  EXPECT_TRUE(same_bits(a.y_A, b.y_A)) << what;
  EXPECT_TRUE(same_bits(a.y_x, b.y_x)) << what;
  EXPECT_EQ(a.objective, b.objective) << what;
  EXPECT_EQ(a.working_set.rows, b.working_set.rows) << what;
  EXPECT_EQ(a.working_set.bounds, b.working_set.bounds) << what;
  EXPECT_EQ(a.regularized, b.regularized) << what;
  EXPECT_EQ(a.cause, b.cause) << what;
}
}  // namespace

// One solver and one result reused over problems of changing sizes, definite and semidefinite,
// feasible and not, cold, warm and hot: every answer is bit for bit the one of a fresh solver (the
// frame loop relies on this to reuse its buffers without changing the plan).
TEST(ActiveSetQp, ReusedSolverAndResultGiveTheFreshSolversAnswers) {
  std::mt19937 gen(21);
  std::normal_distribution<double> N(0.0, 1.0);
  ActiveSetQp reused;
  QpResult out;
  int infeasible = 0, semidefinite = 0;
  for (int trial = 0; trial < 120; ++trial) {
    const int n = 2 + trial % 17, m = trial % 13;
    const int rank = trial % 3 == 0 ? std::max(1, n - 2) : n;
    QpProblem p = random_qp(gen, n, m, rank, trial % 4 == 1);
    if (trial % 6 == 5 && m > 0) {  // an infeasible last row: lbA above what the bounds allow
      p.lbA(m - 1) = 1e6;
      p.ubA(m - 1) = kInf;
    }
    if (trial % 6 == 3 && m > 1) {  // infeasible only together: row m−1 = row 0 moved past it
      p.A.row(m - 1) = p.A.row(0);
      const double top = std::isfinite(p.ubA(0)) ? p.ubA(0) : p.lbA(0) + 1.0;
      p.ubA(0) = top;
      p.lbA(m - 1) = top + 1e-3;
      p.ubA(m - 1) = kInf;
    }
    // many active bounds (so that a solve adds more constraints than the refresh period)
    if (trial % 2) p.g *= 50.0;
    QpWarmStart warm;
    if (trial % 5 == 2) warm.x = VecX::NullaryExpr(n, [&] { return N(gen); });
    const std::string what = "trial " + std::to_string(trial);
    ActiveSetQp fresh;
    const QpResult ref = fresh.solve(p, warm);
    reused.solve(p, warm, out);
    expect_same(ref, out, what);
    infeasible += ref.status == QpStatus::infeasible;
    semidefinite += ref.regularized;
    // then a hot start with a new g and shifted bounds
    const VecX g2 = p.g + 0.1 * VecX::NullaryExpr(n, [&] { return N(gen); });
    const QpResult ref_hot = fresh.hot_start(g2, p.lbA, p.ubA, p.lb.array() - 0.1, p.ub);
    reused.hot_start(g2, p.lbA, p.ubA, p.lb.array() - 0.1, p.ub, out);
    expect_same(ref_hot, out, what + " (hot start)");
  }
  EXPECT_GT(infeasible, 3);
  EXPECT_GT(semidefinite, 3);
}

// An empty problem (no variables) is solved, not a crash.
TEST(ActiveSetQp, EmptyProblemIsOptimal) {
  QpProblem p;
  p.H.resize(0, 0);
  p.g.resize(0);
  p.A.resize(0, 0);
  p.lbA.resize(0);
  p.ubA.resize(0);
  p.lb.resize(0);
  p.ub.resize(0);
  const QpResult r = solve_qp(p);
  EXPECT_EQ(r.status, QpStatus::optimal);
  EXPECT_EQ(r.x.size(), 0);
}

// A failed solve (bad warm start) leaves the solver's last problem intact for a hot start.
TEST(ActiveSetQp, RejectedWarmStartKeepsTheLastSolve) {
  std::mt19937 gen(22);
  QpProblem p = random_qp(gen, 4, 3, 4, false);
  ActiveSetQp s;
  const QpResult first = s.solve(p);
  QpWarmStart bad;
  bad.x = VecX::Zero(7);  // wrong size
  QpProblem other = random_qp(gen, 6, 2, 6, false);
  EXPECT_THROW(s.solve(other, bad), InputError);
  const QpResult again = s.hot_start(p.g, p.lbA, p.ubA, p.lb, p.ub);  // still the 4-variable QP
  EXPECT_EQ(again.x.size(), 4);
  EXPECT_LE((again.x - first.x).lpNorm<Eigen::Infinity>(), 1e-12);
}
