#include "hyplan/linalg/supernodal_llt.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

#if defined(__x86_64__)
#include <immintrin.h>
#define HYPLAN_SUPERNODAL_AVX2 1
#endif

#include "hyplan/core/check.hpp"
#include "hyplan/core/cpu.hpp"

namespace hyplan {

namespace {
using Block = Eigen::Map<MatX>;
using ConstBlock = Eigen::Map<const MatX>;
using Index = Eigen::Index;

// Eigen's matrix products and triangular solves pack blocks of at most (rows × depth) and
// (columns × depth) entries, on the stack while a block fits under EIGEN_STACK_ALLOCATION_LIMIT
// and on the heap otherwise. The helpers below cut every product and triangular solve into
// pieces that fit, so that the numeric phase never allocates, whatever the supernode sizes.
constexpr Index kStackDoubles = EIGEN_STACK_ALLOCATION_LIMIT / sizeof(double);
// width of the column panels the dense Cholesky and the triangular solves work in
// (kPanel² ≤ kStackDoubles)
constexpr Index kPanel = 64;
static_assert(kPanel * kPanel <= kStackDoubles);

// C −= A B in stack-sized pieces (A: m × k, B: k × n; either may be a transposed block)
template <class MC, class MA, class MB>
void sub_product(MC&& C, const MA& A, const MB& B) {
  const Index m = A.rows(), k = A.cols(), n = B.cols();
  if (m == 0 || n == 0 || k == 0) return;
  const Index kc = std::min<Index>(k, kStackDoubles / 16);
  const Index step = std::max<Index>(1, kStackDoubles / kc);
  for (Index p = 0; p < k; p += kc) {
    const Index kp = std::min(kc, k - p);
    for (Index i = 0; i < m; i += step) {
      const Index mi = std::min(step, m - i);
      for (Index j = 0; j < n; j += step) {
        const Index nj = std::min(step, n - j);
        C.block(i, j, mi, nj).noalias() -= A.block(i, p, mi, kp) * B.block(p, j, kp, nj);
      }
    }
  }
}

#if HYPLAN_SUPERNODAL_AVX2
// C −= A B' with AVX2 + FMA, for the x86-64 processors that have them (checked at run time; the
// rest of the build targets baseline x86-64). A: m × k column-major (leading dimension lda), B':
// k × n with entry (p, j) at B[p·bp + j·bj] (B' = Bᵀ of a column-major B: bp = ldb, bj = 1;
// B' = B: bp = 1, bj = ldb), C: m × n column-major. Register tiles of 8 rows × 6 columns of C, then 4, then 1;
// the depth in chunks of 256 so that a tile's rows of A and B stay in L1. With `lower` only C's
// lower trapezoid is needed (rows ≥ column in the top n × n square): tiles wholly above the
// diagonal are skipped, the others are computed in full (entries above the diagonal included,
// which no caller reads).
constexpr Index kDepthChunk = 256;
// Every loop over a register tile's columns (j < NR) is unrolled by `#pragma GCC unroll`: left to
// itself GCC 12 unrolls the depth loop's but not the store loop's, keeps the accumulator arrays on
// the stack for it and clears them with `rep stos` (1 KiB for a 16 × 8 tile) at every call — a
// fifth of the ×8 factorizations' time (measured: arm 1.11 → 0.82 ms, tissue 7.3 → 5.8 ms).

// A tile of C (`rows` ≤ 8 rows × NR columns) −= A B' over depth kc ≤ kDepthChunk (Overwrite:
// C = −A B', C not read). A partial tile (rows < 8) runs on zero-padded local copies of its rows
// of A and C: no load or store ever touches memory outside the rows it owns (masked loads could
// fault on masked-off lanes past the end of a buffer on some processors).
template <int NR, bool Overwrite>
__attribute__((target("avx2,fma"))) inline void tile_sub_full(Index kc, const double* A, Index lda, const double* B,
                                                               Index bp, Index bj, double* C, Index ldc) {
  __m256d lo[NR], hi[NR];
  #pragma GCC unroll 8
  for (int j = 0; j < NR; ++j) lo[j] = hi[j] = _mm256_setzero_pd();
  for (Index p = 0; p < kc; ++p) {
    const __m256d a0 = _mm256_loadu_pd(A + p * lda), a1 = _mm256_loadu_pd(A + p * lda + 4);
    const double* b = B + p * bp;
    #pragma GCC unroll 8
    for (int j = 0; j < NR; ++j) {
      const __m256d bv = _mm256_broadcast_sd(b + j * bj);
      lo[j] = _mm256_fmadd_pd(a0, bv, lo[j]);
      hi[j] = _mm256_fmadd_pd(a1, bv, hi[j]);
    }
  }
  #pragma GCC unroll 8
  for (int j = 0; j < NR; ++j) {
    double* c = C + j * ldc;
    const __m256d c0 = Overwrite ? _mm256_setzero_pd() : _mm256_loadu_pd(c);
    const __m256d c1 = Overwrite ? _mm256_setzero_pd() : _mm256_loadu_pd(c + 4);
    _mm256_storeu_pd(c, _mm256_sub_pd(c0, lo[j]));
    _mm256_storeu_pd(c + 4, _mm256_sub_pd(c1, hi[j]));
  }
}

// The last, partial row tile (rows < 8) of C −= Ap B' where Ap holds its rows of A packed and
// zero-padded to 8 (leading dimension 8): C through a local copy, so that no load or store touches
// memory outside the rows the tile owns (masked loads could fault on masked-off lanes past the end
// of a buffer on some processors).
template <int NR, bool Overwrite>
__attribute__((target("avx2,fma"))) inline void tile_sub_partial(Index rows, Index kc, const double* Ap,
                                                                  const double* B, Index bp, Index bj, double* C,
                                                                  Index ldc) {
  alignas(32) double c[8 * NR];
  #pragma GCC unroll 8
  for (int j = 0; j < NR; ++j)
    for (Index i = 0; i < 8; ++i) c[8 * j + i] = Overwrite || i >= rows ? 0.0 : C[i + j * ldc];
  tile_sub_full<NR, false>(kc, Ap, 8, B, bp, bj, c, 8);
  #pragma GCC unroll 8
  for (int j = 0; j < NR; ++j)
    for (Index i = 0; i < rows; ++i) C[i + j * ldc] = c[8 * j + i];
}

template <int NR>
__attribute__((target("avx2,fma"))) inline void tile_sub(Index rows, Index kc, const double* A, Index lda,
                                                          const double* Ap, const double* B, Index bp, Index bj,
                                                          double* C, Index ldc, bool overwrite) {
  if (rows == 8) {
    if (overwrite)
      tile_sub_full<NR, true>(kc, A, lda, B, bp, bj, C, ldc);
    else
      tile_sub_full<NR, false>(kc, A, lda, B, bp, bj, C, ldc);
  } else if (overwrite) {
    tile_sub_partial<NR, true>(rows, kc, Ap, B, bp, bj, C, ldc);
  } else {
    tile_sub_partial<NR, false>(rows, kc, Ap, B, bp, bj, C, ldc);
  }
}

// (overwrite: C = −A B' on the computed tiles, C not read before). Row tiles sit at multiples
// of 8; with `lower` the tiles wholly above column j's diagonal are skipped.
__attribute__((target("avx2,fma"))) void sub_avx2(Index m, Index n, Index k, const double* A, Index lda,
                                                   const double* B, Index bp, Index bj, double* C, Index ldc,
                                                   bool lower, bool overwrite = false) {
  const Index m8 = m / 8 * 8, tail = m - m8;
  alignas(32) double packed[8 * kDepthChunk];  // the partial row tile's rows of A, zero-padded
  for (Index p0 = 0; p0 < k; p0 += kDepthChunk) {
    const Index kc = std::min(kDepthChunk, k - p0);
    const double* Ak = A + p0 * lda;
    const double* Bk = B + p0 * bp;
    const bool ow = overwrite && p0 == 0;  // later depth chunks accumulate
    if (tail > 0)
      for (Index p = 0; p < kc; ++p)
        for (Index i = 0; i < 8; ++i) packed[8 * p + i] = i < tail ? Ak[m8 + i + p * lda] : 0.0;
    Index j = 0;
    for (; j + 6 <= n; j += 6)
      for (Index i = lower ? j / 8 * 8 : 0; i < m; i += 8)
        tile_sub<6>(std::min<Index>(8, m - i), kc, Ak + i, lda, packed, Bk + j * bj, bp, bj, C + i + j * ldc, ldc, ow);
    for (; j + 4 <= n; j += 4)
      for (Index i = lower ? j / 8 * 8 : 0; i < m; i += 8)
        tile_sub<4>(std::min<Index>(8, m - i), kc, Ak + i, lda, packed, Bk + j * bj, bp, bj, C + i + j * ldc, ldc, ow);
    for (; j < n; ++j)
      for (Index i = lower ? j / 8 * 8 : 0; i < m; i += 8)
        tile_sub<1>(std::min<Index>(8, m - i), kc, Ak + i, lda, packed, Bk + j * bj, bp, bj, C + i + j * ldc, ldc, ow);
  }
}

// The same product with AVX-512F register tiles of 16 rows × 8 columns (16 accumulators): on
// processors whose 512-bit FMA units run at full width (AMD Zen 5) twice the work per
// instruction. Every entry of C is the same chain of fused multiply-adds over the same depth
// chunks as in sub_avx2 (C −= Σ_p a_ip b_pj, summed from p = 0 in each chunk of kDepthChunk), so
// the two kernels give identical bits; the tiling only changes which entries are computed
// together. The last m mod 16 rows are tile8_sub's (below).
//
// The tile's products, lo[j] / hi[j] = Σ_p a_ip b_pj for its rows 0–7 / 8–15 (from zero, p in order),
// shared with tile16_scatter; inlined, so that the accumulators stay in registers.
template <int NR>
__attribute__((target("avx512f"), always_inline)) inline void tile16_products(Index kc, const double* A, Index lda,
                                                                              const double* B, Index bp, Index bj,
                                                                              __m512d (&lo)[NR], __m512d (&hi)[NR]) {
  #pragma GCC unroll 8
  for (int j = 0; j < NR; ++j) lo[j] = hi[j] = _mm512_setzero_pd();
  for (Index p = 0; p < kc; ++p) {
    const __m512d a0 = _mm512_loadu_pd(A + p * lda), a1 = _mm512_loadu_pd(A + p * lda + 8);
    const double* b = B + p * bp;
    #pragma GCC unroll 8
    for (int j = 0; j < NR; ++j) {
      const __m512d bv = _mm512_set1_pd(b[j * bj]);
      lo[j] = _mm512_fmadd_pd(a0, bv, lo[j]);
      hi[j] = _mm512_fmadd_pd(a1, bv, hi[j]);
    }
  }
}

template <int NR>
__attribute__((target("avx512f"))) inline void tile16_sub(Index kc, const double* A, Index lda, const double* B,
                                                          Index bp, Index bj, double* C, Index ldc, bool overwrite) {
  __m512d lo[NR], hi[NR];
  tile16_products<NR>(kc, A, lda, B, bp, bj, lo, hi);
  #pragma GCC unroll 8
  for (int j = 0; j < NR; ++j) {
    double* c = C + j * ldc;
    const __m512d c0 = overwrite ? _mm512_setzero_pd() : _mm512_loadu_pd(c);
    const __m512d c1 = overwrite ? _mm512_setzero_pd() : _mm512_loadu_pd(c + 8);
    _mm512_storeu_pd(c, _mm512_sub_pd(c0, lo[j]));
    _mm512_storeu_pd(c + 8, _mm512_sub_pd(c1, hi[j]));
  }
}

// At most 8 rows (those of `mask`) × NR columns of C −= A B' with one 512-bit vector per column:
// the rows past the 16-row tiles, and products of fewer than 16 rows. Masked-off lanes are
// neither loaded nor stored (AVX-512 masked loads do not fault on them), so no access leaves the
// rows the tile owns; each entry is the chain of fused multiply-adds of tile16_sub.
//
// The tile's products acc[j] = Σ_p a_ip b_pj on the rows of `mask` (from zero, p in order), shared
// with tile8_scatter; inlined, so that the accumulators stay in registers.
template <int NR>
__attribute__((target("avx512f"), always_inline)) inline void tile8_products(__mmask8 mask, Index kc, const double* A,
                                                                             Index lda, const double* B, Index bp,
                                                                             Index bj, __m512d (&acc)[NR]) {
  #pragma GCC unroll 8
  for (int j = 0; j < NR; ++j) acc[j] = _mm512_setzero_pd();
  for (Index p = 0; p < kc; ++p) {
    const __m512d a = _mm512_maskz_loadu_pd(mask, A + p * lda);
    const double* b = B + p * bp;
    #pragma GCC unroll 8
    for (int j = 0; j < NR; ++j) acc[j] = _mm512_fmadd_pd(a, _mm512_set1_pd(b[j * bj]), acc[j]);
  }
}

template <int NR>
__attribute__((target("avx512f"))) inline void tile8_sub(__mmask8 mask, Index kc, const double* A, Index lda,
                                                         const double* B, Index bp, Index bj, double* C, Index ldc,
                                                         bool overwrite) {
  __m512d acc[NR];
  tile8_products<NR>(mask, kc, A, lda, B, bp, bj, acc);
  #pragma GCC unroll 8
  for (int j = 0; j < NR; ++j) {
    double* c = C + j * ldc;
    const __m512d c0 = overwrite ? _mm512_setzero_pd() : _mm512_maskz_loadu_pd(mask, c);
    _mm512_mask_storeu_pd(c, mask, _mm512_sub_pd(c0, acc[j]));
  }
}

// columns.template operator()<NR>(j) for each group of n columns: groups of 8 (NR = 8), then the
// last n mod 8 as one group (NR = 1 … 7)
template <class F>
inline void for_column_groups(Index n, F& columns) {
  Index j = 0;
  for (; j + 8 <= n; j += 8) columns.template operator()<8>(j);
  switch (n - j) {
    case 7: columns.template operator()<7>(j); break;
    case 6: columns.template operator()<6>(j); break;
    case 5: columns.template operator()<5>(j); break;
    case 4: columns.template operator()<4>(j); break;
    case 3: columns.template operator()<3>(j); break;
    case 2: columns.template operator()<2>(j); break;
    case 1: columns.template operator()<1>(j); break;
    default: break;
  }
}

// Every row count: 16-row tiles, then the last m mod 16 rows in 8-row masked tiles; columns in
// groups of 8, the last n mod 8 as one group (NR = 1 … 7). With `lower`, a column group's tiles
// start at its first column rounded down to a multiple of 8.
__attribute__((target("avx512f,avx2,fma"))) void sub_avx512(Index m, Index n, Index k, const double* A, Index lda,
                                                             const double* B, Index bp, Index bj, double* C,
                                                             Index ldc, bool lower, bool overwrite = false) {
  for (Index p0 = 0; p0 < k; p0 += kDepthChunk) {
    const Index kc = std::min(kDepthChunk, k - p0);
    const double* Ak = A + p0 * lda;
    const double* Bk = B + p0 * bp;
    const bool ow = overwrite && p0 == 0;  // later depth chunks accumulate
    auto columns = [&]<int NR>(Index j) {
      Index i = lower ? j / 8 * 8 : 0;
      for (; i + 16 <= m; i += 16) tile16_sub<NR>(kc, Ak + i, lda, Bk + j * bj, bp, bj, C + i + j * ldc, ldc, ow);
      for (; i < m; i += 8) {
        const Index r = std::min<Index>(8, m - i);
        tile8_sub<NR>(static_cast<__mmask8>((1u << r) - 1u), kc, Ak + i, lda, Bk + j * bj, bp, bj, C + i + j * ldc,
                      ldc, ow);
      }
    };
    for_column_groups(n, columns);
  }
}

// A descendant's update added straight into the rows of its target: T(rel[i], rel[j]) += C(i, j)
// for the lower trapezoid (i ≥ j) of C = −A Aᵀ's first w columns (A: m × k, leading dimension
// lda; k ≤ kDepthChunk). Each entry is the chain of fused multiply-adds of tile16_sub / tile8_sub
// (one depth chunk, from zero), negated as 0 − Σ and then added to its target entry: exactly what
// writing C to scratch (overwrite) and adding it entry by entry gives, without the scratch's round
// trip, and eight rows at a time where the eight consecutive rows of C land on consecutive rows of
// T (about two thirds of the scattered entries on the tissue grids).
//
// Half-tile of 8 rows (lanes of `mask`) of one column of C, c = 0 − Σ: added to column `t` of T
// (t: the target column's first entry) at rows rel[0 … 7]; `contiguous`: the tile's rows land on
// consecutive rows (rel[r − 1] = rel[0] + r − 1 for its r ≤ 8 rows).
__attribute__((target("avx512f"))) inline void add_rows8(__mmask8 mask, __m512d c, const int* rel, bool contiguous,
                                                        double* t) {
  if (mask == 0) return;
  if (contiguous) {
    double* q = t + rel[0];
    _mm512_mask_storeu_pd(q, mask, _mm512_add_pd(_mm512_maskz_loadu_pd(mask, q), c));
    return;
  }
  alignas(64) double v[8];
  _mm512_store_pd(v, c);
  for (unsigned l = 0, b = mask; b != 0; ++l, b >>= 1)
    if (b & 1u) t[rel[l]] += v[l];
}

// lanes i0 + l (l < rows) at or below the diagonal of column jc
inline __mmask8 lower_lanes(Index i0, Index rows, Index jc) {
  unsigned m = rows >= 8 ? 0xFFu : (1u << rows) - 1u;
  if (jc > i0) m &= jc - i0 >= 8 ? 0u : ~((1u << (jc - i0)) - 1u);
  return static_cast<__mmask8>(m);
}

template <int NR>
__attribute__((target("avx512f"))) inline void tile16_scatter(Index kc, const double* A, Index lda, const double* B,
                                                              Index bp, Index i0, Index j0, const int* rel,
                                                              double* T, Index ldt) {
  __m512d lo[NR], hi[NR];
  tile16_products<NR>(kc, A, lda, B, bp, 1, lo, hi);
  const int* r0 = rel + i0;
  const bool c0 = r0[7] - r0[0] == 7, c1 = r0[15] - r0[8] == 7;
  #pragma GCC unroll 8
  for (int j = 0; j < NR; ++j) {
    const Index jc = j0 + j;
    double* t = T + static_cast<Index>(rel[jc]) * ldt;
    add_rows8(lower_lanes(i0, 8, jc), _mm512_sub_pd(_mm512_setzero_pd(), lo[j]), r0, c0, t);
    add_rows8(lower_lanes(i0 + 8, 8, jc), _mm512_sub_pd(_mm512_setzero_pd(), hi[j]), r0 + 8, c1, t);
  }
}

template <int NR>
__attribute__((target("avx512f"))) inline void tile8_scatter(Index rows, Index kc, const double* A, Index lda,
                                                             const double* B, Index bp, Index i0, Index j0,
                                                             const int* rel, double* T, Index ldt) {
  const __mmask8 mask = static_cast<__mmask8>((1u << rows) - 1u);
  __m512d acc[NR];
  tile8_products<NR>(mask, kc, A, lda, B, bp, 1, acc);
  const int* r0 = rel + i0;
  const bool contiguous = r0[rows - 1] - r0[0] == rows - 1;
  #pragma GCC unroll 8
  for (int j = 0; j < NR; ++j) {
    const Index jc = j0 + j;
    add_rows8(lower_lanes(i0, rows, jc), _mm512_sub_pd(_mm512_setzero_pd(), acc[j]), r0, contiguous,
              T + static_cast<Index>(rel[jc]) * ldt);
  }
}

__attribute__((target("avx512f,avx2,fma"))) void sub_scatter_avx512(Index m, Index w, Index k, const double* A,
                                                                     Index lda, const int* rel, double* T,
                                                                     Index ldt) {
  HYPLAN_ASSERT(k <= kDepthChunk);
  auto columns = [&]<int NR>(Index j) {
    Index i = j;  // j is a multiple of 8: the first tile holds the group's diagonal
    for (; i + 16 <= m; i += 16) tile16_scatter<NR>(k, A + i, lda, A + j, lda, i, j, rel, T, ldt);
    for (; i < m; i += 8) tile8_scatter<NR>(std::min<Index>(8, m - i), k, A + i, lda, A + j, lda, i, j, rel, T, ldt);
  };
  for_column_groups(w, columns);
}
#endif

// C −= A Bᵀ where only C's lower trapezoid is needed (see sub_avx2); A: m × k, B: n × k.
// overwrite: C = −A Bᵀ (C's old values are not read).
template <class MC, class MA, class MB>
void sub_abt_lower(MC&& C, const MA& A, const MB& B, int simd, bool overwrite = false) {
  const Index m = A.rows(), k = A.cols(), n = B.rows();
#if HYPLAN_SUPERNODAL_AVX2
  if (simd && m > 0 && n > 0 && k > 0) {
    (simd >= 2 ? sub_avx512 : sub_avx2)(m, n, k, A.data(), A.outerStride(), B.data(), B.outerStride(), 1,
                                           C.data(), C.outerStride(), true, overwrite);
    return;
  }
#endif
  (void)simd;
  if (overwrite) C.setZero();
  sub_product(C, A, B.transpose());
}

// C −= A B (A: m × k, B: k × n, both column-major blocks); overwrite: C = −A B.
template <class MC, class MA, class MB>
void sub_ab(MC&& C, const MA& A, const MB& B, int simd, bool overwrite = false) {
  const Index m = A.rows(), k = A.cols(), n = B.cols();
#if HYPLAN_SUPERNODAL_AVX2
  if (simd && m > 0 && n > 0 && k > 0) {
    (simd >= 2 ? sub_avx512 : sub_avx2)(m, n, k, A.data(), A.outerStride(), B.data(), 1, B.outerStride(),
                                           C.data(), C.outerStride(), false, overwrite);
    return;
  }
#endif
  (void)simd;
  if (overwrite) C.setZero();
  sub_product(C, A, B);
}

// X := T⁻¹ X for T = L (lower) or Lᵀ (transposed), L ≤ kPanel columns, in stack-sized column pieces
template <class ML, class MX>
void solve_left(const ML& L, MX&& X, bool transposed) {
  const Index b = L.rows(), n = X.cols();
  const Index step = std::max<Index>(1, kStackDoubles / std::max<Index>(b, 1));
  for (Index j = 0; j < n; j += step) {
    auto Xj = X.middleCols(j, std::min(step, n - j));
    if (transposed)
      L.template triangularView<Eigen::Lower>().transpose().solveInPlace(Xj);
    else
      L.template triangularView<Eigen::Lower>().solveInPlace(Xj);
  }
}

#if HYPLAN_SUPERNODAL_AVX2
// X := L⁻¹ X for a lower-triangular L (b × b) and several columns: left-looking over blocks of
// eight rows, the products by the level's tile kernel (the same bits at levels 1 and 2), each
// block's own triangle by row operations.
template <class ML, class MX>
void solve_left_lower_avx2(const ML& L, MX&& X, int simd) {
  const Index b = L.rows(), n = X.cols(), ldl = L.outerStride(), ldx = X.outerStride();
  const double* l = L.data();
  double* x = X.data();
  for (Index rb = 0; rb < b; rb += 8) {
    const Index h = std::min<Index>(8, b - rb);
    // X[rb:rb+h, :] −= L[rb:rb+h, 0:rb] X[0:rb, :]   (B'(p, j) = X(p, j))
    if (rb > 0) (simd >= 2 ? sub_avx512 : sub_avx2)(h, n, rb, l + rb, ldl, x, 1, ldx, x + rb, ldx, false, false);
    // the block's own triangle column by column of X (each an h-row substitution on contiguous
    // values), with the pivots' inverses formed once
    double inv[8];
    for (Index r = 0; r < h; ++r) inv[r] = 1.0 / l[rb + r + (rb + r) * ldl];
    for (Index j = 0; j < n; ++j) {
      double* xj = x + rb + j * ldx;
      for (Index r = 0; r < h; ++r) {
        double v = xj[r];
        for (Index r2 = 0; r2 < r; ++r2) v -= l[rb + r + (rb + r2) * ldl] * xj[r2];
        xj[r] = v * inv[r];
      }
    }
  }
}
#endif

#if HYPLAN_SUPERNODAL_AVX2
// x1 −= L21ᵀ g for one right-hand side (L21: nb × nc column-major, leading dimension ldl; g: nb
// values): the back substitution's update, a dot product per column of L21, eight (then four, then
// one) columns at a time on AVX2 accumulators (Eigen's portable one runs on SSE2 and was ~10 % of a
// ×8 frame).
__attribute__((target("avx2,fma"))) inline double hsum(__m256d v) {
  const __m128d s = _mm_add_pd(_mm256_castpd256_pd128(v), _mm256_extractf128_pd(v, 1));
  return _mm_cvtsd_f64(_mm_add_sd(s, _mm_unpackhi_pd(s, s)));
}
__attribute__((target("avx2,fma"))) void sub_atx_avx2(Index nb, Index nc, const double* L21, Index ldl,
                                                      const double* g, double* x1) {
  const Index nb4 = nb / 4 * 4;
  Index j = 0;
  // eight independent chains of fused multiply-adds keep both FMA pipes busy (four leave them
  // waiting on the latency); each column's sum is formed as in the four- and one-column loops
  // below, so the result does not depend on which loop took it (the scalar tails are explicit
  // fused multiply-adds: no choice of the compiler's contraction can set the loops apart)
  for (; j + 8 <= nc; j += 8) {
    const double* l0 = L21 + j * ldl;
    __m256d a[8];
    #pragma GCC unroll 8
    for (int c = 0; c < 8; ++c) a[c] = _mm256_setzero_pd();
    for (Index p = 0; p < nb4; p += 4) {
      const __m256d gv = _mm256_loadu_pd(g + p);
      #pragma GCC unroll 8
      for (int c = 0; c < 8; ++c) a[c] = _mm256_fmadd_pd(_mm256_loadu_pd(l0 + c * ldl + p), gv, a[c]);
    }
    double s[8];
    #pragma GCC unroll 8
    for (int c = 0; c < 8; ++c) s[c] = hsum(a[c]);
    for (Index p = nb4; p < nb; ++p)
      #pragma GCC unroll 8
      for (int c = 0; c < 8; ++c) s[c] = std::fma(l0[c * ldl + p], g[p], s[c]);
    #pragma GCC unroll 8
    for (int c = 0; c < 8; ++c) x1[j + c] -= s[c];
  }
  for (; j + 4 <= nc; j += 4) {
    const double* l0 = L21 + j * ldl;
    const double *l1 = l0 + ldl, *l2 = l1 + ldl, *l3 = l2 + ldl;
    __m256d a0 = _mm256_setzero_pd(), a1 = a0, a2 = a0, a3 = a0;
    for (Index p = 0; p < nb4; p += 4) {
      const __m256d gv = _mm256_loadu_pd(g + p);
      a0 = _mm256_fmadd_pd(_mm256_loadu_pd(l0 + p), gv, a0);
      a1 = _mm256_fmadd_pd(_mm256_loadu_pd(l1 + p), gv, a1);
      a2 = _mm256_fmadd_pd(_mm256_loadu_pd(l2 + p), gv, a2);
      a3 = _mm256_fmadd_pd(_mm256_loadu_pd(l3 + p), gv, a3);
    }
    double s0 = hsum(a0), s1 = hsum(a1), s2 = hsum(a2), s3 = hsum(a3);
    for (Index p = nb4; p < nb; ++p) {
      s0 = std::fma(l0[p], g[p], s0);
      s1 = std::fma(l1[p], g[p], s1);
      s2 = std::fma(l2[p], g[p], s2);
      s3 = std::fma(l3[p], g[p], s3);
    }
    x1[j] -= s0;
    x1[j + 1] -= s1;
    x1[j + 2] -= s2;
    x1[j + 3] -= s3;
  }
  for (; j < nc; ++j) {
    const double* l = L21 + j * ldl;
    __m256d a = _mm256_setzero_pd();
    for (Index p = 0; p < nb4; p += 4) a = _mm256_fmadd_pd(_mm256_loadu_pd(l + p), _mm256_loadu_pd(g + p), a);
    double sj = hsum(a);
    for (Index p = nb4; p < nb; ++p) sj = std::fma(l[p], g[p], sj);
    x1[j] -= sj;
  }
}

// The h ≤ 8 columns' triangle of a single-column triangular solve, in registers, at L (leading
// dimension ldl): y_j := y_j / L(j, j) as y_j · (1 / L(j, j)), the inverses formed ahead off the
// dependency chain, then one fused multiply-add for each row still to solve — back (x := L⁻ᵀ x,
// from the last column: y_i −= L(j, i) y_j for the i < j) or forward (x := L⁻¹ x, from the first:
// y_r −= L(r, c) y_c for the r > c). The chain through the block is one multiply and one FMA per
// column. Eigen's triangular solve ran its matrix machinery (packing, a 4 × 4 GEBP micro-kernel)
// on these single columns: ~40 % of the back substitution.
template <int H, bool Back>
__attribute__((target("avx2,fma"), always_inline)) inline void triangle_block(const double* L, Index ldl, double* x) {
  double inv[H], y[H];
  #pragma GCC unroll 8
  for (int r = 0; r < H; ++r) {
    inv[r] = 1.0 / L[r + r * ldl];
    y[r] = x[r];
  }
  if constexpr (Back) {
    #pragma GCC unroll 8
    for (int j = H - 1; j >= 0; --j) {
      y[j] *= inv[j];
      #pragma GCC unroll 8
      for (int i = 0; i < j; ++i) y[i] = std::fma(-L[j + i * ldl], y[j], y[i]);
    }
  } else {
    #pragma GCC unroll 8
    for (int c = 0; c < H; ++c) {
      y[c] *= inv[c];
      #pragma GCC unroll 8
      for (int r = c + 1; r < H; ++r) y[r] = std::fma(-L[r + c * ldl], y[c], y[r]);
    }
  }
  #pragma GCC unroll 8
  for (int r = 0; r < H; ++r) x[r] = y[r];
}
template <bool Back>
__attribute__((target("avx2,fma"))) inline void triangle_block(Index h, const double* L, Index ldl, double* x) {
  switch (h) {
    case 8: triangle_block<8, Back>(L, ldl, x); break;
    case 7: triangle_block<7, Back>(L, ldl, x); break;
    case 6: triangle_block<6, Back>(L, ldl, x); break;
    case 5: triangle_block<5, Back>(L, ldl, x); break;
    case 4: triangle_block<4, Back>(L, ldl, x); break;
    case 3: triangle_block<3, Back>(L, ldl, x); break;
    case 2: triangle_block<2, Back>(L, ldl, x); break;
    default: triangle_block<1, Back>(L, ldl, x); break;
  }
}

// x := L⁻ᵀ x for the nc × nc lower triangle at L (leading dimension ldl) and one right-hand side:
// blocks of eight columns from the last, each first updated by the solved values after it (the
// dot-product kernel above, on the block's contiguous columns below it), then its own triangle.
__attribute__((target("avx2,fma"))) void solve_lt_one_avx2(Index nc, const double* L, Index ldl, double* x) {
  for (Index j1 = nc; j1 > 0;) {
    const Index j0 = std::max<Index>(0, j1 - 8);
    if (j1 < nc) sub_atx_avx2(nc - j1, j1 - j0, L + j1 + j0 * ldl, ldl, x + j1, x + j0);
    triangle_block<true>(j1 - j0, L + j0 + j0 * ldl, ldl, x + j0);
    j1 = j0;
  }
}

// v[p] −= Σ_c L(p, c) y[c] for the h columns at L and rows p < m (four per vector)
__attribute__((target("avx2,fma"))) inline void sub_ay_avx2(Index m, Index h, const double* L, Index ldl,
                                                            const double* y, double* v) {
  const Index m4 = m / 4 * 4;
  for (Index p = 0; p < m4; p += 4) {
    __m256d acc = _mm256_loadu_pd(v + p);
    for (Index c = 0; c < h; ++c)
      acc = _mm256_fnmadd_pd(_mm256_loadu_pd(L + p + c * ldl), _mm256_set1_pd(y[c]), acc);
    _mm256_storeu_pd(v + p, acc);
  }
  for (Index p = m4; p < m; ++p) {
    double a = v[p];
    for (Index c = 0; c < h; ++c) a = std::fma(-L[p + c * ldl], y[c], a);
    v[p] = a;
  }
}
// One right-hand side through supernode columns forward: x (nc values) := L11⁻¹ x and
// w (nb values) := −L21 x (the new x), for the nr × nc block at L (leading dimension ldl; rows
// nc…nr−1 are L21). Blocks of eight columns from the first: the block's triangle, then the rows
// below it in the block's columns, four rows per vector, each row's updates in column order.
__attribute__((target("avx2,fma"))) void forward_one_avx2(Index nr, Index nc, const double* L, Index ldl, double* x,
                                                          double* w) {
  const Index nb = nr - nc;
  for (Index p = 0; p < nb; ++p) w[p] = 0.0;
  for (Index j0 = 0; j0 < nc; j0 += 8) {
    const Index h = std::min<Index>(8, nc - j0);
    triangle_block<false>(h, L + j0 + j0 * ldl, ldl, x + j0);
    const Index j1 = j0 + h;
    sub_ay_avx2(nc - j1, h, L + j1 + j0 * ldl, ldl, x + j0, x + j1);  // the diagonal block's rows below
    sub_ay_avx2(nb, h, L + nc + j0 * ldl, ldl, x + j0, w);           // and L21's
  }
}
#endif

// X := L⁻¹ X (transposed: L⁻ᵀ X) for a lower-triangular L of any size, panel by panel
template <class ML, class MX>
void lower_solve(const ML& L, MX&& X, bool transposed, int simd) {
  const Index nc = L.rows();
  if (!transposed) {
    for (Index k = 0; k < nc; k += kPanel) {
      const Index b = std::min(kPanel, nc - k);
#if HYPLAN_SUPERNODAL_AVX2
      if (simd && X.cols() > 1)
        solve_left_lower_avx2(L.block(k, k, b, b), X.middleRows(k, b), simd);
      else
#endif
        solve_left(L.block(k, k, b, b), X.middleRows(k, b), false);
      sub_ab(X.middleRows(k + b, nc - k - b), L.block(k + b, k, nc - k - b, b), X.middleRows(k, b), simd);
    }
  } else {
    for (Index k = ((nc - 1) / kPanel) * kPanel; k >= 0; k -= kPanel) {
      const Index b = std::min(kPanel, nc - k);
      sub_product(X.middleRows(k, b), L.block(k + b, k, nc - k - b, b).transpose(),
                  X.middleRows(k + b, nc - k - b));
      solve_left(L.block(k, k, b, b), X.middleRows(k, b), true);
    }
  }
}

#if HYPLAN_SUPERNODAL_AVX2
// l[j][j2] := L(j, j2) = c[j + j2·lda] for j2 < j: the strict lower triangle the row solves read
template <int Wt>
__attribute__((always_inline)) inline void strict_lower(const double* c, Index lda, double (&l)[Wt][Wt]) {
  #pragma GCC unroll 8
  for (int j = 0; j < Wt; ++j)
    #pragma GCC unroll 8
    for (int j2 = 0; j2 < j; ++j2) l[j][j2] = c[j + j2 * lda];
}

// Rows [m0, m) of the Wt columns at x (column j at x + j·lda) := X L⁻ᵀ for the Wt × Wt lower
// triangle at c (L(j, j2) = c[j + j2·lda]; inv[j] = 1 / L(j, j)), row by row:
// y_j = (x_j − Σ_{j2<j} L(j, j2) y_j2) · inv[j], the sum as fused multiply-adds in j2 order —
// four rows per vector, then one by one in the same operations (the bits do not depend on which).
template <int Wt>
__attribute__((target("avx2,fma"))) inline void solve_rows_lt(double* x, Index lda, Index m0, Index m, const double* c,
                                                               const double* inv) {
  double l[Wt][Wt];
  strict_lower<Wt>(c, lda, l);
  Index i = m0;
  for (; i + 4 <= m; i += 4) {
    __m256d y[Wt];
    #pragma GCC unroll 8
    for (int j = 0; j < Wt; ++j) {
      __m256d t = _mm256_loadu_pd(x + j * lda + i);
      #pragma GCC unroll 8
      for (int j2 = 0; j2 < j; ++j2) t = _mm256_fnmadd_pd(_mm256_set1_pd(l[j][j2]), y[j2], t);
      y[j] = _mm256_mul_pd(t, _mm256_set1_pd(inv[j]));
      _mm256_storeu_pd(x + j * lda + i, y[j]);
    }
  }
  for (; i < m; ++i) {
    double y[Wt];
    #pragma GCC unroll 8
    for (int j = 0; j < Wt; ++j) {
      double t = x[j * lda + i];
      #pragma GCC unroll 8
      for (int j2 = 0; j2 < j; ++j2) t = std::fma(-l[j][j2], y[j2], t);
      y[j] = t * inv[j];
      x[j * lda + i] = y[j];
    }
  }
}

// The same solve eight rows per 512-bit vector (the same operations on each entry, so the same
// bits), the last rows < 8 by solve_rows_lt.
template <int Wt>
__attribute__((target("avx512f,avx2,fma"))) inline void solve_rows_lt_wide(double* x, Index lda, Index m0, Index m,
                                                                             const double* c, const double* inv) {
  double l[Wt][Wt];
  strict_lower<Wt>(c, lda, l);
  Index i = m0;
  for (; i + 8 <= m; i += 8) {
    __m512d y[Wt];
    #pragma GCC unroll 8
    for (int j = 0; j < Wt; ++j) {
      __m512d t = _mm512_loadu_pd(x + j * lda + i);
      #pragma GCC unroll 8
      for (int j2 = 0; j2 < j; ++j2) t = _mm512_fnmadd_pd(_mm512_set1_pd(l[j][j2]), y[j2], t);
      y[j] = _mm512_mul_pd(t, _mm512_set1_pd(inv[j]));
      _mm512_storeu_pd(x + j * lda + i, y[j]);
    }
  }
  if (i < m) solve_rows_lt<Wt>(x, lda, i, m, c, inv);
}

// The level's row solve (an AVX2-targeted dispatcher, so that the AVX2 one stays inlinable there)
template <int Wt>
__attribute__((target("avx2,fma"))) inline void solve_rows(int simd, double* x, Index lda, Index m0, Index m,
                                                            const double* c, const double* inv) {
  if (simd >= 2)
    solve_rows_lt_wide<Wt>(x, lda, m0, m, c, inv);
  else
    solve_rows_lt<Wt>(x, lda, m0, m, c, inv);
}

// One column panel of a supernode (`rows` rows from its diagonal, b ≤ kPanel columns, entry (i, j)
// at a[i + j·lda]; the updates from the columns left of the panel are in): L of its b × b diagonal
// block and of the rows below, left-looking in blocks of eight columns. Each block's columns take
// the products of the panel's earlier columns over all its rows in one tile product (the level's
// kernel: the same bits at each level), then its own triangle is factored column by column and
// the rows below it solved row by row (solve_rows_lt). Returns −1 or the first column (from the
// panel's) whose pivot is not a positive number.
__attribute__((target("avx2,fma"))) Index panel_llt_avx2(double* a, Index lda, Index rows, Index b, int simd) {
  constexpr Index kW = 8;
  for (Index jb = 0; jb < b; jb += kW) {
    const Index w = std::min(kW, b - jb), m = rows - jb;
    double* c = a + jb + jb * lda;  // the block's diagonal entry (jb, jb)
    if (jb > 0) (simd >= 2 ? sub_avx512 : sub_avx2)(m, w, jb, a + jb, lda, a + jb, lda, 1, c, lda, true, false);
    double inv[kW];
    for (Index j = 0; j < w; ++j) {
      double* cj = c + j * lda;
      for (Index j2 = 0; j2 < j; ++j2) {
        const double l = c[j + j2 * lda];
        const double* c2 = c + j2 * lda;
        for (Index i = j; i < w; ++i) cj[i] = std::fma(-c2[i], l, cj[i]);
      }
      const double djj = cj[j];
      if (!(djj > 0.0) || !std::isfinite(djj)) return jb + j;
      const double d = std::sqrt(djj);
      inv[j] = 1.0 / d;
      cj[j] = d;
      for (Index i = j + 1; i < w; ++i) cj[i] *= inv[j];
    }
    // the rows below the block's triangle (eight per vector at level 2: the same bits)
    switch (w) {
      case 8: solve_rows<8>(simd, c, lda, w, m, c, inv); break;
      case 7: solve_rows<7>(simd, c, lda, w, m, c, inv); break;
      case 6: solve_rows<6>(simd, c, lda, w, m, c, inv); break;
      case 5: solve_rows<5>(simd, c, lda, w, m, c, inv); break;
      case 4: solve_rows<4>(simd, c, lda, w, m, c, inv); break;
      case 3: solve_rows<3>(simd, c, lda, w, m, c, inv); break;
      case 2: solve_rows<2>(simd, c, lda, w, m, c, inv); break;
      default: solve_rows<1>(simd, c, lda, w, m, c, inv); break;
    }
  }
  return -1;
}
#endif

// The dense part of one supernode: P (nr × nc, nr ≥ nc) holds [A11; A21] with the descendants'
// updates subtracted; afterwards [L11; L21] with L11 L11ᵀ = A11, L21 = A21 L11⁻ᵀ. Left-looking
// over column panels. Returns −1 or the failing column.
Index panel_cholesky(Block& P, int simd) {
  const Index nr = P.rows(), nc = P.cols();
  for (Index k = 0; k < nc; k += kPanel) {
    const Index b = std::min(kPanel, nc - k);
    sub_abt_lower(P.block(k, k, nr - k, b), P.block(k, 0, nr - k, k), P.block(k, 0, b, k), simd);
#if HYPLAN_SUPERNODAL_AVX2
    if (simd) {
      const Index info = panel_llt_avx2(&P(k, k), P.outerStride(), nr - k, b, simd);
      if (info >= 0) return k + info;
      continue;
    }
#endif
    auto D = P.block(k, k, b, b);
    const Index info = Eigen::internal::llt_inplace<double, Eigen::Lower>::unblocked(D);
    if (info >= 0) return k + info;
    // Eigen's test (pivot ≤ 0) lets a NaN pivot through (an overflowing update of a finite but
    // indefinite matrix): a pivot that is not a positive number fails here
    for (Index j = 0; j < b; ++j)
      if (!(D(j, j) > 0.0) || !std::isfinite(D(j, j))) return k + j;
    const Index rest = nr - k - b;
    if (rest == 0) continue;
    const Index step = std::max<Index>(1, kStackDoubles / b);
    for (Index i = 0; i < rest; i += step) {
      auto R = P.block(k + b + i, k, std::min(step, rest - i), b);
      D.triangularView<Eigen::Lower>().transpose().template solveInPlace<Eigen::OnTheRight>(R);
    }
  }
  return -1;
}
}  // namespace

void SupernodalLlt::analyze(int n, int nsuper, const int* super, const int* pi, const int* px,
                            const int* s) {
  // built aside: a rejected analysis leaves this factor as it was
  SupernodalLlt next;
  next.simd_ = simd_;
  next.wide_ = wide_;
  next.build(n, nsuper, super, pi, px, s);
  *this = std::move(next);
}

void SupernodalLlt::build(int n, int nsuper, const int* super, const int* pi, const int* px, const int* s) {
  HYPLAN_THROW_UNLESS(n >= 0 && nsuper >= 0 && (nsuper > 0 || n == 0),
                      "SupernodalLlt: " << n << " columns in " << nsuper << " supernodes");
  HYPLAN_THROW_UNLESS(super[0] == 0 && super[nsuper] == n && pi[0] == 0 && px[0] == 0,
                      "SupernodalLlt: the supernode arrays do not start at 0 or end at column " << n);
  for (int t = 0; t < nsuper; ++t) {
    const int nc = super[t + 1] - super[t], nr = pi[t + 1] - pi[t];
    HYPLAN_THROW_UNLESS(nc > 0 && nr >= nc && px[t + 1] - px[t] == nc * nr,
                        "SupernodalLlt: supernode " << t << " has " << nc << " columns, " << nr
                                                    << " rows and " << px[t + 1] - px[t] << " values");
    for (int i = 0; i < nr; ++i) {
      const int r = s[pi[t] + i];
      const bool ok = i < nc ? r == super[t] + i : r >= super[t + 1] && r < n && r > s[pi[t] + i - 1];
      HYPLAN_THROW_UNLESS(ok, "SupernodalLlt: supernode " << t << ": row " << r << " at place " << i
                                                          << " (own columns first, then sorted rows below)");
    }
  }
  n_ = n;
  nsuper_ = nsuper;
  sym_->super.assign(super, super + nsuper + 1);
  sym_->pi.assign(pi, pi + nsuper + 1);
  sym_->px.assign(px, px + nsuper + 1);
  sym_->s.assign(s, s + pi[nsuper]);
  sym_->supermap.assign(n, 0);
  for (int t = 0; t < nsuper; ++t) std::fill(sym_->supermap.begin() + super[t], sym_->supermap.begin() + super[t + 1], t);

  // The update schedule: the rows of descendant d below its own columns fall, in runs, into the
  // columns of later supernodes t; each run [p1, p2) is one update of t by d, and the rows of d
  // from p1 on are the rows of that product.
  std::vector<std::vector<std::array<int, 3>>> updates(nsuper);
  for (int d = 0; d < nsuper; ++d) {
    const int nc = sym_->super[d + 1] - sym_->super[d], nr = sym_->pi[d + 1] - sym_->pi[d];
    const int* rows = sym_->s.data() + sym_->pi[d];
    for (int p = nc; p < nr;) {
      const int t = sym_->supermap[rows[p]];
      int q = p;
      while (q < nr && rows[q] < sym_->super[t + 1]) ++q;
      updates[t].push_back({d, p, q});
      p = q;
    }
  }
  sym_->up_ptr.assign(nsuper + 1, 0);
  sym_->up_d.clear();
  sym_->up_p1.clear();
  sym_->up_p2.clear();
  sym_->up_contig.clear();
  sym_->up_rel.clear();
  sym_->rel.clear();
  std::vector<int> place(n, -1);
  Eigen::Index work = 0;
  for (int t = 0; t < nsuper; ++t) {
    const int nr = sym_->pi[t + 1] - sym_->pi[t];
    for (int i = 0; i < nr; ++i) place[sym_->s[sym_->pi[t] + i]] = i;
    for (const auto& [d, p1, p2] : updates[t]) {
      const int nrd = sym_->pi[d + 1] - sym_->pi[d];
      const int* rows = sym_->s.data() + sym_->pi[d];
      sym_->up_d.push_back(d);
      sym_->up_p1.push_back(p1);
      sym_->up_p2.push_back(p2);
      sym_->up_rel.push_back(static_cast<long>(sym_->rel.size()));
      const int r0 = place[rows[p1]];
      bool contig = true;
      for (int i = p1; i < nrd; ++i) {
        const int r = place[rows[i]];
        HYPLAN_THROW_UNLESS(r >= 0, "SupernodalLlt: row " << rows[i] << " of supernode " << d
                                                         << " is not a row of its ancestor " << t
                                                         << " (not a Cholesky pattern)");
        contig = contig && r == r0 + (i - p1);
        sym_->rel.push_back(r);
      }
      sym_->up_contig.push_back(contig ? 1 : 0);
      if (!contig) work = std::max<Eigen::Index>(work, Eigen::Index(nrd - p1) * (p2 - p1));
    }
    sym_->up_ptr[t + 1] = static_cast<int>(sym_->up_d.size());
    for (int i = 0; i < nr; ++i) place[sym_->s[sym_->pi[t] + i]] = -1;
  }
  x_.assign(static_cast<size_t>(sym_->px[nsuper]), 0.0);
  sym_->map_ptr.clear();  // set_value_map() is needed again
  sym_->map_src.clear();
  sym_->map_dst.clear();
  work_.assign(static_cast<size_t>(work), 0.0);
  active_.assign(n, 0);
  reached_.assign(static_cast<size_t>(nsuper), 0);
}

bool SupernodalLlt::simd_available() { return cpu_has_avx2_fma(); }

void SupernodalLlt::use_simd(bool on) { simd_ = on && cpu_has_avx2_fma(); }

bool SupernodalLlt::wide_available() {
#if HYPLAN_SUPERNODAL_AVX2
  return cpu_has_avx2_fma() && cpu_has_avx512f();
#else
  return false;
#endif
}

bool SupernodalLlt::wide_pays() { return wide_available() && cpu_wide_fma_pays(); }

void SupernodalLlt::use_wide(bool on) { wide_ = on && wide_available(); }

long SupernodalLlt::position(int row, int col) const {
  if (!sym_) return -1;
  if (col < 0 || col >= n_ || row < col || row >= n_) return -1;
  const int t = sym_->supermap[col];
  const int* first = sym_->s.data() + sym_->pi[t];
  const int* last = sym_->s.data() + sym_->pi[t + 1];
  const int* it = std::lower_bound(first, last, row);
  if (it == last || *it != row) return -1;
  const long nr = sym_->pi[t + 1] - sym_->pi[t];
  return sym_->px[t] + (col - sym_->super[t]) * nr + (it - first);
}

double* SupernodalLlt::scratch(Eigen::Index size) {
  if (static_cast<Eigen::Index>(work_.size()) < size) work_.resize(static_cast<size_t>(size));
  return work_.data();
}

void SupernodalLlt::share_analysis(const SupernodalLlt& other) {
  HYPLAN_DEMAND(other.sym_ != nullptr);  // (a moved-from factor has no analysis)
  if (&other == this) return;
  n_ = other.n_;
  nsuper_ = other.nsuper_;
  simd_ = other.simd_;
  wide_ = other.wide_;
  sym_ = other.sym_;
  x_.clear();  // allocated by the first factorize()
  work_.assign(other.work_.size(), 0.0);
  active_.assign(other.active_.size(), 0);
  reached_.assign(other.reached_.size(), 0);
}

void SupernodalLlt::set_value_map(const long* dest, long count) {
  HYPLAN_DEMAND(sym_ != nullptr);
  const long size = stored();
  HYPLAN_THROW_UNLESS(count >= 0 && count <= std::numeric_limits<int>::max(),
                      "SupernodalLlt: " << count << " values (at most " << std::numeric_limits<int>::max() << ")");
  for (long k = 0; k < count; ++k)  // checked first: a rejected map leaves the previous one
    HYPLAN_THROW_UNLESS(dest[k] < size, "SupernodalLlt: value " << k << " goes to place " << dest[k]
                                                               << ", outside the factor's " << size);
  if (sym_.use_count() > 1) sym_ = std::make_shared<Symbolic>(*sym_);  // shared analyses stay as they are
  sym_->map_ptr.assign(static_cast<size_t>(nsuper_) + 1, 0);
  std::vector<int> owner(static_cast<size_t>(count), -1);
  for (long k = 0; k < count; ++k) {
    if (dest[k] < 0) continue;
    const int t = static_cast<int>(std::upper_bound(sym_->px.begin(), sym_->px.end(), dest[k]) - sym_->px.begin()) - 1;
    owner[static_cast<size_t>(k)] = t;
    ++sym_->map_ptr[static_cast<size_t>(t) + 1];
  }
  for (int t = 0; t < nsuper_; ++t) sym_->map_ptr[t + 1] += sym_->map_ptr[t];
  sym_->map_src.assign(static_cast<size_t>(sym_->map_ptr[nsuper_]), 0);
  sym_->map_dst.assign(sym_->map_src.size(), 0);
  std::vector<long> fill(sym_->map_ptr.begin(), sym_->map_ptr.end() - 1);
  for (long k = 0; k < count; ++k) {
    const int t = owner[static_cast<size_t>(k)];
    if (t < 0) continue;
    const long e = fill[static_cast<size_t>(t)]++;
    sym_->map_src[e] = static_cast<int>(k);
    sym_->map_dst[e] = static_cast<int>(dest[k]);  // (< stored(), an int)
  }
}

int SupernodalLlt::factorize(const double* values, const long* dest, long count) {
  set_value_map(dest, count);
  return factorize(values);
}

namespace {
// col[rel[i]] += c[i], i < count (rows of a target column; the pointers do not overlap)
inline void scatter_add(double* __restrict col, const int* __restrict rel, const double* __restrict c, int count) {
  int i = 0;
  for (; i + 4 <= count; i += 4) {
    const int r0 = rel[i], r1 = rel[i + 1], r2 = rel[i + 2], r3 = rel[i + 3];
    const double c0 = c[i], c1 = c[i + 1], c2 = c[i + 2], c3 = c[i + 3];
    col[r0] += c0;
    col[r1] += c1;
    col[r2] += c2;
    col[r3] += c3;
  }
  for (; i < count; ++i) col[rel[i]] += c[i];
}
}  // namespace

int SupernodalLlt::factorize(const double* values) { return factorize(values, nullptr); }

int SupernodalLlt::factorize(const double* values, double* x) {
  HYPLAN_DEMAND(sym_ != nullptr && static_cast<int>(sym_->map_ptr.size()) == nsuper_ + 1);
  Eigen::Map<MatX> X(x, x ? n_ : 0, 1);
  if (static_cast<long>(x_.size()) != stored()) x_.assign(static_cast<size_t>(stored()), 0.0);  // (share_analysis)
  for (int t = 0; t < nsuper_; ++t) {
    const int k1 = sym_->super[t], nc = sym_->super[t + 1] - k1, nr = sym_->pi[t + 1] - sym_->pi[t];
    Block Lt(x_.data() + sym_->px[t], nr, nc);
    Lt.setZero();
    for (long e = sym_->map_ptr[t]; e < sym_->map_ptr[t + 1]; ++e) x_[static_cast<size_t>(sym_->map_dst[e])] += values[sym_->map_src[e]];
    for (int u = sym_->up_ptr[t]; u < sym_->up_ptr[t + 1]; ++u) {
      const int d = sym_->up_d[u], p1 = sym_->up_p1[u], p2 = sym_->up_p2[u];
      const int nrd = sym_->pi[d + 1] - sym_->pi[d], ncd = sym_->super[d + 1] - sym_->super[d];
      const ConstBlock Ld(x_.data() + sym_->px[d], nrd, ncd);
      const int m = nrd - p1, w = p2 - p1;
      const int* rel = sym_->rel.data() + sym_->up_rel[u];
      if (sym_->up_contig[u]) {
        // the descendant's rows are consecutive rows of t: subtract in place (the part above the
        // diagonal of t's diagonal block is computed too and never read)
        sub_abt_lower(Lt.block(rel[0], rel[0], m, w), Ld.middleRows(p1, m), Ld.middleRows(p1, w), level());
#if HYPLAN_SUPERNODAL_AVX2
      } else if (level() >= 2 && ncd <= kDepthChunk) {
        // the product's tiles added straight into t's rows (the same bits as the scratch below)
        sub_scatter_avx512(m, w, ncd, Ld.data() + p1, nrd, rel, Lt.data(), nr);
#endif
      } else {
        // C = −(the product) in scratch (written, not accumulated), then added to t's rows
        // (at level 1, measured: copying runs of consecutive rows as vectors is slower than this
        // scalar loop; level 2 adds its tiles straight into the rows, above)
        Block C(work_.data(), m, w);
        sub_abt_lower(C, Ld.middleRows(p1, m), Ld.middleRows(p1, w), level(), true);
        for (int j = 0; j < w; ++j)
          scatter_add(Lt.data() + static_cast<Eigen::Index>(rel[j]) * nr, rel + j, &C(j, j), m - j);
      }
    }
    const Index info = panel_cholesky(Lt, level());
    if (info >= 0) return k1 + static_cast<int>(info);
    if (x) forward_turn(t, X);  // lower_solve_in_place's step, now that t is factored
  }
  return -1;
}

void SupernodalLlt::forward_supernode(int t, Ref<MatX> X) {
  const int k1 = sym_->super[t], nc = sym_->super[t + 1] - k1, nr = sym_->pi[t + 1] - sym_->pi[t], nb = nr - nc;
  const ConstBlock Lt(x_.data() + sym_->px[t], nr, nc);
  auto X1 = X.middleRows(k1, nc);
  const Eigen::Index ncols = X.cols();
  Block W(scratch(nb * ncols), nb, ncols);  // W = −L21 X1 (the new X1)
#if HYPLAN_SUPERNODAL_AVX2
  if (simd_ && ncols == 1) {
    forward_one_avx2(nr, nc, Lt.data(), nr, X1.data(), W.data());
  } else
#endif
  {
    lower_solve(Lt.topRows(nc), X1, false, level());
    if (nb == 0) return;
    sub_ab(W, Lt.bottomRows(nb), X1, level(), true);
  }
  // added to X's rows below (each entry one addition)
  const int* below = sym_->s.data() + sym_->pi[t] + nc;
  for (Eigen::Index c = 0; c < ncols; ++c) {
    double* x = X.data() + c * X.outerStride();
    const double* w = W.data() + c * nb;
    for (int i = 0; i < nb; ++i) x[below[i]] += w[i];
  }
}

void SupernodalLlt::forward_turn(int t, Ref<MatX> X) {
  // a supernode whose rows of X are all zero when its turn comes would leave X as it is
  // (L₁₁⁻¹ 0 = 0, nothing to subtract below): skipped, which is exact. Right-hand sides that
  // live on the rows eliminated last (the corrective motion's Hᵀλ) reach only the trailing ones.
  const int k1 = sym_->super[t], nc = sym_->super[t + 1] - k1;
  if (!(X.middleRows(k1, nc).array() == 0.0).all()) forward_supernode(t, X);
}

void SupernodalLlt::solve_in_place(Ref<MatX> X) {
  lower_solve_in_place(X);
  upper_solve_in_place(X);
}

void SupernodalLlt::lower_solve_in_place(Ref<MatX> X) {
  HYPLAN_DEMAND(sym_ != nullptr && static_cast<long>(x_.size()) == stored());  // factorized
  HYPLAN_DEMAND(X.rows() == n_);
  for (int t = 0; t < nsuper_; ++t) forward_turn(t, X);
}

void SupernodalLlt::upper_solve_in_place(Ref<MatX> X) {
  HYPLAN_DEMAND(sym_ != nullptr && static_cast<long>(x_.size()) == stored());  // factorized
  HYPLAN_DEMAND(X.rows() == n_);
  const Eigen::Index ncols = X.cols();
  for (int t = nsuper_ - 1; t >= 0; --t) {
    const int k1 = sym_->super[t], nc = sym_->super[t + 1] - k1, nr = sym_->pi[t + 1] - sym_->pi[t], nb = nr - nc;
    const ConstBlock Lt(x_.data() + sym_->px[t], nr, nc);
    auto X1 = X.middleRows(k1, nc);
    if (nb > 0) {
      Block G(scratch(nb * ncols), nb, ncols);
      const int* below = sym_->s.data() + sym_->pi[t] + nc;
      for (int i = 0; i < nb; ++i) G.row(i) = X.row(below[i]);
#if HYPLAN_SUPERNODAL_AVX2
      if (simd_ && ncols == 1)
        sub_atx_avx2(nb, nc, Lt.data() + nc, nr, G.data(), X1.data());
      else
#endif
        sub_product(X1, Lt.bottomRows(nb).transpose(), G);
    }
#if HYPLAN_SUPERNODAL_AVX2
    if (simd_ && ncols == 1) {
      solve_lt_one_avx2(nc, Lt.data(), nr, X1.data());
      continue;
    }
#endif
    lower_solve(Lt.topRows(nc), X1, true, level());
  }
}

void SupernodalLlt::reach(const int* nonzero_rows, int count, std::vector<int>& rows) {
  HYPLAN_DEMAND(sym_ != nullptr);
  std::fill(reached_.begin(), reached_.end(), 0);
  for (int i = 0; i < count; ++i) {
    HYPLAN_DEMAND(nonzero_rows[i] >= 0 && nonzero_rows[i] < n_);
    reached_[static_cast<size_t>(sym_->supermap[nonzero_rows[i]])] = 1;
  }
  // the reach of a column of L is its path to the root; a supernode's parent holds the first row
  // below its diagonal block, and parents come later in the order
  rows.clear();
  for (int t = 0; t < nsuper_; ++t) {
    if (!reached_[static_cast<size_t>(t)]) continue;
    const int nc = sym_->super[t + 1] - sym_->super[t];
    if (sym_->pi[t] + nc < sym_->pi[t + 1]) reached_[static_cast<size_t>(sym_->supermap[sym_->s[sym_->pi[t] + nc]])] = 1;
    for (int k = sym_->super[t]; k < sym_->super[t + 1]; ++k) rows.push_back(k);
  }
}

void SupernodalLlt::forward_reached(Ref<MatX> X) {
  HYPLAN_DEMAND(sym_ != nullptr && static_cast<long>(x_.size()) == stored());  // factorized
  HYPLAN_DEMAND(X.rows() == n_);
  if (X.cols() == 0) return;
  for (int t = 0; t < nsuper_; ++t)
    if (reached_[static_cast<size_t>(t)]) forward_supernode(t, X);
}

void SupernodalLlt::forward_in_place(Ref<MatX> X, std::vector<int>& rows) {
  HYPLAN_DEMAND(sym_ != nullptr && static_cast<long>(x_.size()) == stored());  // factorized
  HYPLAN_DEMAND(X.rows() == n_);
  rows.clear();
  if (X.cols() == 0) return;
  for (int k = 0; k < n_; ++k) active_[k] = X.row(k).cwiseAbs().maxCoeff() > 0 ? 1 : 0;
  for (int t = 0; t < nsuper_; ++t) {
    const int k1 = sym_->super[t], k2 = sym_->super[t + 1];
    if (std::find(active_.begin() + k1, active_.begin() + k2, 1) == active_.begin() + k2) continue;
    forward_supernode(t, X);
    for (int k = k1; k < k2; ++k) rows.push_back(k);
    for (int p = sym_->pi[t] + (k2 - k1); p < sym_->pi[t + 1]; ++p) active_[sym_->s[p]] = 1;
  }
}

}  // namespace hyplan
