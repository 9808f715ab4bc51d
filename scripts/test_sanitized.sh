#!/usr/bin/env bash
# Builds hyplan with AddressSanitizer + UndefinedBehaviorSanitizer into ./build-asan and runs the whole
# test suite under them (all but the install test, which packages the Release build). A unity build
# at -O1 keeps the sanitized build within CI's time (docs/hardening.md).
#   ASAN_JOBS=1 bash scripts/test_sanitized.sh       build parallelism (default: nproc)
#   ASAN_TARGETS="test_core test_io" bash ...        build and run only these test executables
#   bash scripts/test_sanitized.sh -R Scene          extra ctest arguments
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BUILD_DIR="${ASAN_BUILD_DIR:-$here/build-asan}"
jobs="${ASAN_JOBS:-$(nproc 2>/dev/null || echo 2)}"
generator=()
command -v ninja >/dev/null && generator=(-G Ninja)
# configured every time (cheap when nothing changed), so an older build-asan gets these settings
generator_in_cache=$(grep -s '^CMAKE_GENERATOR:' "$BUILD_DIR/CMakeCache.txt" | cut -d= -f2 || true)
[ -n "$generator_in_cache" ] && generator=(-G "$generator_in_cache")
cmake -S "$here" -B "$BUILD_DIR" "${generator[@]}" -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=-O1 -g1 -DNDEBUG" -DCMAKE_UNITY_BUILD=ON \
  -DCMAKE_UNITY_BUILD_BATCH_SIZE=8 -DHYPLAN_PCH=OFF -DHYPLAN_SANITIZE=ON -DHYPLAN_BUILD_BENCHMARKS=OFF >/dev/null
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
exclude="${ASAN_EXCLUDE:-install}"
# with ASAN_TARGETS the other executables are not built: their placeholder tests are skipped
[ -n "${ASAN_TARGETS:-}" ] && exclude="$exclude|_NOT_BUILT"
ctest --test-dir "$BUILD_DIR" --output-on-failure -j "$(nproc 2>/dev/null || echo 2)" \
  -E "$exclude" "$@"
echo "test_sanitized: tests $(( $(date +%s) - start )) s"
