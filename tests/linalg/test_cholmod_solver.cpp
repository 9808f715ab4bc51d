#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <random>

#include "hyplan/linalg/cholmod_solver.hpp"

using namespace hyplan;

namespace {
// A random sparse SPD matrix: a 3D 7-point Laplacian plus a random diagonal shift.
SpMat laplacian3d(int n, double shift, std::mt19937& g) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  auto id = [n](int i, int j, int k) { return i + n * (j + n * k); };
  std::vector<Triplet> t;
  for (int k = 0; k < n; ++k)
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i) {
        const int r = id(i, j, k);
        t.emplace_back(r, r, 6.0 + shift + u(g));
        if (i + 1 < n) t.emplace_back(r, id(i + 1, j, k), -1.0), t.emplace_back(id(i + 1, j, k), r, -1.0);
        if (j + 1 < n) t.emplace_back(r, id(i, j + 1, k), -1.0), t.emplace_back(id(i, j + 1, k), r, -1.0);
        if (k + 1 < n) t.emplace_back(r, id(i, j, k + 1), -1.0), t.emplace_back(id(i, j, k + 1), r, -1.0);
      }
  SpMat A(n * n * n, n * n * n);
  A.setFromTriplets(t.begin(), t.end());
  return A;
}
}  // namespace

TEST(CholmodSolver, SolvesAgainstDenseLlt) {
  std::mt19937 g(7);
  const SpMat A = laplacian3d(6, 0.1, g);
  CholmodSolver s;
  s.analyze(A);
  ASSERT_TRUE(s.factorize(A).ok());
  MatX B = MatX::Random(A.rows(), 5);
  const MatX X = s.solve_matrix(B);
  const MatX Xd = MatX(A).llt().solve(B);
  EXPECT_LT((X - Xd).cwiseAbs().maxCoeff(), 1e-12 * Xd.cwiseAbs().maxCoeff());
  EXPECT_LT((A * X - B).norm(), 1e-11 * B.norm());
  EXPECT_GT(s.factor_nonzeros(), A.nonZeros() / 2);
}

TEST(CholmodSolver, RefactorizeWithSamePatternNewValues) {
  std::mt19937 g(8);
  SpMat A = laplacian3d(5, 0.5, g);
  CholmodSolver s;
  s.analyze(A);
  for (int it = 0; it < 3; ++it) {
    A = laplacian3d(5, 0.5 + it, g);  // same pattern, other values
    ASSERT_TRUE(s.factorize(A).ok());
    const VecX b = VecX::Random(A.rows());
    EXPECT_LT((A * s.solve(b) - b).norm(), 1e-12 * b.norm());
  }
}

TEST(CholmodSolver, ReportsNotPositiveDefinite) {
  std::mt19937 g(9);
  SpMat A = laplacian3d(4, 0.0, g);
  A.coeffRef(10, 10) = -5.0;
  CholmodSolver s;
  const StatusReport r = s.compute(A);
  EXPECT_EQ(r.status, NumericStatus::not_spd);
  EXPECT_NE(r.cause.find("column"), std::string::npos);
  EXPECT_FALSE(s.factorized());
}

TEST(CholmodSolver, ReportsNonFiniteAndPatternChange) {
  std::mt19937 g(10);
  SpMat A = laplacian3d(3, 0.0, g);
  CholmodSolver s;
  s.analyze(A);
  SpMat Bad = A;
  Bad.coeffRef(2, 2) = std::nan("");
  EXPECT_EQ(s.factorize(Bad).status, NumericStatus::not_finite);
  SpMat Other = laplacian3d(3, 0.0, g);
  Other.coeffRef(0, 26) = 0.01;
  Other.coeffRef(26, 0) = 0.01;
  EXPECT_EQ(s.factorize(Other).status, NumericStatus::invalid_input);
  EXPECT_TRUE(s.compute(Other).ok());  // compute() re-analyzes
}
