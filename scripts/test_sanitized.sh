#!/usr/bin/env bash
# Builds hyplan with AddressSanitizer + UndefinedBehaviorSanitizer into ./build-asan and runs the unit
# tests under them (the long plan regressions and the install test are left to the Release run).
#   ASAN_JOBS=1 bash scripts/test_sanitized.sh       build parallelism (default: nproc)
#   ASAN_TARGETS="test_core test_io" bash ...        build and run only these test executables
#   bash scripts/test_sanitized.sh -R Scene          extra ctest arguments
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BUILD_DIR="${ASAN_BUILD_DIR:-$here/build-asan}"
jobs="${ASAN_JOBS:-$(nproc 2>/dev/null || echo 2)}"
generator=()
command -v ninja >/dev/null && generator=(-G Ninja)
if [ ! -f "$BUILD_DIR/CMakeCache.txt" ]; then
  cmake -S "$here" -B "$BUILD_DIR" "${generator[@]}" -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=-O2 -g1 -DNDEBUG" \
    -DHYPLAN_SANITIZE=ON -DHYPLAN_BUILD_BENCHMARKS=OFF >/dev/null
fi
start=$(date +%s)
targets=()
for t in ${ASAN_TARGETS:-}; do targets+=(--target "$t"); done
cmake --build "$BUILD_DIR" -j "$jobs" "${targets[@]}" >"$BUILD_DIR/build.log" 2>&1 || {
  tail -n 60 "$BUILD_DIR/build.log" >&2
  echo "test_sanitized: build failed (full log: $BUILD_DIR/build.log)" >&2
  exit 1
}
echo "test_sanitized: build $(( $(date +%s) - start )) s"
# leaks are findings too; a UB report aborts the test (-fno-sanitize-recover=undefined)
export ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=1:strict_string_checks=1}"
export LSAN_OPTIONS="${LSAN_OPTIONS:-suppressions=$here/tests/fuzz/lsan.supp}"
export UBSAN_OPTIONS="${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}"
start=$(date +%s)
ctest --test-dir "$BUILD_DIR" --output-on-failure -j "$(nproc 2>/dev/null || echo 2)" \
  -E "${ASAN_EXCLUDE:-BiopsyPlan|CliSweep|PaperFig9|install}|_NOT_BUILT" "$@"
echo "test_sanitized: tests $(( $(date +%s) - start )) s"
