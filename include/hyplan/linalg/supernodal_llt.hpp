#pragma once
/// @file supernodal_llt.hpp
/// Numeric supernodal Cholesky factorization L Lᵀ = S of a fixed sparsity pattern, on a symbolic
/// analysis given in CHOLMOD's supernodal layout (cholmod_factor's super/pi/px/s arrays), with
/// dense Eigen kernels for the blocks, plus the triangular solves on that factor. CholmodSolver
/// uses it as its default numeric kernel: CHOLMOD orders and analyzes, this class refactorizes
/// every frame and solves. Why not CHOLMOD's own supernodal numeric factorization: it calls the
/// BLAS once per supernode pair, and at the sizes of this project (supernodes of 3–200 columns)
/// the call overhead of the system BLAS dominates — docs/performance.md has the measurements.
///
/// Everything the numeric phase needs (the update schedule between supernodes, the relative row
/// maps, the scratch block) is built by analyze(): factorize() and the solves do not allocate
/// (the solves' gather buffers grow with the largest column count seen, then stay), except the
/// first factorize() after share_analysis(), which allocates the numeric factor. The analysis is
/// read-only once built and may be shared by copies (share_analysis, copy construction); share
/// it within one thread only (a new value map on a shared analysis copies it first, and that
/// check is not synchronized). A moved-from factor holds no analysis: analyze() it again.
///
/// The algorithm is the left-looking supernodal one (Ng & Peyton 1993; CHOLMOD's
/// super_numeric): for each supernode in order, gather the entries of S, subtract the updates of
/// every descendant supernode whose rows reach it (one dense product each: in place where its
/// rows are consecutive rows of the target, otherwise through the scratch block, or on the
/// AVX-512 level tile by tile straight into the target's rows), factor the diagonal
/// block (dense Cholesky) and solve for the block below it.

#include <memory>
#include <vector>

#include "hyplan/core/types.hpp"

namespace hyplan {

class SupernodalLlt {
 public:
  /// The symbolic factor: n columns in nsuper supernodes; supernode t holds columns
  /// super[t] … super[t+1]−1 and the rows s[pi[t]] … s[pi[t+1]−1] (sorted, its own columns first);
  /// its values are a column-major (pi[t+1]−pi[t]) × (super[t+1]−super[t]) block at px[t].
  /// The arrays have nsuper+1 entries (s: pi[nsuper]). Checked: InputError when inconsistent
  /// (the previous analysis and factor are then kept).
  void analyze(int n, int nsuper, const int* super, const int* pi, const int* px, const int* s);

  /// Index into values() of L(row, col) (row ≥ col), −1 if the entry is outside the pattern.
  long position(int row, int col) const;

  /// Where S's values go: value k of the arrays factorize() reads is added to values()[dest[k]]
  /// (dest[k] < 0: ignored; places from position()). Kept until the next call or analyze();
  /// InputError for a place outside the factor.
  void set_value_map(const long* dest, long count);
  /// Factorize S from its values laid out as set_value_map() said. Returns −1, or the column at
  /// which S was found not positive definite (the factor is then incomplete). Each supernode's
  /// block is cleared and filled right before it is updated and factored (it stays in cache).
  int factorize(const double* values);
  /// factorize(values), and x := L⁻¹ x (x: n values, as lower_solve_in_place of one column) in
  /// the same sweep: each supernode's forward step right after it is factored, while its block is
  /// in cache. The same bits as the two calls one after the other; x is unspecified on failure.
  int factorize(const double* values, double* x);
  /// set_value_map(dest, count), then factorize(values) (allocates: for one-off use).
  int factorize(const double* values, const long* dest, long count);

  /// X := S⁻¹ X (after a successful factorize()).
  void solve_in_place(Ref<MatX> X);
  /// X := L⁻¹ X (supernodes whose rows of X are zero at their turn are skipped: exact).
  void lower_solve_in_place(Ref<MatX> X);
  /// X := L⁻ᵀ X.
  void upper_solve_in_place(Ref<MatX> X);
  /// X := L⁻¹ X. Supernodes whose rows of X are all zero and that no earlier supernode reaches are
  /// skipped; returns, in `rows`, the rows of X that can be nonzero afterwards (ascending) — the
  /// others are zero.
  void forward_in_place(Ref<MatX> X, std::vector<int>& rows);
  /// The structural form of forward_in_place for right-hand sides given by their non-zero rows:
  /// reach() takes those rows (any order, repeats allowed) and returns in `rows` (ascending) the
  /// rows of L⁻¹ B that can be non-zero — the columns of the supernodes on their elimination-tree
  /// paths to the root; forward_reached(X) then computes X := L⁻¹ X over those supernodes only,
  /// reading and writing no other rows of X (the caller initializes just `rows`).
  void reach(const int* nonzero_rows, int count, std::vector<int>& rows);
  void forward_reached(Ref<MatX> X);

  /// This factor's analysis becomes `other`'s (shared, not copied: it is read-only once built),
  /// with its kernel settings; the numeric factor starts empty and is allocated by the next
  /// factorize(). The factor is then the same, bit for bit, as `other`'s of the same values.
  void share_analysis(const SupernodalLlt& other);

  /// Whether this processor has AVX2 and FMA: the update products then run in hand-written AVX2
  /// kernels (on by default; the rest of the build targets baseline x86-64). Results differ from
  /// the portable path by rounding only (fused multiply-adds); run to run they are identical.
  static bool simd_available();
  /// Use the AVX2 kernels when available (true, the default) or Eigen's portable ones (false).
  void use_simd(bool on);
  bool uses_simd() const { return simd_; }
  /// Whether the products and the panels' row solves may run in AVX-512F registers (16-row × 8-column
  /// tiles, 8-row masked tiles for the rest, row solves eight rows per vector) instead of the AVX2
  /// ones: the processor has AVX-512F, AVX2 and FMA. Every entry is the same chain of fused
  /// multiply-adds in either kernel, so the factor and the solves are identical to the bit; only
  /// the speed differs (the 512-bit units of some processors run at half width or a lower clock).
  static bool wide_available();
  /// The default of use_wide(): wide_available() and this processor runs 512-bit FMAs at full
  /// width (cpu_wide_fma_pays(), timed once per process).
  static bool wide_pays();
  /// Use the AVX-512 kernels (with use_simd); default wide_pays().
  void use_wide(bool on);
  bool uses_wide() const { return simd_ && wide_; }

  int rows() const { return n_; }
  int supernodes() const { return nsuper_; }
  /// Stored entries (the full diagonal blocks included).
  long stored() const { return !sym_ || sym_->px.empty() ? 0 : static_cast<long>(sym_->px.back()); }
  /// The factor's values in CHOLMOD's supernodal layout. Above the diagonal of each supernode's
  /// diagonal block they are scratch (partial products, never read), not zeros.
  const std::vector<double>& values() const { return x_; }

 private:
  void build(int n, int nsuper, const int* super, const int* pi, const int* px, const int* s);
  void forward_supernode(int t, Ref<MatX> X);
  // lower_solve_in_place's turn of supernode t: skipped when its rows of X are all zero (exact)
  void forward_turn(int t, Ref<MatX> X);
  double* scratch(Eigen::Index size);

  int n_ = 0, nsuper_ = 0;
  int level() const { return simd_ ? 1 + static_cast<int>(wide_) : 0; }  // 0 portable, 1 AVX2, 2 + AVX-512

  bool simd_ = simd_available();
  bool wide_ = wide_pays();
  // The analysis: the symbolic factor, the update schedule and the value map. Read-only once
  // built, so solvers that copy an analysis (share_analysis) share one instance.
  struct Symbolic {
    std::vector<int> super, pi, px, s, supermap;
    // updates of supernode t: [up_ptr[t], up_ptr[t+1]), each from descendant up_d with its rows
    // [up_p1, up_p2) inside t's columns; the relative positions in t of the descendant's rows
    // from up_p1 on are at rel[up_rel …]; up_contig: those positions are consecutive (one block)
    std::vector<int> up_ptr, up_d, up_p1, up_p2, up_contig;
    std::vector<long> up_rel;
    std::vector<int> rel;
    // the value map grouped by supernode: entries [map_ptr[t], map_ptr[t+1]) add value
    // map_src[e] at x_[map_dst[e]] (32-bit: read every factorization, half the traffic of 64)
    std::vector<long> map_ptr;
    std::vector<int> map_src, map_dst;
  };
  std::shared_ptr<Symbolic> sym_ = std::make_shared<Symbolic>();
  std::vector<double> x_;  // the numeric factor (allocated by the first factorize())
  std::vector<double> work_;  // products (factorize) and gathered rows (solves)
  std::vector<char> active_;
  std::vector<char> reached_;  // per supernode, set by reach()
};

}  // namespace hyplan
