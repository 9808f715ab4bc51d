#include "hyplan/core/cpu.hpp"

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <cstring>

#if defined(__x86_64__)
#include <immintrin.h>
#endif

namespace hyplan {

bool portable_kernels_forced() {
  static const bool yes = [] {
    const char* v = std::getenv("HYPLAN_KERNELS");
    return v != nullptr && std::strcmp(v, "portable") == 0;
  }();
  return yes;
}

bool cpu_has_avx2_fma() {
#if defined(__x86_64__)
  static const bool yes =
      !portable_kernels_forced() && __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  return yes;
#else
  return false;
#endif
}

bool cpu_has_avx512f() {
#if defined(__x86_64__)
  static const bool yes = !portable_kernels_forced() && __builtin_cpu_supports("avx512f");
  return yes;
#else
  return false;
#endif
}

#if defined(__x86_64__)
namespace {
constexpr int kFmaSteps = 40000;  // ~50 µs per timing: a lower clock for 512-bit code (it sets in
                                   // within some µs on the processors that have one) shows in it
// seconds for kFmaSteps × 8 dependent-free FMAs on 4- or 8-wide vectors (the result is kept, so
// the loop is not removed)
__attribute__((target("avx2,fma"))) double time_fma256(double& sink) {
  __m256d a[8];
  for (int i = 0; i < 8; ++i) a[i] = _mm256_set1_pd(1.0 + 1e-3 * i);
  const __m256d m = _mm256_set1_pd(0.999999), c = _mm256_set1_pd(1e-9);
  const auto t0 = std::chrono::steady_clock::now();
  for (int s = 0; s < kFmaSteps; ++s)
    for (int i = 0; i < 8; ++i) a[i] = _mm256_fmadd_pd(a[i], m, c);
  const double t = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  __m256d acc = a[0];
  for (int i = 1; i < 8; ++i) acc = _mm256_add_pd(acc, a[i]);
  alignas(32) double out[4];
  _mm256_store_pd(out, acc);
  sink += out[0];
  return t;
}
// (gcc 12 warns about the undefined upper half inside its own _mm512_reduce_add_pd: a false positive)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wuninitialized"
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
__attribute__((target("avx512f"))) double time_fma512(double& sink) {
  __m512d a[8];
  for (int i = 0; i < 8; ++i) a[i] = _mm512_set1_pd(1.0 + 1e-3 * i);
  const __m512d m = _mm512_set1_pd(0.999999), c = _mm512_set1_pd(1e-9);
  const auto t0 = std::chrono::steady_clock::now();
  for (int s = 0; s < kFmaSteps; ++s)
    for (int i = 0; i < 8; ++i) a[i] = _mm512_fmadd_pd(a[i], m, c);
  const double t = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  __m512d acc = a[0];
  for (int i = 1; i < 8; ++i) acc = _mm512_add_pd(acc, a[i]);
  sink += _mm512_reduce_add_pd(acc);
  return t;
}
#pragma GCC diagnostic pop
}  // namespace
#endif

bool cpu_wide_fma_pays() {
#if defined(__x86_64__)
  static const bool yes = [] {
    if (!cpu_has_avx2_fma() || !cpu_has_avx512f()) return false;
    double sink = 0, t256 = 1e300, t512 = 1e300;
    for (int round = 0; round < 6; ++round) {  // alternately, best of each
      t256 = std::min(t256, time_fma256(sink));
      t512 = std::min(t512, time_fma512(sink));
    }
    // the 512-bit loop does twice the flops: full width when it takes < 2/1.5 of the time
    asm volatile("" : : "x"(sink));  // the chains' results are used: the loops stay
    return t512 * 1.5 < 2 * t256;
  }();
  return yes;
#else
  return false;
#endif
}

}  // namespace hyplan
