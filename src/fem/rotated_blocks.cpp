#include "hyplan/fem/rotated_blocks.hpp"

#include <algorithm>
#include <cstring>

#if defined(__x86_64__)
#include <immintrin.h>
#endif

#include "hyplan/core/check.hpp"
#include "hyplan/core/cpu.hpp"

namespace hyplan {

namespace {

constexpr int kChunk = 40;  // blocks rotated together (an 8-node element's 36 in one go; the temporaries stay in L1)

// acc[pair[b] + k] += (R K_b Rᵀ)_k for nb blocks in structure-of-arrays layout (K[k·nb + b]:
// entry k = c + 3d of block b, column-major 3×3). R is column-major.
[[gnu::always_inline]] inline void rotate_add(const double* R, long nb, const double* K, const int* pair,
                                              double* acc) {
  for (long b0 = 0; b0 < nb; b0 += kChunk) {
    const int m = static_cast<int>(std::min<long>(kChunk, nb - b0));
    double T[9][kChunk], O[9][kChunk];
    // T = K Rᵀ: T(c,d) = Σ_e K(c,e) R(d,e)
    for (int c = 0; c < 3; ++c)
      for (int d = 0; d < 3; ++d) {
        const double r0 = R[d], r1 = R[d + 3], r2 = R[d + 6];
        const double* k0 = K + (c + 0) * nb + b0;
        const double* k1 = K + (c + 3) * nb + b0;
        const double* k2 = K + (c + 6) * nb + b0;
        double* t = T[c + 3 * d];
        for (int b = 0; b < m; ++b) t[b] = k0[b] * r0 + k1[b] * r1 + k2[b] * r2;
      }
    // O = R T: O(a,d) = Σ_c R(a,c) T(c,d)
    for (int a = 0; a < 3; ++a)
      for (int d = 0; d < 3; ++d) {
        const double r0 = R[a], r1 = R[a + 3], r2 = R[a + 6];
        const double* t0 = T[0 + 3 * d];
        const double* t1 = T[1 + 3 * d];
        const double* t2 = T[2 + 3 * d];
        double* o = O[a + 3 * d];
        for (int b = 0; b < m; ++b) o[b] = r0 * t0[b] + r1 * t1[b] + r2 * t2[b];
      }
    for (int b = 0; b < m; ++b) {
      double* a = acc + pair[b0 + b];
      for (int k = 0; k < 9; ++k) a[k] += O[k][b];
    }
  }
}

#if defined(__x86_64__)
// Four blocks per step, all in registers: the nine entries of four blocks are one vector each
// (the SoA layout), R K Rᵀ is 54 fused multiply-adds on them, and two 4×4 transposes turn the
// result back into each block's nine contiguous accumulator values (two vector adds and one scalar
// per block instead of nine scalar ones). The last nb mod 4 blocks take the scalar formula.
// (from block `first` on: rotate_add_avx512 hands over its last nb mod 8 blocks)
__attribute__((target("avx2,fma"))) void rotate_add_avx2(const double* R, long nb, const double* K, const int* pair,
                                                          double* acc, long first = 0) {
  __m256d r[9];
  for (int i = 0; i < 9; ++i) r[i] = _mm256_set1_pd(R[i]);  // R(i, j) = R[i + 3j]
  long b = first;
  for (; b + 4 <= nb; b += 4) {
    __m256d k[9], o[9];
    for (int j = 0; j < 9; ++j) k[j] = _mm256_loadu_pd(K + j * nb + b);  // K(c, e) = k[c + 3e]
    for (int d = 0; d < 3; ++d) {
      // T(c, d) = Σ_e K(c, e) R(d, e), then O(a, d) = Σ_c R(a, c) T(c, d)
      __m256d t[3];
      for (int c = 0; c < 3; ++c)
        t[c] = _mm256_fmadd_pd(k[c + 6], r[d + 6], _mm256_fmadd_pd(k[c + 3], r[d + 3], _mm256_mul_pd(k[c], r[d])));
      for (int a = 0; a < 3; ++a)
        o[a + 3 * d] = _mm256_fmadd_pd(r[a + 6], t[2], _mm256_fmadd_pd(r[a + 3], t[1], _mm256_mul_pd(r[a], t[0])));
    }
    __m256d v[4], u[4];
    for (int q = 0; q < 2; ++q) {
      const __m256d* x = o + 4 * q;
      __m256d* y = q == 0 ? v : u;
      const __m256d t0 = _mm256_unpacklo_pd(x[0], x[1]), t1 = _mm256_unpackhi_pd(x[0], x[1]);
      const __m256d t2 = _mm256_unpacklo_pd(x[2], x[3]), t3 = _mm256_unpackhi_pd(x[2], x[3]);
      y[0] = _mm256_permute2f128_pd(t0, t2, 0x20);
      y[1] = _mm256_permute2f128_pd(t1, t3, 0x20);
      y[2] = _mm256_permute2f128_pd(t0, t2, 0x31);
      y[3] = _mm256_permute2f128_pd(t1, t3, 0x31);
    }
    alignas(32) double last[4];
    _mm256_store_pd(last, o[8]);
    for (int l = 0; l < 4; ++l) {
      double* a = acc + pair[b + l];
      _mm256_storeu_pd(a, _mm256_add_pd(_mm256_loadu_pd(a), v[l]));
      _mm256_storeu_pd(a + 4, _mm256_add_pd(_mm256_loadu_pd(a + 4), u[l]));
      a[8] += last[l];
    }
  }
  for (; b < nb; ++b) {
    double Kb[9], T[9];
    for (int j = 0; j < 9; ++j) Kb[j] = K[j * nb + b];
    for (int c = 0; c < 3; ++c)
      for (int d = 0; d < 3; ++d) T[c + 3 * d] = Kb[c] * R[d] + Kb[c + 3] * R[d + 3] + Kb[c + 6] * R[d + 6];
    double* a = acc + pair[b];
    for (int i = 0; i < 3; ++i)
      for (int d = 0; d < 3; ++d) a[i + 3 * d] += R[i] * T[3 * d] + R[i + 3] * T[1 + 3 * d] + R[i + 6] * T[2 + 3 * d];
  }
}

// The same eight blocks per step with 512-bit vectors (processors whose 512-bit FMAs run at full
// width: half the FMA instructions): the same operations on each block, in the same element order,
// and the last nb mod 8 blocks by rotate_add_avx2 (four at a time, then its scalar formula), so
// the accumulator gets the same bits. An 8 × 8 transpose (three rounds of shuffles) turns the
// first eight entries of the eight blocks into one vector per block; the ninth goes one by one.
// (GCC 12 warns that the shuffles' internal "undefined" source may be used uninitialized: its
// headers' false positive, not this code's; silenced for this function only)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
__attribute__((target("avx512f,avx2,fma"))) void rotate_add_avx512(const double* R, long nb, const double* K,
                                                                   const int* pair, double* acc) {
  __m512d r[9];
  for (int i = 0; i < 9; ++i) r[i] = _mm512_set1_pd(R[i]);
  long b = 0;
  for (; b + 8 <= nb; b += 8) {
    __m512d k[9], o[9];
    for (int j = 0; j < 9; ++j) k[j] = _mm512_loadu_pd(K + j * nb + b);
    for (int d = 0; d < 3; ++d) {
      __m512d t[3];
      for (int c = 0; c < 3; ++c)
        t[c] = _mm512_fmadd_pd(k[c + 6], r[d + 6], _mm512_fmadd_pd(k[c + 3], r[d + 3], _mm512_mul_pd(k[c], r[d])));
      for (int a = 0; a < 3; ++a)
        o[a + 3 * d] = _mm512_fmadd_pd(r[a + 6], t[2], _mm512_fmadd_pd(r[a + 3], t[1], _mm512_mul_pd(r[a], t[0])));
    }
    // o[e] lane l = entry e of block b + l  →  y[l] = entries 0 … 7 of block b + l
    __m512d t[8], s[8], y[8];
    for (int q = 0; q < 4; ++q) {
      t[2 * q] = _mm512_unpacklo_pd(o[2 * q], o[2 * q + 1]);
      t[2 * q + 1] = _mm512_unpackhi_pd(o[2 * q], o[2 * q + 1]);
    }
    for (int q = 0; q < 2; ++q)
      for (int h = 0; h < 2; ++h) {
        s[4 * q + h] = _mm512_shuffle_f64x2(t[4 * q + h], t[4 * q + 2 + h], 0x44);
        s[4 * q + 2 + h] = _mm512_shuffle_f64x2(t[4 * q + h], t[4 * q + 2 + h], 0xEE);
      }
    for (int h = 0; h < 2; ++h) {
      y[0 + h] = _mm512_shuffle_f64x2(s[0 + h], s[4 + h], 0x88);
      y[2 + h] = _mm512_shuffle_f64x2(s[0 + h], s[4 + h], 0xDD);
      y[4 + h] = _mm512_shuffle_f64x2(s[2 + h], s[6 + h], 0x88);
      y[6 + h] = _mm512_shuffle_f64x2(s[2 + h], s[6 + h], 0xDD);
    }
    alignas(64) double last[8];
    _mm512_store_pd(last, o[8]);
    for (int l = 0; l < 8; ++l) {
      double* a = acc + pair[b + l];
      _mm512_storeu_pd(a, _mm512_add_pd(_mm512_loadu_pd(a), y[l]));
      a[8] += last[l];
    }
  }
  // the rest (nb mod 8 blocks) as rotate_add_avx2 does them: its SoA stride is still nb
  if (b < nb) rotate_add_avx2(R, nb, K, pair, acc, b);
}
#pragma GCC diagnostic pop
#endif

void rotate_add_portable(const double* R, long nb, const double* K, const int* pair, double* acc) {
  rotate_add(R, nb, K, pair, acc);
}

}  // namespace

RotatedBlockAssembler::RotatedBlockAssembler(const SpMat& pattern)
    : simd_(cpu_has_avx2_fma()), wide_(cpu_wide_fma_pays()) {
  HYPLAN_THROW_UNLESS(pattern.rows() == pattern.cols() && pattern.isCompressed() && pattern.rows() % 3 == 0,
                      "RotatedBlockAssembler: expected a square compressed pattern of 3 rows per node, got "
                          << pattern.rows() << "x" << pattern.cols());
  n_ = static_cast<int>(pattern.rows());
  const int nodes = n_ / 3;
  outer_.assign(pattern.outerIndexPtr(), pattern.outerIndexPtr() + n_ + 1);
  inner_.assign(pattern.innerIndexPtr(), pattern.innerIndexPtr() + pattern.nonZeros());
  // the lower node pairs (rn ≥ cn) that hold pattern entries, by node column
  pair_outer_.assign(nodes + 1, 0);
  pair_inner_.clear();
  for (int cn = 0; cn < nodes; ++cn) {
    const size_t first = pair_inner_.size();
    for (int c = 3 * cn; c < 3 * cn + 3; ++c)
      for (int p = outer_[c]; p < outer_[c + 1]; ++p)
        if (inner_[p] / 3 >= cn) pair_inner_.push_back(inner_[p] / 3);
    std::sort(pair_inner_.begin() + static_cast<long>(first), pair_inner_.end());
    pair_inner_.erase(std::unique(pair_inner_.begin() + static_cast<long>(first), pair_inner_.end()),
                      pair_inner_.end());
    pair_outer_[cn + 1] = static_cast<int>(pair_inner_.size());
  }
  num_pairs_ = pair_inner_.size();
  // every pattern entry's value in the accumulator: its lower node pair, within a diagonal node
  // block its lower entry (the upper triangle mirrors the lower one)
  src_.assign(inner_.size(), 0);
  for (int c = 0; c < n_; ++c)
    for (int p = outer_[c]; p < outer_[c + 1]; ++p) {
      int r = inner_[p], col = c;
      if (r / 3 < col / 3 || (r / 3 == col / 3 && r < col)) std::swap(r, col);
      const int pr = pair_index(r / 3, col / 3);
      HYPLAN_THROW_UNLESS(pr >= 0, "RotatedBlockAssembler: the pattern is not symmetric (entry ("
                                       << inner_[p] << ", " << c << ") has no mirror image)");
      src_[p] = 9 * pr + (r % 3) + 3 * (col % 3);
    }
}

int RotatedBlockAssembler::pair_index(int rn, int cn) const {
  if (cn < 0 || rn < cn || 3 * rn >= n_) return -1;
  const auto first = pair_inner_.begin() + pair_outer_[cn], last = pair_inner_.begin() + pair_outer_[cn + 1];
  const auto it = std::lower_bound(first, last, rn);
  return it != last && *it == rn ? static_cast<int>(it - pair_inner_.begin()) : -1;
}

int RotatedBlockAssembler::add_element(ConstRef<MatX> K, const std::vector<int>& nodes) {
  const int g = static_cast<int>(nodes.size());
  HYPLAN_THROW_UNLESS(g > 0 && K.rows() == 3 * g && K.cols() == 3 * g,
                      "RotatedBlockAssembler: expected a " << 3 * g << "x" << 3 * g
                                                           << " element stiffness, got " << K.rows()
                                                           << "x" << K.cols());
  for (int a = 0; a < g; ++a) {
    HYPLAN_THROW_UNLESS(nodes[a] >= 0 && 3 * nodes[a] < n_,
                        "RotatedBlockAssembler: node " << nodes[a] << " outside the " << n_ / 3 << "-node pattern");
    for (int b = 0; b < a; ++b)
      HYPLAN_THROW_UNLESS(nodes[a] != nodes[b], "RotatedBlockAssembler: node " << nodes[a] << " repeated");
  }
  const long nb = static_cast<long>(g) * (g + 1) / 2;
  // checked and built aside first: a rejected element leaves the assembler as it was
  std::vector<double> Kb(static_cast<size_t>(9 * nb));
  std::vector<int> pairs(static_cast<size_t>(nb));
  long b = 0;
  for (int j = 0; j < g; ++j)
    for (int i = j; i < g; ++i, ++b) {
      // the block whose global rows are the larger node's lies in the lower triangle; K's block
      // (ri, cj) is then read from its lower node block (i, j) by symmetry when they are swapped
      const bool swap = nodes[i] < nodes[j];
      const int ri = swap ? j : i, cj = swap ? i : j;
      const int rn = nodes[ri], cn = nodes[cj];
      const int pr = pair_index(rn, cn);
      for (int d = 0; d < 3; ++d)
        for (int c = 0; c < 3; ++c) {
          const int row = 3 * rn + c, col = 3 * cn + d;
          const auto first = inner_.begin() + outer_[col], last = inner_.begin() + outer_[col + 1];
          const auto it = std::lower_bound(first, last, row);
          HYPLAN_THROW_UNLESS(pr >= 0 && it != last && *it == row,
                              "RotatedBlockAssembler: entry (" << row << ", " << col << ") is not in the pattern");
          Kb[static_cast<size_t>(c + 3 * d) * nb + b] = swap ? K(3 * cj + d, 3 * ri + c) : K(3 * ri + c, 3 * cj + d);
        }
      pairs[static_cast<size_t>(b)] = 9 * pr;
    }
  // an oriented block set stored already (equal bit for bit) is shared, not stored again
  std::uint64_t hash = 1469598103934665603ULL;  // FNV-1a over the set's bytes
  const auto* bytes = reinterpret_cast<const unsigned char*>(Kb.data());
  for (size_t k = 0; k < Kb.size() * sizeof(double); ++k) hash = (hash ^ bytes[k]) * 1099511628211ULL;
  long k_offset = -1;
  const auto [first, last] = k_sets_.equal_range(hash);
  for (auto it = first; it != last && k_offset < 0; ++it)
    if (it->second.blocks == nb &&
        std::memcmp(K_.data() + it->second.offset, Kb.data(), Kb.size() * sizeof(double)) == 0)
      k_offset = it->second.offset;
  if (k_offset < 0) {
    k_offset = static_cast<long>(K_.size());
    K_.insert(K_.end(), Kb.begin(), Kb.end());
    k_sets_.emplace(hash, StoredSet{k_offset, nb});
  }
  k_offset_.push_back(k_offset);
  pair_.insert(pair_.end(), pairs.begin(), pairs.end());
  offset_.push_back(offset_.back() + nb);
  return elements() - 1;
}

void RotatedBlockAssembler::clear(std::vector<double>& acc) const { acc.assign(accumulator_size(), 0.0); }

void RotatedBlockAssembler::add(int e, const Mat3& R, double* acc) const {
  HYPLAN_ASSERT(e >= 0 && e < elements());
  const long nb = offset_[e + 1] - offset_[e];
  const double* K = K_.data() + k_offset_[static_cast<size_t>(e)];
  const int* pair = pair_.data() + offset_[e];
#if defined(__x86_64__)
  if (simd_ && wide_) return rotate_add_avx512(R.data(), nb, K, pair, acc);
  if (simd_) return rotate_add_avx2(R.data(), nb, K, pair, acc);
#endif
  rotate_add_portable(R.data(), nb, K, pair, acc);
}

void RotatedBlockAssembler::write(const double* acc, double* values) const {
  const size_t nnz = src_.size();
  for (size_t k = 0; k < nnz; ++k) values[k] = acc[src_[k]];
}

void RotatedBlockAssembler::use_simd(bool on) { simd_ = on && cpu_has_avx2_fma(); }

void RotatedBlockAssembler::use_wide(bool on) { wide_ = on && cpu_has_avx512f(); }

}  // namespace hyplan
