// hyplan's supernodal numeric factorization against CHOLMOD's own (same symbolic analysis, entry
// by entry), against dense Cholesky on random sparse patterns it has not been tuned on, and on
// supernodes wider than its column panels.
#include <gtest/gtest.h>

#include <cholmod.h>

#include <Eigen/Dense>
#include <algorithm>
#include <numeric>
#include <limits>
#include <random>

#include "hyplan/core/check.hpp"
#include "hyplan/linalg/cholmod_solver.hpp"
#include "hyplan/linalg/supernodal_llt.hpp"
#include "test_util.hpp"

using namespace hyplan;

namespace {
// A random dense SPD matrix M Mᵀ / n + I (the entries of M uniform in [−1, 1], column by column).
MatX random_dense_spd(int n, std::mt19937& g) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  MatX M(n, n);
  for (Eigen::Index k = 0; k < M.size(); ++k) M.data()[k] = u(g);
  return M * M.transpose() / n + MatX::Identity(n, n);
}

// One dense supernode holding all n columns (rows 0 … n−1).
void analyze_dense(SupernodalLlt& sn, int n) {
  const std::vector<int> super{0, n}, pi{0, n}, px{0, n * n};
  std::vector<int> rows(static_cast<size_t>(n));
  std::iota(rows.begin(), rows.end(), 0);
  sn.analyze(n, 1, super.data(), pi.data(), px.data(), rows.data());
}

// factorize() of a dense column-major A (its lower triangle) on analyze_dense's analysis.
int factorize_dense(SupernodalLlt& sn, const MatX& A) {
  const int n = static_cast<int>(A.rows());
  std::vector<long> dest(static_cast<size_t>(n) * n, -1);
  for (int j = 0; j < n; ++j)
    for (int i = j; i < n; ++i) dest[static_cast<size_t>(j) * n + i] = sn.position(i, j);
  return sn.factorize(A.data(), dest.data(), static_cast<long>(dest.size()));
}

// A CHOLMOD view of A's lower triangle (stype −1)
cholmod_sparse lower_view(const SpMat& A) {
  cholmod_sparse v{};
  v.nrow = v.ncol = static_cast<size_t>(A.rows());
  v.nzmax = static_cast<size_t>(A.nonZeros());
  v.p = const_cast<int*>(A.outerIndexPtr());
  v.i = const_cast<int*>(A.innerIndexPtr());
  v.x = const_cast<double*>(A.valuePtr());
  v.stype = -1;
  v.itype = CHOLMOD_INT;
  v.xtype = CHOLMOD_REAL;
  v.dtype = CHOLMOD_DOUBLE;
  v.sorted = 1;
  v.packed = 1;
  return v;
}
}  // namespace

// On CHOLMOD's own supernodal analysis (natural ordering, its relaxed amalgamation), hyplan's
// numeric factor equals CHOLMOD's supernodal numeric factor entry by entry (the lower triangles
// of the diagonal blocks and the blocks below them), to rounding — with either set of kernels.
TEST(SupernodalLlt, FactorEqualsCholmodsSupernodalFactor) {
  std::mt19937 g(21);
  cholmod_common c;
  cholmod_start(&c);
  c.print = 0;
  for (int trial = 0; trial < 6; ++trial) {
    const int n = 80 + 70 * trial;
    const SpMat A = test::random_spd(n, 2 + trial % 3, trial, 20 + 15 * trial, g);
    cholmod_sparse v = lower_view(A);
    c.supernodal = CHOLMOD_SUPERNODAL;
    c.nmethods = 1;
    c.method[0].ordering = CHOLMOD_NATURAL;
    c.postorder = 0;  // keep A's order: the factor is then of A itself
    cholmod_factor* L = cholmod_analyze(&v, &c);
    ASSERT_NE(L, nullptr);
    for (int k = 0; k < n; ++k) ASSERT_EQ(static_cast<const int*>(L->Perm)[k], k);
    ASSERT_TRUE(cholmod_factorize(&v, L, &c));
    ASSERT_TRUE(L->is_super && L->minor == L->n);
    const int* super = static_cast<const int*>(L->super);
    const int* pi = static_cast<const int*>(L->pi);
    const int* px = static_cast<const int*>(L->px);
    // the portable kernels, and the AVX2 ones where the processor has them
    for (bool simd : {false, true}) {
      if (simd && !SupernodalLlt::simd_available()) continue;
      SupernodalLlt sn;
      sn.use_simd(simd);
      ASSERT_EQ(sn.uses_simd(), simd);
      sn.analyze(n, static_cast<int>(L->nsuper), super, pi, px, static_cast<const int*>(L->s));
      std::vector<long> dest(static_cast<size_t>(A.nonZeros()), -1);
      for (int j = 0; j < n; ++j)
        for (int p = A.outerIndexPtr()[j]; p < A.outerIndexPtr()[j + 1]; ++p)
          if (A.innerIndexPtr()[p] >= j) dest[p] = sn.position(A.innerIndexPtr()[p], j);
      ASSERT_EQ(sn.factorize(A.valuePtr(), dest.data(), A.nonZeros()), -1);
      const double* ref = static_cast<const double*>(L->x);
      double worst = 0, scale = 0;
      int widest = 0;
      for (size_t t = 0; t < L->nsuper; ++t) {
        const int nc = super[t + 1] - super[t], nr = pi[t + 1] - pi[t];
        widest = std::max(widest, nc);
        for (int jj = 0; jj < nc; ++jj)
          for (int ii = jj; ii < nr; ++ii) {
            const long k = px[t] + static_cast<long>(jj) * nr + ii;
            worst = std::max(worst, std::abs(sn.values()[k] - ref[k]));
            scale = std::max(scale, std::abs(ref[k]));
          }
      }
      EXPECT_LT(worst, 1e-13 * scale) << "trial " << trial << " (n " << n << ", widest supernode " << widest
                                      << ", simd " << simd << ")";
      // and its solves (forward and back through every supernode, blocks below included)
      const MatX B = MatX::Random(n, 4);
      const MatX Xd = Eigen::LLT<MatX>(MatX(A)).solve(B);
      MatX X = B;
      sn.solve_in_place(X);
      EXPECT_LT((X - Xd).cwiseAbs().maxCoeff(), 1e-11 * Xd.cwiseAbs().maxCoeff()) << "trial " << trial << ", simd " << simd;
      // one right-hand side (the single-column kernels, through supernodes with rows below):
      // forward alone (natural ordering: L is A's own factor), then forward and back
      MatX y1 = B.col(0);
      sn.lower_solve_in_place(y1);
      const MatX Y1d = Eigen::LLT<MatX>(MatX(A)).matrixL().solve(B.col(0));
      EXPECT_LT((y1 - Y1d).cwiseAbs().maxCoeff(), 1e-11 * Y1d.cwiseAbs().maxCoeff()) << "trial " << trial << ", simd " << simd;
      MatX x1 = B.col(0);
      sn.solve_in_place(x1);
      EXPECT_LT((x1 - Xd.col(0)).cwiseAbs().maxCoeff(), 1e-11 * Xd.col(0).cwiseAbs().maxCoeff()) << "trial " << trial << ", simd " << simd;
      // the forward solve alone with right-hand sides on a few late rows: the supernodes they do
      // not reach are skipped, the result is still L⁻¹B (natural ordering: L is A's own factor)
      MatX Bs = MatX::Zero(n, 3);
      for (int r = n - 1; r >= n - 12; r -= 5) Bs.row(r).setRandom();
      const MatX Yd = Eigen::LLT<MatX>(MatX(A)).matrixL().solve(Bs);
      MatX Y = Bs;
      std::vector<int> reached;
      sn.forward_in_place(Y, reached);
      EXPECT_LT((Y - Yd).cwiseAbs().maxCoeff(), 1e-11 * Yd.cwiseAbs().maxCoeff()) << "trial " << trial;
      EXPECT_LT(static_cast<int>(reached.size()), n) << "trial " << trial;  // something was skipped
      for (int r = 0; r < n; ++r) {
        if (!std::binary_search(reached.begin(), reached.end(), r)) {
          EXPECT_EQ(Y.row(r).cwiseAbs().maxCoeff(), 0.0);
        }
      }
      // the structural form: reach() from the non-zero rows (unordered, repeated) gives the same
      // rows, and forward_reached() the same L⁻¹B while rows outside them hold garbage (NaN)
      std::vector<int> nz, reached2;
      for (int r = n - 1; r >= n - 12; r -= 5) nz.push_back(r);  // Bs's rows, descending
      nz.push_back(nz.front());
      sn.reach(nz.data(), static_cast<int>(nz.size()), reached2);
      EXPECT_EQ(reached2, reached) << "trial " << trial;
      MatX Y2 = MatX::Constant(n, 3, std::numeric_limits<double>::quiet_NaN());
      for (int r : reached2) Y2.row(r) = Bs.row(r);
      sn.forward_reached(Y2);
      for (int r : reached2)
        EXPECT_LT((Y2.row(r) - Yd.row(r)).cwiseAbs().maxCoeff(), 1e-11 * Yd.cwiseAbs().maxCoeff()) << "trial " << trial;
    }
    cholmod_free_factor(&L, &c);
  }
  cholmod_finish(&c);
}

// Through CholmodSolver (fill-reducing ordering, constrained or not): solves, block solves and
// inverse_gram of the supernodal kernel against dense Cholesky, on random patterns with dense
// clusters whose supernodes are wider than the kernel's 64-column panels.
TEST(SupernodalLlt, RandomPatternsMatchDenseCholesky) {
  std::mt19937 g(22);
  for (int trial = 0; trial < 8; ++trial) {
    const int n = 60 + 55 * trial;
    const SpMat A = test::random_spd(n, 1 + trial % 4, trial % 3, 30 + 25 * trial, g);
    CholmodSolver s;
    ASSERT_EQ(s.kernel(), FactorKernel::supernodal);  // the default
    if (trial % 2) s.set_eliminate_last({0, n / 3, n / 2, n - 1});
    ASSERT_TRUE(s.compute(A).ok());
    ASSERT_TRUE(s.supernodal());
    const Eigen::LLT<MatX> llt{MatX(A)};
    const MatX B = MatX::Random(n, 1 + trial);
    const MatX Xd = llt.solve(B);
    EXPECT_LT((s.solve_matrix(B) - Xd).cwiseAbs().maxCoeff(), 1e-11 * Xd.cwiseAbs().maxCoeff()) << trial;
    const VecX b = B.col(0);
    EXPECT_LT((s.solve(b) - Xd.col(0)).cwiseAbs().maxCoeff(), 1e-11 * Xd.cwiseAbs().maxCoeff()) << trial;
    // inverse_gram with right-hand sides on a few rows only (the skipping path)
    MatX Bs = MatX::Zero(n, 5);
    for (int r = trial; r < n; r += n / 4) Bs.row(r).setRandom();
    MatX G(5, 5);
    s.inverse_gram(Bs, G);
    const MatX Gd = Bs.transpose() * llt.solve(Bs);
    EXPECT_LT((G - Gd).cwiseAbs().maxCoeff(), 1e-11 * Gd.cwiseAbs().maxCoeff()) << trial;
  }
}

// One dense supernode of 300 columns (five panels, products cut into stack-sized pieces): the
// solve matches dense Cholesky, and a failing pivot inside the third panel is found at its column.
TEST(SupernodalLlt, WideSupernodeSolvesAndReportsTheFailingColumn) {
  const int n = 300;
  std::mt19937 g(23);
  const MatX A = random_dense_spd(n, g);
  const MatX B0 = MatX::Random(n, 3);
  const MatX Xd = A.llt().solve(B0);
  const MatX Yd = A.llt().matrixL().solve(B0);
  for (bool simd : {false, true}) {  // the portable kernels and, where the processor has them, AVX2
    if (simd && !SupernodalLlt::simd_available()) continue;
    SupernodalLlt sn;
    sn.use_simd(simd);
    analyze_dense(sn, n);
    EXPECT_EQ(sn.stored(), static_cast<long>(n) * n);
    ASSERT_EQ(factorize_dense(sn, A), -1);
    MatX B = B0;
    sn.solve_in_place(B);
    EXPECT_LT((B - Xd).cwiseAbs().maxCoeff(), 1e-12 * Xd.cwiseAbs().maxCoeff()) << "simd " << simd;
    MatX Y = B0;
    std::vector<int> reached;
    sn.forward_in_place(Y, reached);
    EXPECT_LT((Y - Yd).cwiseAbs().maxCoeff(), 1e-12 * Yd.cwiseAbs().maxCoeff()) << "simd " << simd;
    EXPECT_EQ(static_cast<int>(reached.size()), n);
    // one right-hand side at a time: the single-column kernels (blocks of eight columns, the
    // last one of four here), forward alone and forward then back
    for (int j = 0; j < 3; ++j) {
      MatX y = B0.col(j), x = B0.col(j);
      sn.lower_solve_in_place(y);
      sn.solve_in_place(x);
      EXPECT_LT((y - Yd.col(j)).cwiseAbs().maxCoeff(), 1e-12 * Yd.col(j).cwiseAbs().maxCoeff()) << "simd " << simd;
      EXPECT_LT((x - Xd.col(j)).cwiseAbs().maxCoeff(), 1e-12 * Xd.col(j).cwiseAbs().maxCoeff()) << "simd " << simd;
    }
  }
  SupernodalLlt sn;
  analyze_dense(sn, n);
  // the leading 150×150 minor stays SPD, the 151st is not: column 150 fails
  MatX Bad = A;
  Bad(150, 150) = -1.0;
  EXPECT_EQ(factorize_dense(sn, Bad), 150);
}

// Inconsistent symbolic arrays are input errors, not undefined behaviour.
TEST(SupernodalLlt, RejectsInconsistentSymbolicArrays) {
  SupernodalLlt sn;
  const std::vector<int> super{0, 2, 4}, pi{0, 3, 5}, px{0, 6, 10};
  const std::vector<int> good{0, 1, 3, 2, 3};
  EXPECT_NO_THROW(sn.analyze(4, 2, super.data(), pi.data(), px.data(), good.data()));
  EXPECT_EQ(sn.position(3, 0), 2);
  EXPECT_EQ(sn.position(2, 0), -1);  // not in the pattern
  EXPECT_EQ(sn.position(0, 1), -1);  // above the diagonal
  // a factor of the good pattern: diag(2, 2, 2, 2) plus 1 at (3, 0)
  std::vector<long> dest{sn.position(0, 0), sn.position(1, 1), sn.position(2, 2), sn.position(3, 3), sn.position(3, 0)};
  const std::vector<double> vals{2, 2, 2, 2, 1};
  ASSERT_EQ(sn.factorize(vals.data(), dest.data(), 5), -1);
  const std::vector<int> unsorted{0, 1, 3, 3, 2};
  EXPECT_THROW(sn.analyze(4, 2, super.data(), pi.data(), px.data(), unsorted.data()), InputError);
  // the rejected analysis left the previous factor in place: it still solves
  MatX x = MatX::Ones(4, 1);
  sn.solve_in_place(x);
  Eigen::Matrix4d S = 2 * Eigen::Matrix4d::Identity();
  S(3, 0) = S(0, 3) = 1;
  EXPECT_LT((S * x - MatX::Ones(4, 1)).cwiseAbs().maxCoeff(), 1e-15);
  std::vector<long> outside{0, 100};
  EXPECT_THROW(sn.set_value_map(outside.data(), 2), InputError);
  const std::vector<int> px_bad{0, 5, 9};
  EXPECT_THROW(sn.analyze(4, 2, super.data(), pi.data(), px_bad.data(), good.data()), InputError);
  const std::vector<int> super_bad{0, 2, 5};
  EXPECT_THROW(sn.analyze(4, 2, super_bad.data(), pi.data(), px.data(), good.data()), InputError);
  // supernode 0's rows 2 and 3 update supernode 1 (column 2), whose rows must then include 3
  const std::vector<int> super3{0, 2, 3, 4}, pi3{0, 4, 5, 6}, px3{0, 8, 9, 10}, not_closed{0, 1, 2, 3, 2, 3};
  EXPECT_THROW(sn.analyze(4, 3, super3.data(), pi3.data(), px3.data(), not_closed.data()), InputError);
}

namespace {
// Factorizes A on CHOLMOD's supernodal analysis with the AVX2 tiles and with the AVX-512 ones
// (use_wide) and solves for three random right-hand sides; returns the number of factor entries
// (the lower triangles of the diagonal blocks and the blocks below) that differ, and checks the
// solves are the same bits and right (P A Pᵀ x = P b). `tallest`: the most rows of a supernode.
long wide_vs_avx2_differ(const SpMat& A, cholmod_common& c, int& tallest, const std::string& what) {
  const int n = static_cast<int>(A.rows());
  cholmod_sparse v = lower_view(A);
  c.supernodal = CHOLMOD_SUPERNODAL;
  cholmod_factor* L = cholmod_analyze(&v, &c);
  EXPECT_NE(L, nullptr);
  if (L == nullptr) return -1;
  const int* super = static_cast<const int*>(L->super);
  const int* pi = static_cast<const int*>(L->pi);
  const int* px = static_cast<const int*>(L->px);
  const int* perm = static_cast<const int*>(L->Perm);
  // P A Pᵀ's lower triangle into the supernodal layout
  std::vector<int> inv(static_cast<size_t>(n));
  for (int k = 0; k < n; ++k) inv[static_cast<size_t>(perm[k])] = k;
  tallest = 0;
  for (size_t t = 0; t < L->nsuper; ++t) tallest = std::max(tallest, pi[t + 1] - pi[t]);
  std::vector<SupernodalLlt> sn(2);
  MatX X[2];
  const MatX B = MatX::Random(n, 3);
  for (int w = 0; w < 2; ++w) {
    sn[w].use_wide(w == 1);
    EXPECT_EQ(sn[w].uses_wide(), w == 1);
    sn[w].analyze(n, static_cast<int>(L->nsuper), super, pi, px, static_cast<const int*>(L->s));
    std::vector<long> dest(static_cast<size_t>(A.nonZeros()), -1);
    for (int j = 0; j < n; ++j)
      for (int p = A.outerIndexPtr()[j]; p < A.outerIndexPtr()[j + 1]; ++p) {
        const int r = inv[static_cast<size_t>(A.innerIndexPtr()[p])], col = inv[static_cast<size_t>(j)];
        if (r >= col) dest[static_cast<size_t>(p)] = sn[w].position(r, col);
      }
    EXPECT_EQ(sn[w].factorize(A.valuePtr(), dest.data(), A.nonZeros()), -1) << what;
    X[w] = B;
    sn[w].solve_in_place(X[w]);
  }
  long differ = 0;
  for (size_t t = 0; t < L->nsuper; ++t) {
    const int nc = super[t + 1] - super[t], nr = pi[t + 1] - pi[t];
    for (int jj = 0; jj < nc; ++jj)
      for (int ii = jj; ii < nr; ++ii) {
        const size_t k = static_cast<size_t>(px[t] + static_cast<long>(jj) * nr + ii);
        differ += sn[0].values()[k] != sn[1].values()[k];
      }
  }
  EXPECT_TRUE((X[0].array() == X[1].array()).all()) << what;
  MatX PAP(n, n);
  const MatX Ad(A);
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) PAP(i, j) = Ad(perm[i], perm[j]);
  const MatX Xd = PAP.llt().solve(B);
  EXPECT_LT((X[1] - Xd).cwiseAbs().maxCoeff(), 1e-11 * Xd.cwiseAbs().maxCoeff()) << what;
  cholmod_free_factor(&L, &c);
  return differ;
}
}  // namespace

// The AVX-512 tiles (use_wide) compute every entry by the same chain of fused multiply-adds as
// the AVX2 ones: the factor and the solves are the same bits, on CHOLMOD's analyses of random
// patterns whose dense clusters give supernodes of 160 rows and more (16-row tiles with 8-row
// masked tails), row counts not multiples of 16 included.
TEST(SupernodalLlt, WideTilesGiveTheSameBits) {
  if (!SupernodalLlt::wide_available()) GTEST_SKIP() << "no AVX-512F on this processor";
  std::mt19937 g(24);
  cholmod_common c;
  cholmod_start(&c);
  c.print = 0;
  for (int trial = 0; trial < 4; ++trial) {
    const int n = 400 + 111 * trial;
    const SpMat A = test::random_spd(n, 2 + trial % 2, 2 + trial, 230 + 37 * trial, g);
    int tallest = 0;
    const std::string what = "trial " + std::to_string(trial);
    EXPECT_EQ(wide_vs_avx2_differ(A, c, tallest, what), 0) << what;
    EXPECT_GE(tallest, 160) << what << ": no update large enough for the 16-row tiles";
  }
  cholmod_finish(&c);
}

// At kernel level 2 every product takes the AVX-512 tiles, the small ones too (8-row masked
// tiles for the rows past the 16-row tiles and for products of fewer than 16 rows; column groups
// of 1 … 7): the same bits as the AVX2 tiles on small random patterns (supernodes of a few rows)
// and on single dense supernodes of every size from 1 to 40 columns and around the tile sizes.
TEST(SupernodalLlt, WideTilesOnSmallProductsGiveTheSameBits) {
  if (!SupernodalLlt::wide_available()) GTEST_SKIP() << "no AVX-512F on this processor";
  std::mt19937 g(26);
  cholmod_common c;
  cholmod_start(&c);
  c.print = 0;
  for (int trial = 0; trial < 10; ++trial) {
    const int n = 20 + 23 * trial;
    const SpMat A = test::random_spd(n, 1 + trial % 3, trial % 2, 4 + 3 * trial, g);
    int tallest = 0;
    const std::string what = "pattern " + std::to_string(trial) + " (n " + std::to_string(n) + ")";
    EXPECT_EQ(wide_vs_avx2_differ(A, c, tallest, what), 0) << what;
  }
  cholmod_finish(&c);
  std::vector<int> sizes(40);
  std::iota(sizes.begin(), sizes.end(), 1);
  for (int n : {47, 63, 64, 65, 71, 100, 129}) sizes.push_back(n);
  for (int n : sizes) {
    const MatX A = random_dense_spd(n, g);
    std::vector<SupernodalLlt> sn(2);
    MatX X[2];
    const MatX B = MatX::Random(n, 1 + n % 5);
    for (int w = 0; w < 2; ++w) {
      sn[w].use_wide(w == 1);
      analyze_dense(sn[w], n);
      ASSERT_EQ(factorize_dense(sn[w], A), -1) << n;
      X[w] = B;
      sn[w].solve_in_place(X[w]);
    }
    long differ = 0;
    for (int j = 0; j < n; ++j)
      for (int i = j; i < n; ++i)
        differ += sn[0].values()[static_cast<size_t>(j) * n + i] != sn[1].values()[static_cast<size_t>(j) * n + i];
    EXPECT_EQ(differ, 0) << "dense " << n;
    EXPECT_TRUE((X[0].array() == X[1].array()).all()) << "dense " << n;
  }
}

// A descendant wider than one depth chunk whose rows below land on scattered rows of its parent:
// its update is computed into scratch (overwritten by the first chunk, accumulated by the second)
// and then scattered. Natural ordering keeps the construction: columns 0 … 299 dense and coupled
// to every tenth of the last 100 columns, which are dense among themselves (two supernodes of
// 300 and 100 columns, the update 10 × 10 × 300 deep). The same bits as the AVX2 tiles.
TEST(SupernodalLlt, WideTilesOnAScatteredUpdateDeeperThanAChunk) {
  if (!SupernodalLlt::wide_available()) GTEST_SKIP() << "no AVX-512F on this processor";
  std::mt19937 g(27);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const int n = 400;
  std::vector<Triplet> t;
  auto couple = [&](int i, int j) {
    const double v = 0.01 * u(g);
    t.emplace_back(i, j, v);
    t.emplace_back(j, i, v);
  };
  for (int j = 0; j < 300; ++j)
    for (int i = j + 1; i < 300; ++i) couple(i, j);
  for (int j = 0; j < 300; ++j)
    for (int i = 305; i < n; i += 10) couple(i, j);
  for (int j = 300; j < n; ++j)
    for (int i = j + 1; i < n; ++i) couple(i, j);
  for (int i = 0; i < n; ++i) t.emplace_back(i, i, 8.0);  // diagonally dominant: SPD
  SpMat A(n, n);
  A.setFromTriplets(t.begin(), t.end());
  A.makeCompressed();
  cholmod_common c;
  cholmod_start(&c);
  c.print = 0;
  c.nmethods = 1;
  c.method[0].ordering = CHOLMOD_NATURAL;
  c.postorder = 0;
  int tallest = 0;
  EXPECT_EQ(wide_vs_avx2_differ(A, c, tallest, "scattered update"), 0);
  EXPECT_EQ(tallest, 310);  // the 300-column supernode with its 10 rows below
  cholmod_finish(&c);
}

// The wide tiles on one dense 517-column supernode: the panel updates from column 320 on are
// 256+ deep (two depth chunks) with ≥ 128 rows below, and no row count is a multiple of 16 (the
// 8-row masked tail of every wide product runs); the same bits as the AVX2 tiles, and the right
// factor.
// (A review counted the kernel's calls: 400 columns had given no product deeper than 256.)
TEST(SupernodalLlt, WideTilesOverSeveralDepthChunksGiveTheSameBits) {
  if (!SupernodalLlt::wide_available()) GTEST_SKIP() << "no AVX-512F on this processor";
  const int n = 517;
  std::mt19937 g(25);
  const MatX A = random_dense_spd(n, g);
  std::vector<SupernodalLlt> sn(2);
  MatX X[2];
  const MatX B = MatX::Random(n, 2);
  for (int w = 0; w < 2; ++w) {
    sn[w].use_wide(w == 1);
    analyze_dense(sn[w], n);
    ASSERT_EQ(factorize_dense(sn[w], A), -1);
    X[w] = B;
    sn[w].solve_in_place(X[w]);
  }
  long differ = 0;
  for (int j = 0; j < n; ++j)
    for (int i = j; i < n; ++i) differ += sn[0].values()[static_cast<size_t>(j) * n + i] != sn[1].values()[static_cast<size_t>(j) * n + i];
  EXPECT_EQ(differ, 0);
  EXPECT_TRUE((X[0].array() == X[1].array()).all());
  const MatX Xd = A.llt().solve(B);
  EXPECT_LT((X[1] - Xd).cwiseAbs().maxCoeff(), 1e-12 * Xd.cwiseAbs().maxCoeff());
}

// Shared and moved analyses: a factor that shares another's analysis factorizes to the same bits;
// a moved-from factor holds no analysis (stored() 0, no positions) until analyze() is called
// again, after which it factorizes as before.
TEST(SupernodalLlt, SharedAndMovedFromAnalyses) {
  const int n = 50;
  std::mt19937 g(26);
  const MatX A = random_dense_spd(n, g);
  auto factor = [&](SupernodalLlt& sn) { return factorize_dense(sn, A); };
  SupernodalLlt a;
  analyze_dense(a, n);
  ASSERT_EQ(factor(a), -1);
  SupernodalLlt b;
  b.share_analysis(a);
  EXPECT_EQ(b.stored(), a.stored());
  ASSERT_EQ(factor(b), -1);  // its own value map: the shared analysis is copied first
  EXPECT_EQ(b.values(), a.values());
  ASSERT_EQ(factor(a), -1);  // a's analysis is still its own
  SupernodalLlt c = std::move(a);
  EXPECT_EQ(a.stored(), 0);
  EXPECT_EQ(a.position(0, 0), -1);
  EXPECT_EQ(c.values(), b.values());
  analyze_dense(a, n);
  ASSERT_EQ(factor(a), -1);
  EXPECT_EQ(a.values(), b.values());
}
