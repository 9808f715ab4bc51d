#pragma once
/// @file cpu.hpp
/// What the processor can do beyond the baseline the library is compiled for (x86-64): the few
/// hot kernels that have hand-vectorized AVX2 + FMA versions (supernodal factorization updates,
/// rotated stiffness blocks) pick them at run time from this.

namespace hyplan {

/// True when the environment variable HYPLAN_KERNELS is "portable" (read once, at the first
/// call): the vectorized kernels below are then never chosen, whatever the processor, so a plan
/// runs on the portable code every x86-64 machine (and every other architecture) runs.
bool portable_kernels_forced();

/// True on x86-64 processors with AVX2 and FMA (checked once), unless portable_kernels_forced().
bool cpu_has_avx2_fma();
/// True on x86-64 processors with AVX-512F (checked once), unless portable_kernels_forced().
bool cpu_has_avx512f();
/// True when cpu_has_avx512f() and 512-bit fused multiply-adds run at full width here: timed once
/// per process (eight independent chains of 512-bit against 256-bit FMAs, best of several rounds),
/// true when the 512-bit ones give at least 1.5 times the flops. Processors that split them in two
/// halves (or slow their clock for them) gain nothing from the AVX-512 kernels, so those keep the
/// AVX2 ones. Which kernels run never changes a result: each AVX-512 kernel computes every value
/// by its AVX2 twin's operations.
bool cpu_wide_fma_pays();

}  // namespace hyplan
