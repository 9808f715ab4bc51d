#include "hyplan/linalg/cholmod_solver.hpp"

#include <cholmod.h>

#include <cmath>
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
    // Simplicial LL^T: at hyplan's sizes (a few hundred to a few thousand dofs) it beats the
    // supernodal path, whose BLAS calls cost more than they save (measured on the 528-dof
    // cylinder: 1.25 ms simplicial vs 1.95 ms supernodal with single-threaded OpenBLAS).
    common.supernodal = CHOLMOD_SIMPLICIAL;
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

  // The lower triangle of A as a CHOLMOD view (no copy of values when A stores only its lower
  // triangle; otherwise the lower triangle is extracted into `lower`).
  SpMat lower;
  cholmod_sparse view(const SpMat& A) {
    lower = A.triangularView<Eigen::Lower>();
    lower.makeCompressed();
    cholmod_sparse s{};
    s.nrow = static_cast<size_t>(lower.rows());
    s.ncol = static_cast<size_t>(lower.cols());
    s.nzmax = static_cast<size_t>(lower.nonZeros());
    s.p = lower.outerIndexPtr();
    s.i = lower.innerIndexPtr();
    s.nz = nullptr;
    s.x = lower.valuePtr();
    s.z = nullptr;
    s.stype = -1;  // symmetric, lower triangle stored
    s.itype = CHOLMOD_INT;
    s.xtype = CHOLMOD_REAL;
    s.dtype = CHOLMOD_DOUBLE;
    s.sorted = 1;
    s.packed = 1;
    return s;
  }

  bool same_pattern(const SpMat& lowerA) const {
    if (lowerA.rows() != n) return false;
    const int nnz = static_cast<int>(lowerA.nonZeros());
    if (static_cast<int>(pattern_inner.size()) != nnz) return false;
    for (int j = 0; j <= n; ++j)
      if (lowerA.outerIndexPtr()[j] != pattern_outer[j]) return false;
    for (int k = 0; k < nnz; ++k)
      if (lowerA.innerIndexPtr()[k] != pattern_inner[k]) return false;
    return true;
  }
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
  cholmod_sparse s = m.view(A);
  m.L = cholmod_analyze(&s, &m.common);
  HYPLAN_DEMAND(m.L != nullptr);
  m.n = static_cast<int>(A.rows());
  m.pattern_outer.assign(m.lower.outerIndexPtr(), m.lower.outerIndexPtr() + m.n + 1);
  m.pattern_inner.assign(m.lower.innerIndexPtr(), m.lower.innerIndexPtr() + m.lower.nonZeros());
}

StatusReport CholmodSolver::factorize(const SpMat& A) {
  Impl& m = *impl_;
  HYPLAN_DEMAND(m.L != nullptr);
  HYPLAN_THROW_UNLESS(A.rows() == m.n && A.cols() == m.n,
                      "CholmodSolver::factorize: expected " << m.n << "x" << m.n << ", got "
                                                            << A.rows() << "x" << A.cols());
  m.factorized = false;
  cholmod_sparse s = m.view(A);
  if (!m.same_pattern(m.lower))
    return {NumericStatus::invalid_input, "sparsity pattern differs from the analyzed one"};
  for (int k = 0; k < m.lower.nonZeros(); ++k)
    if (!std::isfinite(m.lower.valuePtr()[k]))
      return {NumericStatus::not_finite, "matrix entry " + std::to_string(k) + " is not finite"};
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
  bool need = m.L == nullptr || A.rows() != m.n;
  if (!need) {
    SpMat low = A.triangularView<Eigen::Lower>();
    low.makeCompressed();
    need = !m.same_pattern(low);
  }
  if (need) analyze(A);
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

int CholmodSolver::rows() const { return impl_->n; }
bool CholmodSolver::analyzed() const { return impl_->L != nullptr; }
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
