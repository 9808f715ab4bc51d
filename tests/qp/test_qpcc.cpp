#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <random>

#include "hyplan/constraint/gauss_seidel.hpp"
#include "hyplan/core/check.hpp"
#include "hyplan/qp/qpcc.hpp"

using namespace hyplan;
using namespace hyplan::qp;

namespace {


// W = H A⁻¹ Hᵀ with a random sparse H (rows: contacts, actuators, effectors) and an SPD A, as
// the compliance of DESIGN §2b; λ columns are the actuator and contact rows.
QpccProblem random_qpcc(std::mt19937& gen, int k, int c, int e, double f_max, double f_min,
                        double act_range = 0.5) {
  std::normal_distribution<double> N(0.0, 1.0);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  const int dofs = 3 * (k + c + e);
  const int rows = c + k + e;
  MatX H = MatX::Zero(rows, dofs);
  for (int i = 0; i < rows; ++i)
    for (int t = 0; t < 5; ++t) H(i, static_cast<int>(U(gen) * dofs) % dofs) += N(gen);
  MatX B = MatX::Zero(dofs, dofs);
  for (int i = 0; i < dofs; ++i) {
    B(i, i) = 1.0 + U(gen);
    if (i + 1 < dofs) B(i + 1, i) = 0.5 * N(gen);
  }
  const MatX A = B * B.transpose();
  const MatX W = H * A.llt().solve(H.transpose());  // rows/cols: contacts, actuators, effectors
  QpccProblem p;
  // λ = [λ_a, λ_c]: columns c..c+k-1 then 0..c-1 of W
  auto cols = [&](int r0, int nr) {
    MatX out(nr, k + c);
    out.leftCols(k) = W.block(r0, c, nr, k);
    out.rightCols(c) = W.block(r0, 0, nr, c);
    return out;
  };
  p.W_c = cols(0, c);
  p.W_a = cols(c, k);
  p.W_e = cols(c + k, e);
  p.delta0_c = VecX::NullaryExpr(c, [&] { return -0.3 + U(gen); });  // some penetrate
  p.delta0_a = VecX::Zero(k);
  p.delta0_e = VecX::NullaryExpr(e, [&] { return N(gen); });
  p.delta_a_lo = VecX::Constant(k, -act_range);
  p.delta_a_hi = VecX::Constant(k, act_range);
  p.F_max = f_max;
  p.F_min = f_min;
  p.epsilon = 1e-3;
  return p;
}

// the contact guess of DESIGN §2b: Gauss-Seidel on the contact rows with λ_a (= 0 here) held
VecX gauss_seidel_guess(const QpccProblem& p) {
  const int k = p.k(), c = p.c();
  const MatX Wcc = p.W_c.rightCols(c);
  const VecX d0 = p.delta0_c;  // + W_ca λ_a with λ_a = 0
  const std::vector<constraint::RowType> types(c, constraint::RowType::signorini);
  const constraint::GsResult r = constraint::solve_gauss_seidel(Wcc, d0, types);
  EXPECT_EQ(r.status, constraint::GsStatus::converged) << r.cause;
  (void)k;
  return r.lambda;
}

struct Enumerated {
  double best = kInf;
  int feasible_branches = 0;
};

Enumerated enumerate(const QpccProblem& p) {
  Enumerated out;
  const int c = p.c();
  std::vector<char> active(c);
  for (long mask = 0; mask < (1L << c); ++mask) {
    for (int j = 0; j < c; ++j) active[j] = (mask >> j) & 1;
    const QpccResult r = solve_qpcc_branch(p, active);
    if (!r.feasible) continue;
    ++out.feasible_branches;
    out.best = std::min(out.best, r.objective);
  }
  return out;
}

double scale_of(const QpccProblem& p, const VecX& lambda) {
  return std::max({1.0, p.delta0_c.lpNorm<Eigen::Infinity>(),
                   std::isfinite(p.F_max) ? p.F_max : 0.0, lambda.lpNorm<Eigen::Infinity>()});
}

}  // namespace

class QpccEnumeration : public ::testing::TestWithParam<double> {};

// actuator range ±0.5 (small steps, contact state changes little) and ±5 (large motions)
TEST_P(QpccEnumeration, PivotingVersusEnumerationOfEveryBranch) {
  const double act_range = GetParam();
  std::mt19937 gen(2024);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  int problems = 0, global = 0, feasible_found = 0, solvable = 0;
  int pivots = 0, branches = 0, converged = 0;
  // the same problems started from "no contact" (λ_c = 0), which makes the pivoting work more
  int global_cold = 0, pivots_cold = 0;
  for (int trial = 0; trial < 60; ++trial) {
    const int c = 1 + trial % 10, k = 2 + trial % 3;
    const double f_max = trial % 4 == 0 ? kInf : 0.5 + 3.0 * U(gen);
    const double f_min = trial % 7 == 3 ? 0.1 : 0.0;
    const QpccProblem p = random_qpcc(gen, k, c, 3, f_max, f_min, act_range);
    const Enumerated en = enumerate(p);
    const QpccResult r = solve_qpcc(p, gauss_seidel_guess(p));
    const QpccResult rc = solve_qpcc(p, VecX::Zero(c));
    ++problems;
    pivots_cold += rc.pivots;
    if (rc.feasible) {
      EXPECT_LE(rc.max_violation, 1e-8 * scale_of(p, rc.lambda)) << "trial " << trial;
    }
    pivots += r.pivots;
    branches += r.branches_solved;
    converged += r.stop == QpccStop::converged;
    // never a point that violates complementarity, the force cap or the actuator bounds
    if (r.feasible) {
      ++feasible_found;
      EXPECT_LE(r.max_violation, 1e-8 * scale_of(p, r.lambda)) << "trial " << trial;
      EXPECT_LE(qpcc_violation(p, r.lambda), 1e-8 * scale_of(p, r.lambda));
      double sum = r.lambda.tail(c).sum();
      if (std::isfinite(p.F_max)) {
        EXPECT_LE(sum, p.F_max * (1 + 1e-9) + 1e-12);
      }
      EXPECT_GE(r.objective, en.best - 1e-9 * std::max(1.0, std::abs(en.best)));
    } else {
      EXPECT_NE(r.stop, QpccStop::converged);
    }
    if (en.feasible_branches > 0) {
      ++solvable;
      const double tol = 1e-7 * p.delta0_e.squaredNorm() + 1e-6 * std::abs(en.best);
      if (r.feasible && r.objective <= en.best + tol) ++global;
      if (rc.feasible && rc.objective <= en.best + tol) ++global_cold;
    } else {
      EXPECT_FALSE(r.feasible) << "trial " << trial << ": enumeration found no feasible branch";
    }
  }
  std::printf("[ QPCC ] actuator range +-%g: %d random problems (1-10 contacts, 2-4 actuators, "
              "3 effector rows): %d have a feasible branch; pivoting returned a feasible point on %d, the global "
              "optimum (enumeration of all 2^c branches) on %d; %d stopped converged; "
              "mean %.1f pivots, %.1f branch QPs\n",
              act_range, problems, solvable, feasible_found, global, converged,
              static_cast<double>(pivots) / problems, static_cast<double>(branches) / problems);
  std::printf("[ QPCC ] same problems from lambda_c = 0 (all inactive): global optimum on %d of "
              "%d, mean %.1f pivots\n",
              global_cold, solvable, static_cast<double>(pivots_cold) / problems);
  EXPECT_GE(global, solvable * 7 / 10);
}

INSTANTIATE_TEST_SUITE_P(Random, QpccEnumeration, ::testing::Values(0.5, 5.0));

TEST(Qpcc, NoContactsReachableGoal) {
  // two actuators driving two effector rows directly: goal reachable within the bounds
  QpccProblem p;
  p.W_e = MatX::Identity(2, 2);
  p.W_a = 2.0 * MatX::Identity(2, 2);
  p.W_c.resize(0, 2);
  p.delta0_e = VecX(2);
  p.delta0_e << 0.1, -0.2;
  p.delta0_a = VecX::Zero(2);
  p.delta0_c.resize(0);
  p.delta_a_lo = VecX::Constant(2, -1.0);
  p.delta_a_hi = VecX::Constant(2, 1.0);
  p.epsilon = 0.0;
  const QpccResult r = solve_qpcc(p, VecX());
  ASSERT_TRUE(r.feasible);
  EXPECT_EQ(r.stop, QpccStop::converged);
  EXPECT_TRUE(r.goal_reached);
  EXPECT_LE(r.effector_error, 1e-9);
  // out of reach because of the actuator bound: best feasible point, goal not reached
  p.delta_a_hi(0) = 0.1;
  p.delta_a_lo(0) = -0.1;
  const QpccResult out = solve_qpcc(p, VecX());
  ASSERT_TRUE(out.feasible);
  EXPECT_FALSE(out.goal_reached);
  EXPECT_NEAR(out.delta_a(0), -0.1, 1e-9);
  EXPECT_NEAR(out.effector_error, 0.05, 1e-9);
}

TEST(Qpcc, ForceCapHoldsAndPivotsOpenContacts) {
  std::mt19937 gen(99);
  int feasible = 0, capped = 0, pivots = 0;
  for (int trial = 0; trial < 20; ++trial) {
    const double f_max = 0.3 + 0.1 * (trial % 5);
    QpccProblem p = random_qpcc(gen, 3, 6, 3, f_max, 0.0, 5.0);
    // start with every contact active: the pivoting must open those that pull
    const QpccResult r = solve_qpcc(p, VecX::Ones(6));
    pivots += r.pivots;
    if (!r.feasible) {
      EXPECT_NE(r.stop, QpccStop::converged);
      continue;
    }
    ++feasible;
    const double sum = r.lambda.tail(6).sum();
    EXPECT_LE(sum, f_max + 1e-9);
    capped += sum > f_max - 1e-9;
    EXPECT_LE(r.max_violation, 1e-8 * scale_of(p, r.lambda));
  }
  std::printf("[ QPCC ] all-active start: %d of 20 feasible, force cap binding on %d, %d pivots\n",
              feasible, capped, pivots);
  EXPECT_GE(feasible, 10);
  EXPECT_GE(pivots, 10);
}

TEST(Qpcc, WorkspaceWarmStartsTheNextFrame) {
  std::mt19937 gen(8);
  std::normal_distribution<double> N(0.0, 1.0);
  int warm_total = 0, cold_total = 0;
  for (int trial = 0; trial < 10; ++trial) {
    QpccProblem p = random_qpcc(gen, 4, 10, 3, 2.0, 0.0, 5.0);
    QpccWorkspace ws;
    const QpccResult f0 = solve_qpcc(p, gauss_seidel_guess(p), {}, ws);
    ASSERT_TRUE(f0.feasible);
    // the next frame: the same scene moved a little
    for (int s = 0; s < 3; ++s) {
      p.delta0_e += 1e-3 * VecX::NullaryExpr(3, [&] { return N(gen); });
      p.delta0_c += 1e-4 * VecX::NullaryExpr(10, [&] { return N(gen); });
      const VecX guess = gauss_seidel_guess(p);
      const QpccResult warm = solve_qpcc(p, guess, {}, ws);
      const QpccResult cold = solve_qpcc(p, guess);
      ASSERT_EQ(warm.feasible, cold.feasible);
      if (warm.active == cold.active) {
        EXPECT_NEAR(warm.objective, cold.objective, 1e-9 * std::max(1.0, cold.objective));
      }
      warm_total += warm.qp_iterations;
      cold_total += cold.qp_iterations;
    }
  }
  std::printf("[ QPCC ] next-frame warm start: %d QP iterations vs %d cold\n", warm_total,
              cold_total);
  EXPECT_LT(warm_total, cold_total);
}

TEST(Qpcc, BadInputThrows) {
  std::mt19937 gen(1);
  QpccProblem p = random_qpcc(gen, 2, 3, 3, 1.0, 0.0);
  EXPECT_THROW(solve_qpcc(p, VecX::Zero(2)), InputError);
  QpccProblem bad = p;
  bad.delta0_e.resize(2);
  EXPECT_THROW(solve_qpcc(bad, VecX::Zero(3)), InputError);
  bad = p;
  bad.F_min = 2.0;  // > F_max
  EXPECT_THROW(solve_qpcc(bad, VecX::Zero(3)), InputError);
  bad = p;
  bad.W_c(0, 0) = std::nan("");
  EXPECT_THROW(solve_qpcc(bad, VecX::Zero(3)), InputError);
}

// A workspace and a result reused frame after frame (carry_working_set = false, as the planner
// uses them), over problems of changing sizes and kinds: bit for bit the fresh solver's answers.
TEST(Qpcc, ReusedWorkspaceAndResultGiveTheFreshSolversAnswers) {
  std::mt19937 gen(31);
  QpccWorkspace ws;
  ws.carry_working_set = false;
  QpccResult out;
  int feasible = 0, pivoted = 0;
  for (int trial = 0; trial < 40; ++trial) {
    const int k = 1 + trial % 4, c = trial % 9, e = 3;
    const double fmax = trial % 3 == 0 ? 0.5 : 5.0;
    const QpccProblem p = random_qpcc(gen, k, c, e, fmax, trial % 5 == 4 ? 0.1 : 0.0);
    const VecX guess = c ? gauss_seidel_guess(p) : VecX();
    const QpccResult ref = solve_qpcc(p, guess);
    ws.solver.set_settings(QpccSettings{}.qp);
    solve_qpcc(p, guess, QpccSettings{}, ws, out);
    const std::string what = "trial " + std::to_string(trial);
    EXPECT_EQ(ref.stop, out.stop) << what;
    EXPECT_EQ(ref.feasible, out.feasible) << what;
    EXPECT_EQ(ref.active, out.active) << what;
    EXPECT_EQ(ref.pivots, out.pivots) << what;
    EXPECT_EQ(ref.branches_solved, out.branches_solved) << what;
    EXPECT_EQ(ref.qp_iterations, out.qp_iterations) << what;
    ASSERT_EQ(ref.lambda.size(), out.lambda.size()) << what;
    EXPECT_TRUE(ref.lambda.size() == 0 ||
                std::memcmp(ref.lambda.data(), out.lambda.data(), sizeof(double) * ref.lambda.size()) == 0)
        << what;
    EXPECT_EQ(ref.objective, out.objective) << what;
    EXPECT_EQ(ref.max_violation, out.max_violation) << what;
    EXPECT_EQ(ref.cause, out.cause) << what;
    feasible += ref.feasible;
    pivoted += ref.pivots > 0;
  }
  EXPECT_GT(feasible, 20);
  EXPECT_GT(pivoted, 5);
}

// No actuators and no contacts: the QPCC has no unknowns and returns the free motion's error.
TEST(Qpcc, NoUnknownsIsFeasible) {
  QpccProblem p;
  p.W_e = MatX::Zero(3, 0);
  p.W_a = MatX::Zero(0, 0);
  p.W_c = MatX::Zero(0, 0);
  p.delta0_e = Vec3(0.1, -0.2, 0.3);
  p.delta0_a.resize(0);
  p.delta0_c.resize(0);
  p.delta_a_lo.resize(0);
  p.delta_a_hi.resize(0);
  const QpccResult r = solve_qpcc(p, VecX());
  EXPECT_TRUE(r.feasible);
  EXPECT_EQ(r.lambda.size(), 0);
  EXPECT_NEAR(r.effector_error, p.delta0_e.norm(), 1e-15);
}
