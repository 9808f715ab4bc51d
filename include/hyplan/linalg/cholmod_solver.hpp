#pragma once
/// @file cholmod_solver.hpp
/// Sparse SPD factorization with CHOLMOD: symbolic analysis once per sparsity pattern, numeric
/// refactorization per frame, multi-right-hand-side solves that reuse CHOLMOD's workspace
/// (cholmod_solve2), so a frame loop with a fixed pattern does not allocate.

#include <memory>
#include <string>
#include <vector>

#include "hyplan/core/status.hpp"
#include "hyplan/core/types.hpp"

namespace hyplan {

/// Who computes the numeric factorization (the ordering and symbolic analysis are CHOLMOD's in
/// both cases).
enum class FactorKernel {
  /// hyplan's supernodal kernel (SupernodalLlt: dense Eigen blocks on CHOLMOD's supernodal
  /// analysis) and its own triangular solves. The default: 3–5× faster than CHOLMOD's numeric
  /// factorization at the sizes of this project with the system's reference BLAS
  /// (docs/performance.md).
  supernodal,
  /// CHOLMOD's own numeric factorization (simplicial or supernodal, its choice) and
  /// cholmod_solve2: the reference the supernodal kernel is tested against.
  cholmod,
};

class CholmodSolver {
 public:
  CholmodSolver();
  ~CholmodSolver();
  CholmodSolver(const CholmodSolver&) = delete;
  CholmodSolver& operator=(const CholmodSolver&) = delete;
  CholmodSolver(CholmodSolver&&) noexcept;
  CholmodSolver& operator=(CholmodSolver&&) noexcept;

  /// Symbolic analysis (fill-reducing ordering, elimination tree) of the pattern of A. A is
  /// square and not empty (InputError otherwise); only its lower triangle is read (the upper one
  /// may be stored or not). Analyses of all solvers in the process run one at a time (METIS,
  /// behind nested dissection, uses the C library's global rand()), so results do not depend on
  /// threads.
  void analyze(const SpMat& A);
  /// Takes a copy of `other`'s analysis (ordering, symbolic factor, value maps) instead of
  /// computing it: the next factorize() of a matrix with the analyzed pattern then gives the
  /// same factor, bit for bit, as after analyze() here. Only when both solvers are set alike
  /// (same set_eliminate_last() rows and kernel) and `other` holds an analysis; returns whether
  /// it copied (otherwise this solver is left as it was). Drops this solver's factor.
  bool copy_analysis(const CholmodSolver& other);
  /// Rows (and columns) to eliminate last, for the analyses that follow (empty: none). The
  /// ordering is then the cheaper (in factorization flops) of CHOLMOD's constrained AMD (CAMD)
  /// with these rows in the last set and the matrix's own order with these rows moved to the end
  /// (a band for meshes numbered along their length). Useful
  /// when inverse_gram's right-hand sides live on a fixed set of rows: forward substitution from
  /// those rows then only reaches the factor's trailing block. A preference: the analysis keeps
  /// CHOLMOD's unconstrained ordering when the constrained one would cost more than 5 % extra
  /// factorization flops (eliminates_last() says which one it kept). Changing the set discards
  /// the current analysis and factor: call compute() (or analyze()) next. Negative rows throw
  /// InputError here, rows outside the matrix at the analysis.
  void set_eliminate_last(std::vector<int> rows);
  /// The numeric kernel for the analyses that follow (default FactorKernel::supernodal).
  /// Changing it discards the current analysis and factor, as set_eliminate_last() does.
  void set_kernel(FactorKernel kernel);
  FactorKernel kernel() const;
  /// "hyplan supernodal (avx2+fma)" / "hyplan supernodal (portable)" or "cholmod".
  std::string kernel_name() const;
  /// The BLAS CHOLMOD's supernodal path calls — the library dgemm_ resolves to in this process — as
  /// "OpenBLAS (config)", "BLIS", "MKL" or "reference (or unrecognised)", then its file. Large
  /// models' timings depend on it.
  static const std::string& blas();
  /// Whether the last analysis applied set_eliminate_last()'s constraint.
  bool eliminates_last() const;
  /// The last analysis's fill-reducing ordering: "camd, rows last" or "own order, rows last"
  /// (set_eliminate_last() applied), else CHOLMOD's choice ("amd", "nested dissection", …);
  /// empty before any analysis.
  const std::string& ordering() const;
  /// Numeric factorization A = L L^T with the pattern given to analyze() (invalid_input
  /// otherwise). Only A's lower triangle is read, as by analyze(): the matrix factorized is the
  /// symmetric one it defines, whatever the upper triangle holds. Returns not_finite, naming the
  /// entry, when a value of the lower triangle is NaN or infinite, else not_spd (with the failing
  /// column) when A is not positive definite.
  StatusReport factorize(const SpMat& A);
  /// analyze() if the pattern differs from the analyzed one, then factorize().
  StatusReport compute(const SpMat& A);
  /// compute(A), then lower_solve(b, z) on success — with hyplan's kernel in the same sweep over
  /// the factor (supernodal_llt.hpp), the same bits as the two calls. z is unspecified on failure.
  StatusReport compute(const SpMat& A, ConstRef<VecX> b, VecX& z);

  /// X = A^-1 B for a dense B with any number of columns. Requires a successful factorize().
  void solve_multi(ConstRef<MatX> B, Ref<MatX> X);
  /// G = Bᵀ A⁻¹ B (B.cols() square, symmetric) as YᵀY with Y = L⁻¹ P B: one triangular solve
  /// instead of two, and the columns of L that sparse right-hand sides never reach are skipped.
  /// Requires a successful factorize().
  void inverse_gram(ConstRef<MatX> B, Ref<MatX> G);
  /// inverse_gram() of the B whose only non-zero rows are `rows` (row rows[i] of B is row i of
  /// Bs; rows in range; a repeated row adds up), without forming B.
  void inverse_gram_rows(const std::vector<int>& rows, ConstRef<MatX> Bs, Ref<MatX> G);
  /// The two halves of a solve, for callers that combine right-hand sides in between (the frame's
  /// free and corrective motion, DESIGN.md §2b): z = L⁻¹ P b (in the factor's row order; b and z
  /// distinct; with hyplan's kernel supernodes whose rows are zero at their turn are skipped), and
  /// x = Pᵀ L⁻ᵀ z; together x = A⁻¹ b. Neither allocates once its buffers have their sizes.
  void lower_solve(ConstRef<VecX> b, VecX& z);
  void upper_solve(ConstRef<VecX> z, Ref<VecX> x);
  /// With Y = L⁻¹ P B of the last inverse_gram()/inverse_gram_rows() on the current factor (kept
  /// until the next such call, factorization or analysis; using it after one of those, or with a
  /// size other than B.cols(), is a programming error and aborts): out = Yᵀ z
  /// (out.size() = B.cols()), and z += s · Y c, for z in the factor's row order. So
  /// Bᵀ A⁻¹ b = Yᵀ (L⁻¹ P b), and A⁻¹ (b + s B c) = upper_solve(lower_solve(b) + s Y c).
  void gram_rhs_dot(ConstRef<VecX> z, Ref<VecX> out);
  void gram_rhs_add(ConstRef<VecX> c, double s, Ref<VecX> z);
  /// x = A^-1 b.
  void solve(ConstRef<VecX> b, Ref<VecX> x);
  VecX solve(ConstRef<VecX> b);
  MatX solve_matrix(ConstRef<MatX> B);

  int rows() const;
  bool analyzed() const;
  bool factorized() const;
  /// An id of the current factor: every factorize() call (successful or not; compute() when it
  /// factorizes) takes a new one, unique among all solvers of the process (0 before the first).
  /// While it and factorized() are unchanged, the factor is the one a caller made (Tissue::assemble
  /// keeps its factor across frames by it).
  long factor_id() const;
  /// Whether the factor in the solver is still the one whose factor_id() was `id`: id > 0, no
  /// factorization since, and that one succeeded: how a caller that keeps a factor across calls
  /// (Tissue, HybridArm) knows it is still there.
  bool holds_factor(long id) const { return id > 0 && id == factor_id() && factorized(); }
  /// Whether the factor is supernodal: always with FactorKernel::supernodal; with
  /// FactorKernel::cholmod when CHOLMOD's analysis chose its supernodal path (dense enough factors).
  bool supernodal() const;
  /// The fill-reducing ordering: row k of the factor is row permutation()[k] of A (after analyze()).
  const std::vector<int>& permutation() const;
  /// Number of entries stored for L (after factorize()): the nonzeros of a simplicial factor, the
  /// supernodes' blocks (diagonal blocks in full, relaxed-amalgamation zeros included) of a
  /// supernodal one.
  long factor_nonzeros() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  // factorize() once the pattern is checked; with `forward` (n values, P b), the kernel's
  // forward substitution in the same sweep
  StatusReport factorize_analyzed(const SpMat& A, double* forward = nullptr);
};

}  // namespace hyplan
