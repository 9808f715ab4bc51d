#include "hyplan/linalg/cholmod_solver.hpp"

#include <cholmod.h>
#include <dlfcn.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <atomic>
#include <mutex>
#include <string>
#include <vector>

#include "hyplan/core/check.hpp"
#include "hyplan/linalg/supernodal_llt.hpp"

namespace hyplan {

namespace {

// Which BLAS CHOLMOD's supernodal kernels call: the library that dgemm_ resolves to in this
// process (the system's libblas.so.3 alternative — reference BLAS, OpenBLAS, BLIS, MKL — or a
// preloaded one), named by the symbols that library exports besides the BLAS ones.
std::string detect_blas() {
  void* dgemm = dlsym(RTLD_DEFAULT, "dgemm_");
  Dl_info info{};
  if (!dgemm || !dladdr(dgemm, &info) || !info.dli_fname) return "unknown (no dgemm_ loaded)";
  const std::string file = info.dli_fname;
  void* lib = dlopen(info.dli_fname, RTLD_LAZY | RTLD_NOLOAD);
  std::string name = "reference (or unrecognised)";
  if (lib) {
    using ConfigFn = char* (*)();
    if (void* f = dlsym(lib, "openblas_get_config"))
      name = std::string("OpenBLAS (") + reinterpret_cast<ConfigFn>(f)() + ")";
    else if (dlsym(lib, "bli_info_get_version_str"))
      name = "BLIS";
    else if (dlsym(lib, "MKL_Get_Version"))
      name = "MKL";
    dlclose(lib);
  }
  return name + ", " + file;
}

// METIS (behind CHOLMOD's nested dissection) draws its random numbers from the C library's
// process-wide rand() and reseeds it (srand(4321)) at every call: one analysis alone is
// deterministic, two in parallel threads interleave that one stream and their orderings depend on
// the timing (a `hyplan sweep -j 4` of identical refined variants gave different plans). All
// analyses of the process therefore run one at a time. (A side effect to know about: every
// analysis reseeds rand().)
std::mutex& analysis_mutex() {
  static std::mutex m;
  return m;
}

const std::string& blas_in_use() {
  static const std::string name = detect_blas();
  return name;
}

// G = YᵀY entry by entry (column dot products): no product temporary or blocking buffer on the heap
template <class M>
void gram(const M& Y, Ref<MatX> G) {
  const Eigen::Index nc = Y.cols();
  for (Eigen::Index j = 0; j < nc; ++j)
    for (Eigen::Index i = j; i < nc; ++i) G(i, j) = G(j, i) = Y.col(i).dot(Y.col(j));
}

// the name of a fill-reducing ordering CHOLMOD chose (cholmod_factor::ordering)
const char* ordering_name(int ordering) {
  switch (ordering) {
    case CHOLMOD_NATURAL: return "natural";
    case CHOLMOD_GIVEN: return "given";
    case CHOLMOD_AMD: return "amd";
    case CHOLMOD_METIS: return "metis";
    case CHOLMOD_NESDIS: return "nested dissection";
    case CHOLMOD_COLAMD: return "colamd";
    case CHOLMOD_POSTORDERED: return "postordered";
    default: return "unknown";
  }
}

// factor ids: one counter for every solver in the process, so an id never recurs
long next_factor_id() {
  static std::atomic<long> last{0};
  return ++last;
}

}  // namespace

struct CholmodSolver::Impl {
  cholmod_common common{};
  cholmod_factor* L = nullptr;
  // solve2 workspaces: reused between calls, so repeated solves of one size do not allocate
  // (one set for single right-hand sides, one for blocks: cholmod_solve2 reallocates its
  // workspaces whenever the column count changes)
  cholmod_dense* X = nullptr;
  cholmod_dense* Y = nullptr;
  cholmod_dense* E = nullptr;
  cholmod_dense* X1 = nullptr;
  cholmod_dense* Y1 = nullptr;
  cholmod_dense* E1 = nullptr;
  int n = -1;
  bool factorized = false;
  long factor_id = 0;  // factor_id(): of the last factorize() call, unique in the process (0: none)
  // columns of the forward solve Y = L⁻¹ P B kept by the last inverse_gram(_rows) (C, reached)
  // for the current factor; −1: none (any factorization or analysis drops it)
  Eigen::Index kept_cols = -1;
  std::vector<int> pattern_outer, pattern_inner;  // pattern of A as given to analyze()
  // The factor is of S = P A Pᵀ, stored here as one triangle and handed to CHOLMOD with the
  // natural ordering: cholmod_factorize then reads S in place (simplicial: the upper triangle,
  // supernodal: the lower one) instead of building a permuted transpose of A per call, which
  // was the factorization's only heap allocation. perm[k] = row of A that is row k of S.
  std::vector<int> perm;
  std::vector<int> pinv;  // pinv[perm[k]] = k
  std::vector<int> s_outer, s_inner, slot;  // slot[k]: index in S of A's k-th entry, −1: unused
  std::vector<double> s_values;
  int s_stype = 0;
  std::vector<int> last;  // rows to eliminate last (CAMD constraint set 1)
  bool last_applied = false;
  std::string ordering;  // of the last analysis (ordering())
  static constexpr double kLastFlopRatio = 1.05;
  MatX Bp, Bp1;  // permuted right-hand sides (blocks, single columns)
  // FactorKernel::supernodal: the numeric factor is sn's (L then holds CHOLMOD's symbolic
  // supernodal analysis only); sn's value map sends A's lower-triangle entries to their places
  FactorKernel kernel = FactorKernel::supernodal;
  SupernodalLlt sn;
  bool own() const { return kernel == FactorKernel::supernodal; }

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
    // The same switch serves an optimized BLAS: with OpenBLAS 0.3.21 (serial) the supernodal
    // path is no faster at paper scale in the frame loop (tissue factorization 6.6 against 3.1 ms
    // simplicial) and equal at ×4 nodes; it halves the ×8 tissue factorization (218 → 106 ms).
    common.supernodal_switch = 300;
    common.final_ll = 1;  // keep LL^T
    // Fill-reducing ordering: the better (fewer nonzeros in L) of AMD and CHOLMOD's nested
    // dissection (METIS separators). On the tissue grids nested dissection saves 2 % of the
    // factorization flops at paper scale, 24 % at ×2 and 38 % at ×8 nodes; on the arm AMD stays
    // (docs/performance.md). Both are deterministic as long as analyses do not overlap
    // (analysis_mutex); the analysis runs once per pattern.
    common.nmethods = 2;
    common.method[0].ordering = CHOLMOD_AMD;
    common.method[1].ordering = CHOLMOD_NESDIS;
  }
  ~Impl() {
    free_workspaces();
    if (L) cholmod_free_factor(&L, &common);
    cholmod_finish(&common);
  }
  // a numeric factorization starts: the old factor and kept forward solve are gone, a new id
  void new_factor() {
    factorized = false;
    kept_cols = -1;
    factor_id = next_factor_id();
  }
  // drop the analysis and factor
  void forget() {
    if (!L) return;
    cholmod_free_factor(&L, &common);
    free_workspaces();
    factorized = false;
    kept_cols = -1;
    pattern_outer.clear();
    pattern_inner.clear();
    perm.clear();
    pinv.clear();
    last_applied = false;
    ordering.clear();
  }
  void free_workspaces() {
    for (cholmod_dense** d : {&X, &Y, &E, &X1, &Y1, &E1})
      if (*d) cholmod_free_dense(d, &common);
  }

  // A CSC matrix as a CHOLMOD view without a copy (int indices, real values, sorted, packed).
  static cholmod_sparse sparse_view(int n, size_t nnz, const int* p, const int* i, const double* x,
                                    int stype) {
    cholmod_sparse v{};
    v.nrow = v.ncol = static_cast<size_t>(n);
    v.nzmax = nnz;
    v.p = const_cast<int*>(p);
    v.i = const_cast<int*>(i);
    v.x = const_cast<double*>(x);
    v.stype = stype;
    v.itype = CHOLMOD_INT;
    v.xtype = CHOLMOD_REAL;
    v.dtype = CHOLMOD_DOUBLE;
    v.sorted = 1;
    v.packed = 1;
    return v;
  }

  // A itself: stype −1 makes CHOLMOD read the lower triangle only and ignore the stored upper
  // one, so a fully stored symmetric A is passed as it is.
  static cholmod_sparse view(const SpMat& A) {
    HYPLAN_DEMAND(A.isCompressed() && A.rows() == A.cols());
    return sparse_view(static_cast<int>(A.rows()), static_cast<size_t>(A.nonZeros()),
                       A.outerIndexPtr(), A.innerIndexPtr(), A.valuePtr(), -1);
  }

  // S = P A Pᵀ in the triangle the factorization path reads in place
  cholmod_sparse view_s() {
    return sparse_view(n, s_inner.size(), s_outer.data(), s_inner.data(), s_values.data(), s_stype);
  }

  // cholmod_analyze with one ordering method, no postorder (it could move rows the ordering put
  // last, or reorder a given permutation) and the given supernodal choice; Common is restored.
  cholmod_factor* analyze_ordered(cholmod_sparse* A, int ordering, int* user_perm, int supernodal) {
    const int nmethods = common.nmethods, ordering0 = common.method[0].ordering;
    const int postorder0 = common.postorder, supernodal0 = common.supernodal;
    common.nmethods = 1;
    common.method[0].ordering = ordering;
    common.postorder = 0;
    common.supernodal = supernodal;
    cholmod_factor* F = cholmod_analyze_p(A, user_perm, nullptr, 0, &common);
    common.nmethods = nmethods;
    common.method[0].ordering = ordering0;
    common.postorder = postorder0;
    common.supernodal = supernodal0;
    return F;
  }

  // The solve workspaces and permuted right-hand side for nc columns (two sets: cholmod_solve2
  // reallocates its workspaces whenever the column count changes).
  struct SolveSet {
    cholmod_dense **X, **Y, **E;
    MatX* Bp;
  };
  SolveSet solve_set(Eigen::Index nc) {
    return nc == 1 ? SolveSet{&X1, &Y1, &E1, &Bp1} : SolveSet{&X, &Y, &E, &Bp};
  }
  // The simplicial solve asks for its workspace Y as max(4, ncol) × n but leaves it labelled with
  // the column count it last used (1 × n for one right-hand side), so the next call would free and
  // reallocate it. Restore the label before each cholmod_solve2; the storage is the one it allocated.
  void relabel_workspace(const SolveSet& set, Eigen::Index nc) {
    cholmod_dense* Yw = *set.Y;
    if (L->is_super || Yw == nullptr) return;
    const size_t nr = std::max<size_t>(4, static_cast<size_t>(nc));
    if (Yw->nzmax >= nr * static_cast<size_t>(n)) {
      Yw->nrow = nr;
      Yw->ncol = static_cast<size_t>(n);
      Yw->d = nr;
    }
  }
  // v := L⁻¹ v (sys CHOLMOD_L) or L⁻ᵀ v (CHOLMOD_Lt) for n values in the factor's order, by
  // CHOLMOD on its LLᵀ factor with the single-column workspaces
  void triangular_solve(int sys, double* v) {
    const SolveSet set = solve_set(1);
    cholmod_dense bd{};
    bd.nrow = static_cast<size_t>(n);
    bd.ncol = 1;
    bd.nzmax = bd.nrow;
    bd.d = bd.nrow;
    bd.x = v;
    bd.xtype = CHOLMOD_REAL;
    bd.dtype = CHOLMOD_DOUBLE;
    HYPLAN_DEMAND(L->is_ll);
    relabel_workspace(set, 1);
    cholmod_solve2(sys, L, &bd, nullptr, set.X, nullptr, set.Y, set.E, &common);
    HYPLAN_DEMAND(*set.X != nullptr);
    const double* xs = static_cast<const double*>((*set.X)->x);
    std::copy(xs, xs + n, v);
  }
  // P B into the set's buffer
  MatX& permute(ConstRef<MatX> B, const SolveSet& ws) {
    MatX& Bp = *ws.Bp;
    Bp.resize(n, B.cols());
    for (int k = 0; k < n; ++k) Bp.row(k) = B.row(perm[k]);
    return Bp;
  }
  // P B into the set's buffer, as a CHOLMOD dense view
  cholmod_dense permuted_rhs(ConstRef<MatX> B, const SolveSet& ws) {
    MatX& Bp = permute(B, ws);
    cholmod_dense b{};
    b.nrow = static_cast<size_t>(n);
    b.ncol = static_cast<size_t>(B.cols());
    b.nzmax = b.nrow * b.ncol;
    b.d = b.nrow;
    b.x = Bp.data();
    b.xtype = CHOLMOD_REAL;
    b.dtype = CHOLMOD_DOUBLE;
    return b;
  }

  // The triangle of S = P A Pᵀ (from A's lower triangle) and the slot of every entry of A.
  void build_permuted(const SpMat& A) {
    std::vector<int> pinv(n);
    for (int k = 0; k < n; ++k) pinv[perm[k]] = k;
    const int* Ap = A.outerIndexPtr();
    const int* Ai = A.innerIndexPtr();
    const int nnz = static_cast<int>(A.nonZeros());
    // column and row of each entry in S (−1 for A's upper triangle)
    std::vector<int> col(nnz, -1), row(nnz, -1);
    s_outer.assign(n + 1, 0);
    for (int j = 0; j < n; ++j)
      for (int p = Ap[j]; p < Ap[j + 1]; ++p) {
        if (Ai[p] < j) continue;
        const int a = pinv[Ai[p]], b = pinv[j];
        // simplicial (stype +1) keeps the upper triangle, supernodal (−1) the lower one
        const int lo = std::min(a, b), hi = std::max(a, b);
        row[p] = s_stype > 0 ? lo : hi;
        col[p] = s_stype > 0 ? hi : lo;
        ++s_outer[col[p] + 1];
      }
    for (int j = 0; j < n; ++j) s_outer[j + 1] += s_outer[j];
    // rows sorted within each column: fill column by column in increasing row order
    std::vector<std::vector<std::pair<int, int>>> cols(n);
    for (int p = 0; p < nnz; ++p)
      if (col[p] >= 0) cols[col[p]].emplace_back(row[p], p);
    s_inner.assign(s_outer[n], 0);
    slot.assign(nnz, -1);
    for (int j = 0; j < n; ++j) {
      std::sort(cols[j].begin(), cols[j].end());
      int q = s_outer[j];
      for (const auto& [r, p] : cols[j]) {
        s_inner[q] = r;
        slot[p] = q++;
      }
    }
    s_values.assign(s_outer[n], 0.0);
  }

  void scatter_values(const SpMat& A) {
    const double* v = A.valuePtr();
    const int nnz = static_cast<int>(slot.size());
    for (int p = 0; p < nnz; ++p)
      if (slot[p] >= 0) s_values[slot[p]] = v[p];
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
  MatX B_full;  // inverse_gram_rows with CHOLMOD's kernel
  // C := the rows `reached` of the forward solve Y (kept for gram_rhs_*), G = YᵀY over them
  template <class MY>
  void keep_reached(const MY& Y, Ref<MatX> G) {
    const int nr = static_cast<int>(reached.size());
    const Eigen::Index nc = Y.cols();
    // grown, never shrunk: frames whose right-hand sides vary in number allocate only for a new
    // largest one (gram_rhs_* read the top-left nr × nc block)
    if (C.rows() != n || C.cols() < nc) C.resize(n, std::max<Eigen::Index>(nc, C.rows() == n ? C.cols() : 0));
    for (int a = 0; a < nr; ++a) C.row(a).head(nc) = Y.row(reached[a]);
    gram(C.topLeftCorner(nr, nc), G);
  }
  VecX g_tmp;   // gram_rhs_* scratch
  std::vector<int> prows;  // inverse_gram_rows: the given rows in the factor's order
};

CholmodSolver::CholmodSolver() : impl_(std::make_unique<Impl>()) {}
CholmodSolver::~CholmodSolver() = default;
CholmodSolver::CholmodSolver(CholmodSolver&&) noexcept = default;
CholmodSolver& CholmodSolver::operator=(CholmodSolver&&) noexcept = default;

void CholmodSolver::analyze(const SpMat& A) {
  HYPLAN_THROW_UNLESS(A.rows() == A.cols(),
                      "CholmodSolver: expected a square matrix, got " << A.rows() << "x" << A.cols());
  HYPLAN_THROW_UNLESS(A.rows() > 0, "CholmodSolver: expected a non-empty matrix, got 0x0");
  const std::lock_guard<std::mutex> lock(analysis_mutex());
  Impl& m = *impl_;
  if (m.L) cholmod_free_factor(&m.L, &m.common);
  m.free_workspaces();
  m.factorized = false;
  m.kept_cols = -1;
  SpMat Ac;
  const SpMat* Ap = &A;
  if (!A.isCompressed()) {
    Ac = A;
    Ac.makeCompressed();
    Ap = &Ac;
  }
  m.n = static_cast<int>(A.rows());
  // 1. the fill-reducing ordering (CHOLMOD's default methods, or CAMD with the rows to eliminate
  //    last in the second set) and the simplicial/supernodal choice
  cholmod_sparse s = Impl::view(*Ap);
  cholmod_factor* L0 = cholmod_analyze(&s, &m.common);
  HYPLAN_DEMAND(L0 != nullptr);
  m.last_applied = false;
  if (!m.last.empty()) {
    // The constrained ordering is a preference: it is kept only while its factorization costs at
    // most kLastFlopRatio times the unconstrained one's (CHOLMOD's pick of AMD or nested
    // dissection, by nnz(L)). Kept at paper scale; on refined grids the rows to put last are no
    // separator and the fill grows by 10–20 %, more than the triangular solves save
    // (docs/performance.md).
    const double fl_free = m.common.fl;
    std::vector<int> cmember(m.n, 0), user_perm(m.n);
    for (int r : m.last) {
      if (r >= m.n) {
        cholmod_free_factor(&L0, &m.common);
        HYPLAN_THROW_UNLESS(false, "CholmodSolver: row " << r << " to eliminate last is outside the "
                                                         << m.n << "x" << m.n << " matrix");
      }
      cmember[r] = 1;
    }
    const int ok = cholmod_camd(&s, nullptr, 0, cmember.data(), user_perm.data(), &m.common);
    HYPLAN_DEMAND(ok);
    cholmod_factor* Lc = m.analyze_ordered(&s, CHOLMOD_GIVEN, user_perm.data(), m.common.supernodal);
    HYPLAN_DEMAND(Lc != nullptr);
    double fl_last = m.common.fl;
    m.ordering = "camd, rows last";
    // The other rows-last candidate: the matrix's own order with the rows to eliminate last moved
    // to the end. A mesh numbered along its length (the cylinder, ring after ring) is then a band,
    // which the minimum-degree orderings do not find: the ×8 arm's factorization costs 18.0 Mflop
    // so against CAMD's 26.2 (docs/performance.md). The cheaper of the two is the candidate.
    std::vector<int> own;
    own.reserve(static_cast<size_t>(m.n));
    for (int r = 0; r < m.n; ++r)
      if (!cmember[r]) own.push_back(r);
    for (int r = 0; r < m.n; ++r)
      if (cmember[r]) own.push_back(r);
    cholmod_factor* Ln = m.analyze_ordered(&s, CHOLMOD_GIVEN, own.data(), m.common.supernodal);
    HYPLAN_DEMAND(Ln != nullptr);
    if (m.common.fl < fl_last) {
      cholmod_free_factor(&Lc, &m.common);
      Lc = Ln;
      fl_last = m.common.fl;
      m.ordering = "own order, rows last";
    } else {
      cholmod_free_factor(&Ln, &m.common);
    }
    if (fl_last <= Impl::kLastFlopRatio * fl_free) {
      cholmod_free_factor(&L0, &m.common);
      L0 = Lc;
      m.last_applied = true;
    } else {
      cholmod_free_factor(&Lc, &m.common);
    }
  }
  if (!m.last_applied) m.ordering = ordering_name(L0->ordering);
  HYPLAN_DEMAND(L0 != nullptr);
  const bool super = m.own() || L0->is_super;
  m.perm.assign(static_cast<const int*>(L0->Perm), static_cast<const int*>(L0->Perm) + m.n);
  m.pinv.assign(m.n, 0);
  for (int k = 0; k < m.n; ++k) m.pinv[m.perm[k]] = k;
  cholmod_free_factor(&L0, &m.common);
  // 2. S = P A Pᵀ, analyzed once more with the natural ordering (P is already a postordered
  //    fill-reducing ordering, so the symbolic factor is the same as the first one's)
  m.s_stype = super ? -1 : 1;
  m.build_permuted(*Ap);
  cholmod_sparse sv = m.view_s();
  m.L = m.analyze_ordered(&sv, CHOLMOD_NATURAL, nullptr, super ? CHOLMOD_SUPERNODAL : CHOLMOD_SIMPLICIAL);
  HYPLAN_DEMAND(m.L != nullptr && m.L->ordering == CHOLMOD_NATURAL);
  if (m.own()) {
    // hyplan's kernel on CHOLMOD's supernodal analysis of S; each entry of A's lower triangle
    // goes straight to its place in the factor
    HYPLAN_DEMAND(m.L->is_super && m.L->itype == CHOLMOD_INT);
    m.sn.analyze(m.n, static_cast<int>(m.L->nsuper), static_cast<const int*>(m.L->super),
                 static_cast<const int*>(m.L->pi), static_cast<const int*>(m.L->px),
                 static_cast<const int*>(m.L->s));
    std::vector<long> s_dest(m.s_inner.size(), -1);
    for (int j = 0; j < m.n; ++j)
      for (int q = m.s_outer[j]; q < m.s_outer[j + 1]; ++q) {
        s_dest[q] = m.sn.position(m.s_inner[q], j);  // S's lower triangle: row ≥ column
        HYPLAN_DEMAND(s_dest[q] >= 0);
      }
    std::vector<long> dest(m.slot.size(), -1);  // A's k-th entry → its place in the factor
    for (size_t p = 0; p < m.slot.size(); ++p)
      if (m.slot[p] >= 0) dest[p] = s_dest[m.slot[p]];
    m.sn.set_value_map(dest.data(), static_cast<long>(dest.size()));
    m.reached.reserve(m.n);
  }
  m.pattern_outer.assign(Ap->outerIndexPtr(), Ap->outerIndexPtr() + m.n + 1);
  m.pattern_inner.assign(Ap->innerIndexPtr(), Ap->innerIndexPtr() + Ap->nonZeros());
}

bool CholmodSolver::copy_analysis(const CholmodSolver& other) {
  const Impl& o = *other.impl_;
  Impl& m = *impl_;
  if (&o == &m || o.L == nullptr || o.last != m.last || o.kernel != m.kernel) return false;
  cholmod_factor* L = cholmod_copy_factor(o.L, &m.common);
  HYPLAN_DEMAND(L != nullptr);
  m.forget();
  m.L = L;
  m.factorized = false;
  m.kept_cols = -1;
  m.factor_id = 0;
  // everything analyze() sets (the rest is scratch that grows on use)
  m.n = o.n;
  m.last_applied = o.last_applied;
  m.ordering = o.ordering;
  m.perm = o.perm;
  m.pinv = o.pinv;
  m.s_stype = o.s_stype;
  m.s_outer = o.s_outer;
  m.s_inner = o.s_inner;
  m.slot = o.slot;
  m.s_values = o.s_values;
  m.sn.share_analysis(o.sn);
  m.reached.reserve(static_cast<size_t>(m.n));
  m.pattern_outer = o.pattern_outer;
  m.pattern_inner = o.pattern_inner;
  return true;
}

void CholmodSolver::set_eliminate_last(std::vector<int> rows) {
  std::sort(rows.begin(), rows.end());
  rows.erase(std::unique(rows.begin(), rows.end()), rows.end());
  for (int r : rows)
    HYPLAN_THROW_UNLESS(r >= 0, "CholmodSolver: row " << r << " to eliminate last is negative");
  Impl& m = *impl_;
  if (rows == m.last) return;
  m.last = std::move(rows);
  m.forget();  // analyzed for another ordering: compute() analyzes again
}

void CholmodSolver::set_kernel(FactorKernel kernel) {
  Impl& m = *impl_;
  if (kernel == m.kernel) return;
  m.kernel = kernel;
  m.forget();  // analyzed for the other kernel: compute() analyzes again
}

FactorKernel CholmodSolver::kernel() const { return impl_->kernel; }

std::string CholmodSolver::kernel_name() const {
  if (!impl_->own()) return "cholmod";
  if (!impl_->sn.uses_simd()) return "hyplan supernodal (portable)";
  return impl_->sn.uses_wide() ? "hyplan supernodal (avx2+fma, avx512f tiles)" : "hyplan supernodal (avx2+fma)";
}

StatusReport CholmodSolver::factorize(const SpMat& A) {
  Impl& m = *impl_;
  HYPLAN_DEMAND(m.L != nullptr);
  HYPLAN_THROW_UNLESS(A.rows() == m.n && A.cols() == m.n,
                      "CholmodSolver::factorize: expected " << m.n << "x" << m.n << ", got "
                                                            << A.rows() << "x" << A.cols());
  m.new_factor();
  if (!m.same_pattern(A))
    return {NumericStatus::invalid_input, "sparsity pattern differs from the analyzed one"};
  return factorize_analyzed(A);
}

StatusReport CholmodSolver::factorize_analyzed(const SpMat& A, double* forward) {
  Impl& m = *impl_;
  // the first value of the lower triangle that is NaN or infinite, as a status (ok if none)
  auto not_finite = [&A]() -> StatusReport {
    for (int j = 0; j < A.outerSize(); ++j)
      for (int p = A.outerIndexPtr()[j]; p < A.outerIndexPtr()[j + 1]; ++p)
        if (A.innerIndexPtr()[p] >= j && !std::isfinite(A.valuePtr()[p]))
          return {NumericStatus::not_finite, "matrix entry " + std::to_string(p) + " (row " +
                                                 std::to_string(A.innerIndexPtr()[p]) + ", column " +
                                                 std::to_string(j) + ") is not finite"};
    return {};
  };
  // a pivot that is not a positive number, at elimination step k (row/column perm[k] of A)
  auto not_spd = [&m](size_t k) -> StatusReport {
    return {NumericStatus::not_spd, "matrix is not positive definite: non-positive pivot at row/column " +
                                        std::to_string(m.perm[k]) + " of " + std::to_string(m.n) +
                                        " (elimination step " + std::to_string(k) + ")"};
  };
  if (m.own()) {
    // No separate pass over A for non-finite values: every value of the lower triangle enters the
    // factor, and a NaN or infinite entry L(r, j) makes the pivot of row r (A(r, r) − Σ_k L(r, k)²)
    // NaN or −∞, which the kernel rejects — so a factorization that succeeds had finite values,
    // and a failed one is looked at for them before it is called not positive definite.
    const int info = m.sn.factorize(A.valuePtr(), forward);
    if (info >= 0) {
      StatusReport bad = not_finite();
      return bad.ok() ? not_spd(static_cast<size_t>(info)) : bad;
    }
    m.factorized = true;
    return {};
  }
  // CHOLMOD's kernel (the reference path): looked at first — one vectorized pass, the loop that
  // names the entry only when something is not finite
  if (!Eigen::Map<const VecX>(A.valuePtr(), A.nonZeros()).allFinite())
    if (StatusReport bad = not_finite(); !bad.ok()) return bad;
  m.scatter_values(A);
  cholmod_sparse s = m.view_s();
  m.common.status = CHOLMOD_OK;
  cholmod_factorize(&s, m.L, &m.common);
  if (m.common.status == CHOLMOD_NOT_POSDEF || m.L->minor < m.L->n)
    return not_spd(std::min<size_t>(m.L->minor, static_cast<size_t>(m.n) - 1));
  if (m.common.status < CHOLMOD_OK)
    return {NumericStatus::invalid_input, "CHOLMOD error " + std::to_string(m.common.status)};
  // CHOLMOD's pivot test (≤ 0) lets a NaN through (an overflowing update of a finite but
  // indefinite matrix): the diagonal must be positive numbers
  const double* Lx = static_cast<const double*>(m.L->x);
  if (m.L->is_super) {
    const int* super = static_cast<const int*>(m.L->super);
    const int* pi = static_cast<const int*>(m.L->pi);
    const int* px = static_cast<const int*>(m.L->px);
    for (size_t t = 0; t < m.L->nsuper; ++t) {
      const int nr = pi[t + 1] - pi[t];
      for (int j = 0; j < super[t + 1] - super[t]; ++j) {
        const double d = Lx[px[t] + static_cast<long>(j) * nr + j];
        if (!(d > 0.0) || !std::isfinite(d)) return not_spd(static_cast<size_t>(super[t] + j));
      }
    }
  } else {
    const int* Lp = static_cast<const int*>(m.L->p);
    for (int j = 0; j < m.n; ++j)
      if (!(Lx[Lp[j]] > 0.0) || !std::isfinite(Lx[Lp[j]])) return not_spd(static_cast<size_t>(j));
  }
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
  m.new_factor();
  return factorize_analyzed(A);  // (the pattern is the analyzed one)
}

StatusReport CholmodSolver::compute(const SpMat& A, ConstRef<VecX> b, VecX& z) {
  Impl& m = *impl_;
  HYPLAN_THROW_UNLESS(b.size() == A.rows(), "CholmodSolver::compute: right-hand side of " << b.size()
                                                << " values for a " << A.rows() << "-row matrix");
  HYPLAN_DEMAND(b.data() != z.data());  // the permutation is applied while copying
  if (!m.own() || !A.isCompressed()) {
    StatusReport st = compute(A);
    if (st.ok()) lower_solve(b, z);
    return st;
  }
  if (m.L == nullptr || !m.same_pattern(A)) analyze(A);
  m.new_factor();
  z.resize(m.n);
  for (int k = 0; k < m.n; ++k) z(k) = b(m.perm[k]);
  return factorize_analyzed(A, z.data());
}

void CholmodSolver::solve_multi(ConstRef<MatX> B, Ref<MatX> X) {
  Impl& m = *impl_;
  HYPLAN_DEMAND(m.factorized);
  HYPLAN_DEMAND(B.rows() == m.n && X.rows() == m.n && X.cols() == B.cols());
  const Eigen::Index nc = B.cols();
  if (nc == 0) return;
  // S x' = P b with x = Pᵀ x' (the factor is of S = P A Pᵀ)
  const Impl::SolveSet set = m.solve_set(nc);
  if (m.own()) {
    MatX& Bp = m.permute(B, set);
    m.sn.solve_in_place(Bp);
    for (int k = 0; k < m.n; ++k) X.row(m.perm[k]) = Bp.row(k);
    return;
  }
  cholmod_dense b = m.permuted_rhs(B, set);
  m.relabel_workspace(set, nc);
  cholmod_solve2(CHOLMOD_A, m.L, &b, nullptr, set.X, nullptr, set.Y, set.E, &m.common);
  HYPLAN_DEMAND(*set.X != nullptr);
  const double* xs = static_cast<const double*>((*set.X)->x);
  const Eigen::Index ld = static_cast<Eigen::Index>((*set.X)->d);
  for (int k = 0; k < m.n; ++k)
    for (Eigen::Index j = 0; j < nc; ++j) X(m.perm[k], j) = xs[k + j * ld];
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
  m.kept_cols = -1;
  if (nc == 0) return;
  m.kept_cols = nc;  // every path below keeps Y in C and reached
  if (m.own()) {
    // Y = L⁻¹ (P B) through the supernodes the right-hand sides reach, G = YᵀY over their rows
    MatX& Y = m.permute(B, m.solve_set(nc));
    m.sn.forward_in_place(Y, m.reached);
    m.keep_reached(Y, G);
    return;
  }
  if (m.L->is_super) {
    // supernodal factor: Y = L⁻¹ (P B) by one CHOLMOD solve, G = YᵀY
    const Impl::SolveSet set = m.solve_set(nc);
    cholmod_dense b = m.permuted_rhs(B, set);
    cholmod_solve2(CHOLMOD_L, m.L, &b, nullptr, set.X, nullptr, set.Y, set.E, &m.common);
    HYPLAN_DEMAND(*set.X != nullptr);
    const Eigen::Map<const MatX, 0, Eigen::OuterStride<>> Y(static_cast<const double*>((*set.X)->x), n, nc,
                                                            Eigen::OuterStride<>(static_cast<Eigen::Index>((*set.X)->d)));
    gram(Y, G);
    m.C = Y;  // kept for the gram_rhs_* products: every row reached
    m.reached.resize(static_cast<size_t>(n));
    for (int k = 0; k < n; ++k) m.reached[static_cast<size_t>(k)] = k;
    return;
  }
  HYPLAN_DEMAND(m.L->is_ll);
  const int* Lp = static_cast<const int*>(m.L->p);
  const int* Li = static_cast<const int*>(m.L->i);
  const int* Lnz = static_cast<const int*>(m.L->nz);
  const double* Lx = static_cast<const double*>(m.L->x);
  const int* perm = m.perm.data();
  // Y = P B, row-major so that one row of L's column update is a contiguous axpy
  m.y.resize(static_cast<size_t>(n) * nc);
  m.active.assign(n, 0);
  m.reached.clear();
  m.reached.reserve(n);
  using RowMat = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  Eigen::Map<RowMat> Y(m.y.data(), n, nc);
  for (int k = 0; k < n; ++k) {
    Y.row(k) = B.row(perm[k]);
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
  m.keep_reached(Y, G);
}

void CholmodSolver::inverse_gram_rows(const std::vector<int>& rows, ConstRef<MatX> Bs, Ref<MatX> G) {
  Impl& m = *impl_;
  HYPLAN_DEMAND(m.factorized);
  HYPLAN_DEMAND(Bs.rows() == static_cast<Eigen::Index>(rows.size()) && G.rows() == Bs.cols() &&
                G.cols() == Bs.cols());
  const int n = m.n, nc = static_cast<int>(Bs.cols());
  for (int r : rows) HYPLAN_DEMAND(r >= 0 && r < n);
  m.kept_cols = -1;
  if (nc == 0) return;
  if (!m.own()) {  // CHOLMOD's kernel: through the dense path
    m.B_full.setZero(n, nc);
    for (size_t i = 0; i < rows.size(); ++i) m.B_full.row(rows[i]) += Bs.row(static_cast<Eigen::Index>(i));
    inverse_gram(m.B_full, G);
    return;
  }
  // P B straight from the non-zero rows into the rows their forward substitution reaches (found
  // from the elimination tree, not by scanning), then as inverse_gram
  m.prows.resize(rows.size());
  for (size_t i = 0; i < rows.size(); ++i) m.prows[i] = m.pinv[rows[i]];
  m.sn.reach(m.prows.data(), static_cast<int>(m.prows.size()), m.reached);
  const Impl::SolveSet set = m.solve_set(nc);
  MatX& Yfull = *set.Bp;
  if (Yfull.rows() != n || Yfull.cols() < nc) Yfull.resize(n, nc);  // (grown, never shrunk here)
  auto Y = Yfull.leftCols(nc);
  for (int r : m.reached) Y.row(r).setZero();
  for (size_t i = 0; i < rows.size(); ++i) Y.row(m.prows[i]) += Bs.row(static_cast<Eigen::Index>(i));
  m.sn.forward_reached(Y);
  m.keep_reached(Y, G);
  m.kept_cols = nc;
}

void CholmodSolver::lower_solve(ConstRef<VecX> b, VecX& z) {
  Impl& m = *impl_;
  HYPLAN_DEMAND(m.factorized && b.size() == m.n);
  HYPLAN_DEMAND(b.data() != z.data());  // the permutation is applied while copying
  z.resize(m.n);
  for (int k = 0; k < m.n; ++k) z(k) = b(m.perm[k]);
  if (m.own()) {
    Eigen::Map<MatX> Z(z.data(), m.n, 1);
    m.sn.lower_solve_in_place(Z);
    return;
  }
  m.triangular_solve(CHOLMOD_L, z.data());
}

void CholmodSolver::upper_solve(ConstRef<VecX> z, Ref<VecX> x) {
  Impl& m = *impl_;
  HYPLAN_DEMAND(m.factorized && z.size() == m.n && x.size() == m.n);
  MatX& w = *m.solve_set(1).Bp;
  w = z;
  if (m.own()) {
    m.sn.upper_solve_in_place(w);
  } else {
    m.triangular_solve(CHOLMOD_Lt, w.data());
  }
  for (int k = 0; k < m.n; ++k) x(m.perm[k]) = w(k, 0);
}

void CholmodSolver::gram_rhs_dot(ConstRef<VecX> z, Ref<VecX> out) {
  Impl& m = *impl_;
  const Eigen::Index nc = out.size(), nr = static_cast<Eigen::Index>(m.reached.size());
  HYPLAN_DEMAND(m.factorized && m.kept_cols == nc && z.size() == m.n);  // Y of this factor, B's columns
  if (m.g_tmp.size() < m.n) m.g_tmp.resize(m.n);
  auto zr = m.g_tmp.head(nr);  // z on the reached rows, then one product with the stored rows
  for (Eigen::Index a = 0; a < nr; ++a) zr(a) = z(m.reached[static_cast<size_t>(a)]);
  out.noalias() = m.C.topLeftCorner(nr, nc).transpose() * zr;
}

void CholmodSolver::gram_rhs_add(ConstRef<VecX> c, double s, Ref<VecX> z) {
  Impl& m = *impl_;
  const Eigen::Index nr = static_cast<Eigen::Index>(m.reached.size());
  HYPLAN_DEMAND(m.factorized && m.kept_cols == c.size() && z.size() == m.n);
  if (m.g_tmp.size() < m.n) m.g_tmp.resize(m.n);
  auto y = m.g_tmp.head(nr);
  y.noalias() = m.C.topLeftCorner(nr, c.size()) * c;
  for (Eigen::Index a = 0; a < nr; ++a) z(m.reached[static_cast<size_t>(a)]) += s * y(a);
}

int CholmodSolver::rows() const { return impl_->n; }
bool CholmodSolver::analyzed() const { return impl_->L != nullptr; }
const std::vector<int>& CholmodSolver::permutation() const { return impl_->perm; }
const std::string& CholmodSolver::blas() { return blas_in_use(); }
bool CholmodSolver::eliminates_last() const { return impl_->last_applied; }
const std::string& CholmodSolver::ordering() const { return impl_->ordering; }
bool CholmodSolver::supernodal() const { return impl_->L && impl_->L->is_super; }
bool CholmodSolver::factorized() const { return impl_->factorized; }
long CholmodSolver::factor_id() const { return impl_->factor_id; }
long CholmodSolver::factor_nonzeros() const {
  const Impl& m = *impl_;
  if (!m.L || !m.factorized) return 0;
  if (m.own()) return m.sn.stored();
  if (m.L->is_super) return static_cast<long>(m.L->xsize);
  const int* nz = static_cast<const int*>(m.L->nz);
  long s = 0;
  for (size_t j = 0; j < m.L->n; ++j) s += nz[j];
  return s;
}

}  // namespace hyplan
