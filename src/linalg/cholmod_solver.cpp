#include "hyplan/linalg/cholmod_solver.hpp"

#include <cholmod.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <string>
#include <vector>

#include "hyplan/core/check.hpp"

namespace hyplan {

struct CholmodSolver::Impl {
  cholmod_common common{};
  cholmod_factor* L = nullptr;
  // solve2 workspaces: reused between calls, so repeated solves of one size do not allocate
  cholmod_dense* X = nullptr;
  cholmod_dense* Y = nullptr;
  cholmod_dense* E = nullptr;
  int n = -1;
  bool factorized = false;
  std::vector<int> pattern_outer, pattern_inner;  // lower-triangle pattern analyzed

  Impl() {
    cholmod_start(&common);
    common.print = 0;
    common.error_handler = nullptr;
    // Simplicial LL^T unless the factor is dense enough for the supernodal path to pay off
    // (CHOLMOD's flop count per nonzero of L, from the analysis). Measured with this machine's
    // reference BLAS (docs/performance.md): at paper scale simplicial wins (arm 0.94 vs 1.05 ms,
    // tissue 2.2 vs 4.3 ms; flops/nnz(L) 73 and 108), even at ×4 nodes (tissue 247), supernodal
    // wins at ×8 (tissue 429: the frame drops from ~250 to ~165 ms).
    common.supernodal = CHOLMOD_AUTO;
    common.supernodal_switch = 300;
    common.final_ll = 1;  // keep LL^T
  }
  ~Impl() {
    free_workspaces();
    if (L) cholmod_free_factor(&L, &common);
    cholmod_finish(&common);
  }
  void free_workspaces() {
    if (X) cholmod_free_dense(&X, &common);
    if (Y) cholmod_free_dense(&Y, &common);
    if (E) cholmod_free_dense(&E, &common);
  }

  // A as a CHOLMOD view without a copy: stype −1 makes CHOLMOD read the lower triangle only
  // and ignore the stored upper one, so a fully stored symmetric A is passed as it is.
  static cholmod_sparse view(const SpMat& A) {
    HYPLAN_DEMAND(A.isCompressed());
    cholmod_sparse s{};
    s.nrow = static_cast<size_t>(A.rows());
    s.ncol = static_cast<size_t>(A.cols());
    s.nzmax = static_cast<size_t>(A.nonZeros());
    s.p = const_cast<int*>(A.outerIndexPtr());
    s.i = const_cast<int*>(A.innerIndexPtr());
    s.nz = nullptr;
    s.x = const_cast<double*>(A.valuePtr());
    s.z = nullptr;
    s.stype = -1;  // symmetric, lower triangle used
    s.itype = CHOLMOD_INT;
    s.xtype = CHOLMOD_REAL;
    s.dtype = CHOLMOD_DOUBLE;
    s.sorted = 1;
    s.packed = 1;
    return s;
  }

  bool same_pattern(const SpMat& A) const {
    if (A.rows() != n || !A.isCompressed()) return false;
    const size_t nnz = static_cast<size_t>(A.nonZeros());
    return pattern_inner.size() == nnz &&
           std::memcmp(A.outerIndexPtr(), pattern_outer.data(), sizeof(int) * (n + 1)) == 0 &&
           std::memcmp(A.innerIndexPtr(), pattern_inner.data(), sizeof(int) * nnz) == 0;
  }

  // inverse_gram workspaces (grown, never shrunk)
  std::vector<double> y;
  std::vector<char> active;
  std::vector<int> reached;
  MatX C;
};

CholmodSolver::CholmodSolver() : impl_(std::make_unique<Impl>()) {}
CholmodSolver::~CholmodSolver() = default;
CholmodSolver::CholmodSolver(CholmodSolver&&) noexcept = default;
CholmodSolver& CholmodSolver::operator=(CholmodSolver&&) noexcept = default;

void CholmodSolver::analyze(const SpMat& A) {
  HYPLAN_THROW_UNLESS(A.rows() == A.cols(),
                      "CholmodSolver: expected a square matrix, got " << A.rows() << "x" << A.cols());
  Impl& m = *impl_;
  if (m.L) cholmod_free_factor(&m.L, &m.common);
  m.free_workspaces();
  m.factorized = false;
  SpMat Ac;
  const SpMat* Ap = &A;
  if (!A.isCompressed()) {
    Ac = A;
    Ac.makeCompressed();
    Ap = &Ac;
  }
  cholmod_sparse s = Impl::view(*Ap);
  m.L = cholmod_analyze(&s, &m.common);
  HYPLAN_DEMAND(m.L != nullptr);
  m.n = static_cast<int>(A.rows());
  m.pattern_outer.assign(Ap->outerIndexPtr(), Ap->outerIndexPtr() + m.n + 1);
  m.pattern_inner.assign(Ap->innerIndexPtr(), Ap->innerIndexPtr() + Ap->nonZeros());
}

StatusReport CholmodSolver::factorize(const SpMat& A) {
  Impl& m = *impl_;
  HYPLAN_DEMAND(m.L != nullptr);
  HYPLAN_THROW_UNLESS(A.rows() == m.n && A.cols() == m.n,
                      "CholmodSolver::factorize: expected " << m.n << "x" << m.n << ", got "
                                                            << A.rows() << "x" << A.cols());
  m.factorized = false;
  if (!m.same_pattern(A))
    return {NumericStatus::invalid_input, "sparsity pattern differs from the analyzed one"};
  for (Eigen::Index k = 0; k < A.nonZeros(); ++k)
    if (!std::isfinite(A.valuePtr()[k]))
      return {NumericStatus::not_finite, "matrix entry " + std::to_string(k) + " is not finite"};
  cholmod_sparse s = Impl::view(A);
  m.common.status = CHOLMOD_OK;
  cholmod_factorize(&s, m.L, &m.common);
  if (m.common.status == CHOLMOD_NOT_POSDEF || m.L->minor < m.L->n) {
    return {NumericStatus::not_spd, "matrix is not positive definite: non-positive pivot at column " +
                                        std::to_string(m.L->minor) + " of " + std::to_string(m.n)};
  }
  if (m.common.status < CHOLMOD_OK)
    return {NumericStatus::invalid_input, "CHOLMOD error " + std::to_string(m.common.status)};
  m.factorized = true;
  return {};
}

StatusReport CholmodSolver::compute(const SpMat& A) {
  Impl& m = *impl_;
  if (!A.isCompressed()) {
    SpMat Ac = A;
    Ac.makeCompressed();
    return compute(Ac);
  }
  if (m.L == nullptr || !m.same_pattern(A)) analyze(A);
  return factorize(A);
}

void CholmodSolver::solve_multi(ConstRef<MatX> B, Ref<MatX> X) {
  Impl& m = *impl_;
  HYPLAN_DEMAND(m.factorized);
  HYPLAN_DEMAND(B.rows() == m.n && X.rows() == m.n && X.cols() == B.cols());
  if (B.cols() == 0) return;
  // B must be contiguous column-major for the CHOLMOD view
  cholmod_dense b{};
  MatX Bc;
  const double* bptr = B.data();
  if (B.outerStride() != m.n) {
    Bc = B;
    bptr = Bc.data();
  }
  b.nrow = static_cast<size_t>(m.n);
  b.ncol = static_cast<size_t>(B.cols());
  b.nzmax = b.nrow * b.ncol;
  b.d = b.nrow;
  b.x = const_cast<double*>(bptr);
  b.z = nullptr;
  b.xtype = CHOLMOD_REAL;
  b.dtype = CHOLMOD_DOUBLE;
  cholmod_solve2(CHOLMOD_A, m.L, &b, nullptr, &m.X, nullptr, &m.Y, &m.E, &m.common);
  HYPLAN_DEMAND(m.X != nullptr);
  const double* xs = static_cast<const double*>(m.X->x);
  const int ld = static_cast<int>(m.X->d);
  for (Eigen::Index j = 0; j < B.cols(); ++j)
    X.col(j) = Eigen::Map<const VecX>(xs + j * ld, m.n);
}

void CholmodSolver::solve(ConstRef<VecX> b, Ref<VecX> x) {
  Eigen::Map<const MatX> B(b.data(), b.size(), 1);
  Eigen::Map<MatX> Xm(x.data(), x.size(), 1);
  solve_multi(B, Xm);
}

VecX CholmodSolver::solve(ConstRef<VecX> b) {
  VecX x(b.size());
  solve(b, x);
  return x;
}

MatX CholmodSolver::solve_matrix(ConstRef<MatX> B) {
  MatX X(B.rows(), B.cols());
  solve_multi(B, X);
  return X;
}

void CholmodSolver::inverse_gram(ConstRef<MatX> B, Ref<MatX> G) {
  Impl& m = *impl_;
  HYPLAN_DEMAND(m.factorized);
  HYPLAN_DEMAND(B.rows() == m.n && G.rows() == B.cols() && G.cols() == B.cols());
  const int n = m.n, nc = static_cast<int>(B.cols());
  if (nc == 0) return;
  if (m.L->is_super) {
    // supernodal factor: Y = L⁻¹ (P B) by two CHOLMOD solves, G = YᵀY
    m.C = B;
    cholmod_dense b{};
    b.nrow = static_cast<size_t>(n);
    b.ncol = static_cast<size_t>(nc);
    b.nzmax = b.nrow * b.ncol;
    b.d = b.nrow;
    b.x = m.C.data();
    b.xtype = CHOLMOD_REAL;
    b.dtype = CHOLMOD_DOUBLE;
    cholmod_dense* PB = nullptr;
    cholmod_solve2(CHOLMOD_P, m.L, &b, nullptr, &PB, nullptr, &m.Y, &m.E, &m.common);
    HYPLAN_DEMAND(PB != nullptr);
    cholmod_solve2(CHOLMOD_L, m.L, PB, nullptr, &m.X, nullptr, &m.Y, &m.E, &m.common);
    cholmod_free_dense(&PB, &m.common);
    HYPLAN_DEMAND(m.X != nullptr);
    const Eigen::Map<const MatX, 0, Eigen::OuterStride<>> Y(static_cast<const double*>(m.X->x), n, nc,
                                                            Eigen::OuterStride<>(static_cast<Eigen::Index>(m.X->d)));
    G.noalias() = Y.transpose() * Y;
    return;
  }
  HYPLAN_DEMAND(m.L->is_ll);
  const int* Lp = static_cast<const int*>(m.L->p);
  const int* Li = static_cast<const int*>(m.L->i);
  const int* Lnz = static_cast<const int*>(m.L->nz);
  const double* Lx = static_cast<const double*>(m.L->x);
  const int* perm = static_cast<const int*>(m.L->Perm);
  // Y = P B, row-major so that one row of L's column update is a contiguous axpy
  m.y.resize(static_cast<size_t>(n) * nc);
  m.active.assign(n, 0);
  m.reached.clear();
  using RowMat = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  Eigen::Map<RowMat> Y(m.y.data(), n, nc);
  for (int k = 0; k < n; ++k) {
    const int src = perm ? perm[k] : k;
    Y.row(k) = B.row(src);
    m.active[k] = Y.row(k).cwiseAbs().maxCoeff() > 0;
  }
  // forward substitution L Y = P B; rows the right-hand sides never reach stay zero and are skipped
  for (int j = 0; j < n; ++j) {
    if (!m.active[j]) continue;
    m.reached.push_back(j);
    const int p0 = Lp[j];
    Y.row(j) /= Lx[p0];
    for (int p = p0 + 1; p < p0 + Lnz[j]; ++p) {
      const int i = Li[p];
      Y.row(i) -= Lx[p] * Y.row(j);
      m.active[i] = 1;
    }
  }
  const int nr = static_cast<int>(m.reached.size());
  m.C.resize(nr, nc);
  for (int a = 0; a < nr; ++a) m.C.row(a) = Y.row(m.reached[a]);
  G.noalias() = m.C.transpose() * m.C;
}

int CholmodSolver::rows() const { return impl_->n; }
bool CholmodSolver::analyzed() const { return impl_->L != nullptr; }
bool CholmodSolver::supernodal() const { return impl_->L && impl_->L->is_super; }
bool CholmodSolver::factorized() const { return impl_->factorized; }
long CholmodSolver::factor_nonzeros() const {
  const Impl& m = *impl_;
  if (!m.L || !m.factorized) return 0;
  if (m.L->is_super) return static_cast<long>(m.L->xsize);
  const int* nz = static_cast<const int*>(m.L->nz);
  long s = 0;
  for (size_t j = 0; j < m.L->n; ++j) s += nz[j];
  return s;
}

}  // namespace hyplan
