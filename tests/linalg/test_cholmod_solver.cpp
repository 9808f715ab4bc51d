#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <algorithm>
#include <array>
#include <limits>
#include <numeric>
#include <random>
#include <thread>

#include "hyplan/core/check.hpp"
#include "hyplan/fem/hex_mesh.hpp"
#include "hyplan/linalg/cholmod_solver.hpp"
#include "test_util.hpp"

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

// Every test runs with both numeric kernels: hyplan's supernodal one and CHOLMOD's own.
class CholmodSolverKernels : public ::testing::TestWithParam<FactorKernel> {
 protected:
  CholmodSolver make() const {
    CholmodSolver s;
    s.set_kernel(GetParam());
    return s;
  }
  bool own() const { return GetParam() == FactorKernel::supernodal; }
};
}  // namespace

INSTANTIATE_TEST_SUITE_P(, CholmodSolverKernels,
                         ::testing::Values(FactorKernel::supernodal, FactorKernel::cholmod),
                         [](const auto& info) {
                           return info.param == FactorKernel::supernodal ? std::string("Supernodal")
                                                                         : std::string("Cholmod");
                         });

TEST_P(CholmodSolverKernels, SolvesAgainstDenseLlt) {
  std::mt19937 g(7);
  const SpMat A = laplacian3d(6, 0.1, g);
  CholmodSolver s = make();
  s.analyze(A);
  ASSERT_TRUE(s.factorize(A).ok());
  MatX B = MatX::Random(A.rows(), 5);
  const MatX X = s.solve_matrix(B);
  const MatX Xd = MatX(A).llt().solve(B);
  EXPECT_LT((X - Xd).cwiseAbs().maxCoeff(), 1e-12 * Xd.cwiseAbs().maxCoeff());
  EXPECT_LT((A * X - B).norm(), 1e-11 * B.norm());
  EXPECT_GT(s.factor_nonzeros(), A.nonZeros() / 2);
}

TEST_P(CholmodSolverKernels, RefactorizeWithSamePatternNewValues) {
  std::mt19937 g(8);
  SpMat A = laplacian3d(5, 0.5, g);
  CholmodSolver s = make();
  s.analyze(A);
  for (int it = 0; it < 3; ++it) {
    A = laplacian3d(5, 0.5 + it, g);  // same pattern, other values
    ASSERT_TRUE(s.factorize(A).ok());
    const VecX b = VecX::Random(A.rows());
    EXPECT_LT((A * s.solve(b) - b).norm(), 1e-12 * b.norm());
  }
}

// factor_id(): a new id with every factorize() (also a failing one), never one another solver had;
// a changed kernel or constraint set drops the factor (factorized() false).
TEST_P(CholmodSolverKernels, FactorIdsAreNewForEveryFactorization) {
  std::mt19937 g(18);
  const SpMat A = laplacian3d(4, 0.5, g);
  CholmodSolver s = make(), t = make();
  EXPECT_EQ(s.factor_id(), 0);
  ASSERT_TRUE(s.compute(A).ok());
  const long a = s.factor_id();
  EXPECT_GT(a, 0);
  ASSERT_TRUE(t.compute(A).ok());
  EXPECT_NE(t.factor_id(), a);
  ASSERT_TRUE(s.factorize(A).ok());  // the same values again: still another factorization
  const long b = s.factor_id();
  EXPECT_NE(b, a);
  EXPECT_NE(b, t.factor_id());
  const VecX x = s.solve(VecX::Ones(A.rows()));  // solves leave the factor as it is
  MatX G(2, 2);
  s.inverse_gram(MatX::Ones(A.rows(), 2), G);
  EXPECT_EQ(s.factor_id(), b);
  EXPECT_TRUE(x.allFinite());
  EXPECT_TRUE(s.holds_factor(b));
  EXPECT_FALSE(s.holds_factor(a));
  EXPECT_FALSE(s.holds_factor(0));
  EXPECT_FALSE(s.holds_factor(t.factor_id()));
  SpMat bad = A;
  bad.coeffRef(0, 0) = -1.0;
  EXPECT_FALSE(s.factorize(bad).ok());
  EXPECT_FALSE(s.factorized());
  EXPECT_NE(s.factor_id(), b);
  EXPECT_FALSE(s.holds_factor(s.factor_id()));  // the failed factorization's id: no factor
  ASSERT_TRUE(s.factorize(A).ok());
  ASSERT_TRUE(s.factorized());
  s.set_kernel(GetParam() == FactorKernel::supernodal ? FactorKernel::cholmod : FactorKernel::supernodal);
  EXPECT_FALSE(s.factorized());
  ASSERT_TRUE(s.compute(A).ok());
  s.set_eliminate_last({0, 1});
  EXPECT_FALSE(s.factorized());
}

TEST_P(CholmodSolverKernels, ReportsNotPositiveDefinite) {
  std::mt19937 g(9);
  SpMat A = laplacian3d(4, 0.0, g);
  A.coeffRef(10, 10) = -5.0;
  CholmodSolver s = make();
  const StatusReport r = s.compute(A);
  EXPECT_EQ(r.status, NumericStatus::not_spd);
  EXPECT_NE(r.cause.find("column"), std::string::npos);
  EXPECT_FALSE(s.factorized());
}

TEST_P(CholmodSolverKernels, ReportsNonFiniteAndPatternChange) {
  std::mt19937 g(10);
  SpMat A = laplacian3d(3, 0.0, g);
  CholmodSolver s = make();
  s.analyze(A);
  SpMat Bad = A;
  Bad.coeffRef(2, 2) = std::nan("");
  EXPECT_EQ(s.factorize(Bad).status, NumericStatus::not_finite);
  EXPECT_FALSE(s.factorized());
  // hyplan's kernel finds them through the failing pivot they cause (no pass over A first): an
  // infinite or NaN entry anywhere in the lower triangle, off the diagonal and in the last column
  // too, still gives not_finite naming it, and the solver factorizes a good matrix afterwards
  const int n = static_cast<int>(A.rows());
  const std::vector<std::array<int, 2>> places{{1, 0}, {n - 1, n - 2}, {n - 1, n - 1}, {9, 0}};
  for (const auto& [r, c] : places) {
    if (A.coeff(r, c) == 0.0) continue;  // (not in the pattern)
    for (const double v : {std::numeric_limits<double>::infinity(), -std::numeric_limits<double>::infinity(),
                           std::nan("")}) {
      SpMat B = A;
      B.coeffRef(r, c) = v;
      B.coeffRef(c, r) = v;
      const StatusReport st = s.factorize(B);
      EXPECT_EQ(st.status, NumericStatus::not_finite) << "(" << r << ", " << c << ") = " << v;
      EXPECT_NE(st.cause.find("row " + std::to_string(r) + ", column " + std::to_string(c)), std::string::npos)
          << st.cause;
      EXPECT_FALSE(s.factorized());
    }
  }
  EXPECT_TRUE(s.factorize(A).ok());
  EXPECT_TRUE(s.factorized());
  // only the lower triangle is read (both kernels, as the analysis): a NaN in an upper entry
  // alone is not part of the matrix factorized, which is the symmetric one of the lower triangle
  SpMat Upper = A;
  Upper.coeffRef(0, 1) = std::nan("");
  ASSERT_TRUE(s.factorize(Upper).ok());
  const VecX b = VecX::LinSpaced(n, 1.0, 2.0);
  VecX x(n);
  s.solve(b, x);
  EXPECT_LT((A * x - b).cwiseAbs().maxCoeff(), 1e-12 * b.cwiseAbs().maxCoeff());
  SpMat Other = laplacian3d(3, 0.0, g);
  Other.coeffRef(0, 26) = 0.01;
  Other.coeffRef(26, 0) = 0.01;
  EXPECT_EQ(s.factorize(Other).status, NumericStatus::invalid_input);
  EXPECT_TRUE(s.compute(Other).ok());  // compute() re-analyzes
}

namespace {
// (2r+1)³-point stencil on an n × n × nz grid (nz < 0: n³): r = 1 is the 27-point one; r = 3 on
// 12³ gives factors dense enough for CHOLMOD's supernodal path
SpMat grid_stencil(int n, std::mt19937& g, int rad = 1, int nz = -1) {
  if (nz < 0) nz = n;
  std::uniform_real_distribution<double> u(0.0, 1.0);
  auto id = [n](int i, int j, int k) { return i + n * (j + n * k); };
  std::vector<Triplet> t;
  for (int k = 0; k < nz; ++k)
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i) {
        const int r = id(i, j, k);
        t.emplace_back(r, r, 0.9 * (2 * rad + 1) * (2 * rad + 1) * (2 * rad + 1) + u(g));
        for (int dk = -rad; dk <= rad; ++dk)
          for (int dj = -rad; dj <= rad; ++dj)
            for (int di = -rad; di <= rad; ++di) {
              const int I = i + di, J = j + dj, K = k + dk;
              if ((di || dj || dk) && I >= 0 && J >= 0 && K >= 0 && I < n && J < n && K < nz)
                t.emplace_back(r, id(I, J, K), -0.9);
            }
      }
  SpMat A(n * n * nz, n * n * nz);
  A.setFromTriplets(t.begin(), t.end());
  A.makeCompressed();
  return A;
}

// B with non-zero entries only on the given rows
MatX rows_rhs(int n, const std::vector<int>& rows, int cols, std::mt19937& g) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  MatX B = MatX::Zero(n, cols);
  for (int r : rows)
    for (int c = 0; c < cols; ++c) B(r, c) = u(g);
  return B;
}
}  // namespace

// inverse_gram (G = Bᵀ A⁻¹ B from one triangular solve) against the dense Bᵀ A⁻¹ B, on a
// simplicial and a supernodal factor, with dense and with row-sparse right-hand sides, and
// inverse_gram_rows (the row-sparse B given by its rows) against the same.
TEST_P(CholmodSolverKernels, InverseGramMatchesDenseOnBothFactorKinds) {
  std::mt19937 g(11);
  for (int n : {6, 12}) {
    const SpMat A = grid_stencil(n, g, n == 6 ? 1 : 3);
    CholmodSolver s = make();
    ASSERT_TRUE(s.compute(A).ok());
    // which path each matrix is meant to take with CHOLMOD's kernel (hyplan's is always supernodal)
    EXPECT_EQ(s.supernodal(), own() || n == 12) << "n = " << n;
    const MatX Ad = MatX(A);
    const Eigen::LLT<MatX> llt(Ad);
    std::vector<int> some;
    for (int r = 0; r < A.rows(); r += 17) some.push_back(r);
    for (const MatX& B : {MatX(MatX::Random(A.rows(), 7)), rows_rhs(static_cast<int>(A.rows()), some, 9, g)}) {
      MatX G(B.cols(), B.cols());
      s.inverse_gram(B, G);
      const MatX Gd = B.transpose() * llt.solve(B);
      EXPECT_LT((G - Gd).cwiseAbs().maxCoeff(), 1e-12 * Gd.cwiseAbs().maxCoeff()) << "n = " << n;
    }
    // inverse_gram_rows: B given by its non-zero rows only, in any order, a repeated row adding up
    std::vector<int> rows{some.rbegin(), some.rend()};
    rows.push_back(some.front());
    MatX Bs = MatX::Random(static_cast<Eigen::Index>(rows.size()), 4);
    MatX B = MatX::Zero(A.rows(), 4);
    for (size_t i = 0; i < rows.size(); ++i) B.row(rows[i]) += Bs.row(static_cast<Eigen::Index>(i));
    MatX G(4, 4);
    s.inverse_gram_rows(rows, Bs, G);
    const MatX Gd = B.transpose() * llt.solve(B);
    EXPECT_LT((G - Gd).cwiseAbs().maxCoeff(), 1e-12 * Gd.cwiseAbs().maxCoeff()) << "rows, n = " << n;
  }
}

// The half solves and the products with the kept forward solve Y = L⁻¹ P B (the frame's free and
// corrective motion): lower then upper is A⁻¹ b; Yᵀ L⁻¹ P b = Bᵀ A⁻¹ b; upper(lower(b) + s Y c) =
// A⁻¹ (b + s B c) — after inverse_gram (dense B) and inverse_gram_rows (row-sparse B, rows last).
TEST_P(CholmodSolverKernels, HalfSolvesAndKeptForwardSolveMatchDense) {
  std::mt19937 g(21);
  for (int n : {6, 12}) {
    const SpMat A = grid_stencil(n, g, n == 6 ? 1 : 3);
    const int N = static_cast<int>(A.rows());
    std::vector<int> last;
    for (int r = N - 1; r >= 0; r -= 13) last.push_back(r);
    for (bool constrained : {false, true}) {
      CholmodSolver s = make();
      if (constrained) s.set_eliminate_last(last);
      ASSERT_TRUE(s.compute(A).ok());
      const Eigen::LLT<MatX> llt{MatX(A)};
      const VecX b = VecX::Random(N);
      VecX z, x(N);
      s.lower_solve(b, z);
      s.upper_solve(z, x);
      const VecX xd = llt.solve(b);
      EXPECT_LT((x - xd).cwiseAbs().maxCoeff(), 1e-12 * xd.cwiseAbs().maxCoeff());
      for (bool by_rows : {false, true}) {
        MatX B = MatX::Zero(N, 5), Bs = MatX::Random(static_cast<Eigen::Index>(last.size()), 5);
        for (size_t i = 0; i < last.size(); ++i) B.row(last[i]) = Bs.row(static_cast<Eigen::Index>(i));
        MatX G(5, 5);
        if (by_rows) {
          s.inverse_gram_rows(last, Bs, G);
        } else {
          s.inverse_gram(B, G);
        }
        VecX t(5);
        s.gram_rhs_dot(z, t);
        const VecX td = B.transpose() * xd;
        EXPECT_LT((t - td).cwiseAbs().maxCoeff(), 1e-12 * td.cwiseAbs().maxCoeff()) << "n " << n;
        const VecX c = VecX::Random(5);
        VecX z2 = z, x2(N);
        s.gram_rhs_add(c, 0.7, z2);
        s.upper_solve(z2, x2);
        const VecX x2d = llt.solve(b + 0.7 * B * c);
        EXPECT_LT((x2 - x2d).cwiseAbs().maxCoeff(), 1e-12 * x2d.cwiseAbs().maxCoeff()) << "n " << n;
      }
    }
  }
}

// compute(A, b, z): the factorization with the forward substitution z = L⁻¹ P b in the same
// sweep gives the bits of compute(A) then lower_solve(b, z) — with and without rows eliminated
// last, for a right-hand side with zero stretches (supernodes skipped in both) and a dense one —
// and the back substitution of z solves A x = b. A failed factorization is reported as by compute.
TEST_P(CholmodSolverKernels, ComputeWithForwardSolveGivesTheSameBits) {
  std::mt19937 g(12);
  const SpMat A = laplacian3d(7, 0.2, g);
  const int n = static_cast<int>(A.rows());
  for (const bool last : {false, true}) {
    VecX b = VecX::Random(n);
    for (const bool sparse_b : {false, true}) {
      if (sparse_b) b.head(n / 2).setZero();
      CholmodSolver one = make(), two = make();
      if (last) one.set_eliminate_last({n - 1, 5, 17}), two.set_eliminate_last({n - 1, 5, 17});
      VecX z1, z2;
      ASSERT_TRUE(one.compute(A, b, z1).ok());
      ASSERT_TRUE(two.compute(A).ok());
      two.lower_solve(b, z2);
      ASSERT_EQ(z1.size(), n);
      EXPECT_EQ((z1.array() != z2.array()).count(), 0) << "last " << last << ", sparse b " << sparse_b;
      // a second call on the analyzed pattern (no analysis) also matches
      ASSERT_TRUE(one.compute(A, b, z1).ok());
      EXPECT_EQ((z1.array() != z2.array()).count(), 0);
      VecX x(n);
      one.upper_solve(z1, x);
      EXPECT_LT((A * x - b).cwiseAbs().maxCoeff(), 1e-12 * b.cwiseAbs().maxCoeff());
    }
  }
  SpMat Bad = A;
  Bad.coeffRef(20, 20) = -50.0;
  CholmodSolver s = make();
  VecX z;
  EXPECT_EQ(s.compute(Bad, VecX::Ones(n), z).status, NumericStatus::not_spd);
  EXPECT_FALSE(s.factorized());
  EXPECT_THROW(s.compute(A, VecX::Ones(n - 1), z), InputError);
}

// The kept forward solve belongs to one factor and one B: using it after a refactorization, or
// with another column count, is a programming error that stops the program instead of returning
// numbers of the old factor (found by review: it silently did).
TEST_P(CholmodSolverKernels, KeptForwardSolveIsDroppedByAFactorization) {
  GTEST_FLAG_SET(death_test_style, "threadsafe");
  std::mt19937 g(23);
  const SpMat A = grid_stencil(6, g, 1);
  const int N = static_cast<int>(A.rows());
  CholmodSolver s = make();
  ASSERT_TRUE(s.compute(A).ok());
  const std::vector<int> rows{N - 1, N / 2, 3};
  const MatX Bs = MatX::Random(3, 4);
  MatX G(4, 4);
  s.inverse_gram_rows(rows, Bs, G);
  VecX z, out(4), wrong(3);
  s.lower_solve(VecX::Random(N), z);
  s.gram_rhs_dot(z, out);  // fine
  EXPECT_DEATH(s.gram_rhs_dot(z, wrong), "");
  ASSERT_TRUE(s.factorize(A).ok());
  EXPECT_DEATH(s.gram_rhs_dot(z, out), "");
  EXPECT_DEATH(s.gram_rhs_add(out, 1.0, z), "");
  s.inverse_gram_rows(rows, Bs, G);  // kept again
  s.gram_rhs_dot(z, out);
  MatX G0(0, 0);
  s.inverse_gram(MatX(N, 0), G0);  // no columns: nothing kept
  EXPECT_DEATH(s.gram_rhs_dot(z, out), "");
}

// Rows given to set_eliminate_last() come last in the ordering, and the solves and inverse_gram
// are unchanged (to rounding) by the constraint.
TEST_P(CholmodSolverKernels, EliminateLastOrdersTheGivenRowsLast) {
  std::mt19937 g(12);
  const SpMat A = grid_stencil(16, g, 1, 1);
  const int n = static_cast<int>(A.rows());
  // the middle line j = 8 of a 16 × 16 plane: a separator, so putting it last costs at most the
  // 5 % extra fill the ordering rule allows against the best free ordering
  std::vector<int> last;
  for (int i = 0; i < 16; ++i) last.push_back(i + 16 * 8);
  CholmodSolver plain = make(), constrained = make();
  constrained.set_eliminate_last(last);
  ASSERT_TRUE(plain.compute(A).ok());
  ASSERT_TRUE(constrained.compute(A).ok());
  ASSERT_TRUE(constrained.eliminates_last());
  EXPECT_FALSE(plain.eliminates_last());
  const std::vector<int>& perm = constrained.permutation();
  ASSERT_EQ(static_cast<int>(perm.size()), n);
  std::vector<int> tail(perm.end() - static_cast<long>(last.size()), perm.end());
  std::sort(tail.begin(), tail.end());
  EXPECT_EQ(tail, last);
  // the unconstrained ordering does not happen to do this
  std::vector<int> ptail(plain.permutation().end() - static_cast<long>(last.size()), plain.permutation().end());
  std::sort(ptail.begin(), ptail.end());
  EXPECT_NE(ptail, last);
  const MatX B = MatX::Random(n, 3);
  EXPECT_LT((constrained.solve_matrix(B) - plain.solve_matrix(B)).cwiseAbs().maxCoeff(), 1e-12);
  const MatX Bs = rows_rhs(n, last, 5, g);
  MatX G1(5, 5), G2(5, 5);
  plain.inverse_gram(Bs, G1);
  constrained.inverse_gram(Bs, G2);
  EXPECT_LT((G1 - G2).cwiseAbs().maxCoeff(), 1e-12 * G1.cwiseAbs().maxCoeff());
}

// One-column and block solves alternate on one solver (two sets of solve workspaces; CHOLMOD's
// simplicial one is relabelled before each call): every answer still matches the dense solve. That
// the relabel saves the reallocation is checked by tests/alloc (a CHOLMOD solve: 0 allocations).
TEST_P(CholmodSolverKernels, AlternatingSingleAndBlockSolvesStayCorrect) {
  std::mt19937 g(13);
  const SpMat A = laplacian3d(7, 0.2, g);
  CholmodSolver s = make();
  ASSERT_TRUE(s.compute(A).ok());
  const Eigen::LLT<MatX> llt{MatX(A)};
  for (int round = 0; round < 3; ++round) {
    const VecX b = VecX::Random(A.rows());
    EXPECT_LT((s.solve(b) - llt.solve(b)).cwiseAbs().maxCoeff(), 1e-12);
    const MatX B = MatX::Random(A.rows(), 2 + round);
    EXPECT_LT((s.solve_matrix(B) - llt.solve(B)).cwiseAbs().maxCoeff(), 1e-12);
  }
}

// A constraint that would raise the factorization's cost by more than 5 % is not applied: half the
// rows of a 3-D grid, put last, are no separator (the dense trailing block is huge).
TEST_P(CholmodSolverKernels, EliminateLastIsDroppedWhenItCostsTooMuchFill) {
  std::mt19937 g(14);
  const SpMat A = grid_stencil(8, g);
  std::vector<int> half;
  for (int r = 0; r < A.rows(); r += 2) half.push_back(r);
  CholmodSolver s = make();
  s.set_eliminate_last(half);
  ASSERT_TRUE(s.compute(A).ok());
  EXPECT_FALSE(s.eliminates_last());
  const VecX b = VecX::Random(A.rows());
  EXPECT_LT((s.solve(b) - MatX(A).llt().solve(b)).cwiseAbs().maxCoeff(), 1e-12);
}

// A rod of hexahedra (three coordinates a node) numbered layer after layer, as the soft part's
// cylinder is ring after ring, with a few "rigid" rows coupled to its end layers (the joints and
// the probe twist) to be eliminated last: the rod's own order with those rows moved to the end is
// a band, and it is the ordering kept. With the rod's nodes numbered at random the own order is no
// band and is not kept; that factor (minimum degree, constrained or not) is the larger one. Either
// way the factor solves A x = b (dense LLT reference).
TEST_P(CholmodSolverKernels, EliminateLastKeepsABandedOwnOrderWhenItIsCheaper) {
  std::mt19937 g(16);
  const int layers = 30, per_layer = 16, rigid = 4;  // a 3 × 3-cell section: 16 nodes a layer
  const HexMesh rod = make_box_mesh(Vec3(0, 0, 0), Vec3(0.03, 0.03, 0.3), 3, 3, layers);
  ASSERT_EQ(rod.num_nodes(), per_layer * (layers + 1));
  const int nodes = rod.num_nodes(), n = 3 * nodes + rigid;  // three coordinates a node
  auto assemble = [&](const std::vector<int>& number) {  // number[node]: its place (rows 3·place + c)
    std::vector<Triplet> t;
    // per element (8 I − 1 1ᵀ) ⊗ (0.8 I + 0.2 1 1ᵀ): positive semi-definite, coordinates coupled
    for (int e = 0; e < rod.num_hexes(); ++e)
      for (int a = 0; a < 8; ++a)
        for (int b = 0; b < 8; ++b)
          for (int c = 0; c < 3; ++c)
            for (int d = 0; d < 3; ++d)
              t.emplace_back(3 * number[rod.hexes(e, a)] + c, 3 * number[rod.hexes(e, b)] + d,
                             ((a == b ? 8.0 : 0.0) - 1.0) * ((c == d ? 0.8 : 0.0) + 0.2));
    for (int r = 0; r < rigid; ++r) {
      const int row = 3 * nodes + r;
      t.emplace_back(row, row, 40.0);
      const int first = r < rigid / 2 ? 0 : nodes - per_layer;  // the first or the last layer
      for (int k = 0; k < per_layer; ++k)
        for (int c = 0; c < 3; ++c) {
          t.emplace_back(row, 3 * number[first + k] + c, -0.5);
          t.emplace_back(3 * number[first + k] + c, row, -0.5);
        }
    }
    for (int r = 0; r < n; ++r) t.emplace_back(r, r, 1.0 + 0.1 * std::uniform_real_distribution<double>(0, 1)(g));
    SpMat A(n, n);
    A.setFromTriplets(t.begin(), t.end());
    A.makeCompressed();
    return A;
  };
  std::vector<int> layered(nodes), scrambled(nodes);
  std::iota(layered.begin(), layered.end(), 0);
  scrambled = layered;
  std::shuffle(scrambled.begin(), scrambled.end(), g);
  std::vector<int> last;
  for (int r = 0; r < rigid; ++r) last.push_back(3 * nodes + r);
  long nnz[2] = {0, 0};
  for (int k = 0; k < 2; ++k) {
    const SpMat A = assemble(k == 0 ? layered : scrambled);
    CholmodSolver s = make();
    s.set_eliminate_last(last);
    ASSERT_TRUE(s.compute(A).ok());
    nnz[k] = s.factor_nonzeros();
    if (k == 0) {
      EXPECT_TRUE(s.eliminates_last());
      EXPECT_EQ(s.ordering(), "own order, rows last");
      std::vector<int> tail(s.permutation().end() - rigid, s.permutation().end());
      std::sort(tail.begin(), tail.end());
      EXPECT_EQ(tail, last);
    } else {
      EXPECT_NE(s.ordering(), "own order, rows last") << "a random numbering is no band";
    }
    const VecX b = VecX::Random(n);
    const Eigen::LLT<MatX> llt{MatX(A)};
    EXPECT_LT((s.solve(b) - llt.solve(b)).cwiseAbs().maxCoeff(), 1e-10 * llt.solve(b).cwiseAbs().maxCoeff());
  }
  // the same matrix up to the numbering: the band's factor is the smaller one
  EXPECT_LT(nnz[0], nnz[1]) << "band " << nnz[0] << ", minimum degree " << nnz[1];
  // without rows to put last, the ordering is CHOLMOD's own choice
  CholmodSolver free_order = make();
  ASSERT_TRUE(free_order.compute(assemble(layered)).ok());
  EXPECT_FALSE(free_order.eliminates_last());
  EXPECT_TRUE(free_order.ordering() == "amd" || free_order.ordering() == "nested dissection") << free_order.ordering();
}

// A non-positive pivot is reported on A's own row/column (not the factor's elimination step), also
// under a constrained ordering; bad rows for set_eliminate_last are input errors, not aborts.
TEST_P(CholmodSolverKernels, NotPositiveDefiniteNamesTheRowOfAAndBadRowsAreInputErrors) {
  std::mt19937 g(15);
  SpMat A = laplacian3d(4, 0.1, g);
  A.makeCompressed();
  const int bad = 37;
  A.coeffRef(bad, bad) = -5.0;
  for (bool constrained : {false, true}) {
    CholmodSolver s = make();
    if (constrained) s.set_eliminate_last({bad, 3, 9});
    const StatusReport st = s.compute(A);
    ASSERT_EQ(st.status, NumericStatus::not_spd);
    EXPECT_NE(st.cause.find("row/column 37 of 64"), std::string::npos) << st.cause;
  }
  CholmodSolver s = make();
  EXPECT_THROW(s.set_eliminate_last({-1}), InputError);
  s.set_eliminate_last({500});
  EXPECT_THROW((void)s.compute(laplacian3d(4, 0.1, g)), InputError);
}

// The smallest systems: 1×1 and a 3×3 diagonal (one supernode, no updates) solve exactly; a 1×1
// negative pivot is reported at row 0.
TEST_P(CholmodSolverKernels, TinySystems) {
  SpMat one(1, 1);
  one.insert(0, 0) = 4.0;
  one.makeCompressed();
  CholmodSolver s = make();
  ASSERT_TRUE(s.compute(one).ok());
  VecX b(1);
  b << 2.0;
  EXPECT_EQ(s.solve(b)(0), 0.5);
  MatX G(1, 1);
  s.inverse_gram(MatX::Constant(1, 1, 2.0), G);
  EXPECT_DOUBLE_EQ(G(0, 0), 1.0);
  SpMat diag(3, 3);
  for (int i = 0; i < 3; ++i) diag.insert(i, i) = 1.0 + i;
  diag.makeCompressed();
  ASSERT_TRUE(s.compute(diag).ok());
  EXPECT_LT((s.solve(VecX::Ones(3)) - VecX(Eigen::Vector3d(1.0, 0.5, 1.0 / 3.0))).cwiseAbs().maxCoeff(), 1e-15);
  one.coeffRef(0, 0) = -1.0;
  const StatusReport st = s.compute(one);
  EXPECT_EQ(st.status, NumericStatus::not_spd);
  EXPECT_NE(st.cause.find("row/column 0 of 1"), std::string::npos) << st.cause;
}

// A finite but indefinite matrix whose elimination overflows (found by review): the pivot becomes
// NaN, which a "pivot ≤ 0" test lets through. Both kernels report it as not positive definite
// instead of a factor full of NaN. An empty matrix is an input error.
TEST_P(CholmodSolverKernels, OverflowingPivotIsNotPositiveDefinite) {
  MatX D(3, 3);
  D << 1e-300, 0, 1e300, 0, 1, 0, 1e300, 0, 1;
  const SpMat A = D.sparseView();
  CholmodSolver s = make();
  const StatusReport st = s.compute(A);
  EXPECT_EQ(st.status, NumericStatus::not_spd) << st.cause;
  EXPECT_FALSE(s.factorized());
  EXPECT_THROW((void)s.compute(SpMat(0, 0)), InputError);
}

// Orderings do not depend on threads (found by review: METIS, behind nested dissection, draws from
// the C library's global rand(); concurrent analyses used to interleave it and 6–10 of 30
// orderings of a 14³ grid differed). Analyses run one at a time now: every thread's ordering is
// the single-threaded one.
TEST(CholmodSolver, ConcurrentAnalysesGiveTheSingleThreadedOrdering) {
  std::mt19937 g(16);
  const SpMat A = grid_stencil(14, g);
  CholmodSolver ref;
  ref.analyze(A);
  const std::vector<int> expect = ref.permutation();
  std::vector<std::vector<int>> got(12);
  std::vector<std::thread> threads;
  for (size_t i = 0; i < got.size(); ++i)
    threads.emplace_back([&, i] {
      CholmodSolver s;
      s.analyze(A);
      got[i] = s.permutation();
    });
  for (std::thread& t : threads) t.join();
  for (size_t i = 0; i < got.size(); ++i) EXPECT_EQ(got[i], expect) << "thread " << i;
}

// copy_analysis: a solver that copies another's analysis factorizes to the same bits as one that
// analyzes itself (both kernels, with and without rows eliminated last); it refuses a solver set
// otherwise or one without an analysis, and a matrix of another pattern is analyzed anew.
TEST(CholmodSolver, CopiedAnalysisGivesTheSameFactor) {
  std::mt19937 g(31);
  const int n = 120;
  const SpMat A = test::random_spd(n, 3, 0, 0, g);
  const VecX b = VecX::Random(n);
  for (FactorKernel kernel : {FactorKernel::supernodal, FactorKernel::cholmod})
    for (bool last : {false, true}) {
      CholmodSolver s1, s2, empty;
      for (CholmodSolver* s : {&s1, &s2, &empty}) {
        s->set_kernel(kernel);
        if (last) s->set_eliminate_last({3, 50, 51, 52, 119});
      }
      EXPECT_FALSE(s2.copy_analysis(empty));  // nothing to copy
      ASSERT_TRUE(s1.compute(A).ok());
      ASSERT_TRUE(s2.copy_analysis(s1));
      ASSERT_TRUE(s2.analyzed() && !s2.factorized());
      ASSERT_TRUE(s2.factorize(A).ok());  // no analyze() of its own
      EXPECT_EQ(s2.eliminates_last(), s1.eliminates_last());
      EXPECT_EQ(s2.factor_nonzeros(), s1.factor_nonzeros());
      const VecX x1 = s1.solve(b), x2 = s2.solve(b);
      EXPECT_TRUE((x1.array() == x2.array()).all()) << "kernel " << static_cast<int>(kernel) << ", last " << last;
      EXPECT_LT((A * x2 - b).norm(), 1e-10 * b.norm());
      // set otherwise: refused, left as it was
      CholmodSolver other;
      other.set_kernel(kernel);
      other.set_eliminate_last({7});
      EXPECT_FALSE(other.copy_analysis(s1));
      EXPECT_FALSE(other.analyzed());
      // another pattern after the copy: compute() analyzes it
      const SpMat B = test::random_spd(n, 4, 0, 0, g);
      ASSERT_TRUE(s2.compute(B).ok());
      EXPECT_LT((B * s2.solve(b) - b).norm(), 1e-10 * b.norm());
    }
}
