#!/usr/bin/env bash
# Builds one libFuzzer target (clang, ASan+UBSan, into ./build-fuzz) and runs it for SECONDS with a
# corpus seeded from the shipped data. Not part of CI (docs/hardening.md).
#   bash scripts/fuzz.sh TARGET SECONDS [extra libFuzzer flags]
#   TARGET: scene | urdf | mesh | fem_case | qp_case | lcp_case | markups | trajectory
# Crashes/leaks/timeouts land in build-fuzz/artifacts/TARGET/; the grown corpus in
# build-fuzz/corpus/TARGET (kept between runs). Reproduce: build-fuzz/fuzz/fuzz_TARGET FILE
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
target="${1:?usage: fuzz.sh TARGET SECONDS}"
seconds="${2:?usage: fuzz.sh TARGET SECONDS}"
shift 2
BUILD_DIR="${FUZZ_BUILD_DIR:-$here/build-fuzz}"
case "$BUILD_DIR" in /*) ;; *) BUILD_DIR="$PWD/$BUILD_DIR" ;; esac
generator=()
command -v ninja >/dev/null && generator=(-G Ninja)
if [ ! -f "$BUILD_DIR/CMakeCache.txt" ]; then
  CXX="${CXX:-clang++}" cmake -S "$here" -B "$BUILD_DIR" "${generator[@]}" -DHYPLAN_FUZZ=ON \
    "-DHYPLAN_SANITIZERS=${FUZZ_SANITIZERS:-address,undefined}" \
    -DBUILD_SHARED_LIBS=OFF -DHYPLAN_BUILD_TESTS=OFF -DHYPLAN_BUILD_BENCHMARKS=OFF \
    -DCMAKE_BUILD_TYPE=RelWithDebInfo "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=-O1 -g1 -DNDEBUG" >/dev/null
fi
cmake --build "$BUILD_DIR" -j "${FUZZ_JOBS:-1}" --target "fuzz_$target" >"$BUILD_DIR/fuzz_build.log" 2>&1 || {
  tail -n 40 "$BUILD_DIR/fuzz_build.log" >&2
  exit 1
}

seeds="$BUILD_DIR/seeds/$target"
corpus="$BUILD_DIR/corpus/$target"
artifacts="$BUILD_DIR/artifacts/$target"
rm -rf "$seeds"
mkdir -p "$seeds" "$corpus" "$artifacts"
case "$target" in
  scene)
    cp "$here"/data/scenes/*.yaml "$here"/tests/data/scenes/*.yaml "$here"/tests/data/scenes/bad/*.yaml "$seeds"/ ;;
  urdf)
    cp "$here"/data/robots/*.urdf "$here"/tests/data/reference/urdf/*.urdf "$seeds"/ ;;
  mesh)
    # first byte: 0 = .stl, 1 = .obj, 2 = .ply
    i=0
    for f in "$here"/tests/data/scenes/meshes/*.stl "$here"/data/meshes/*.stl; do
      { printf '\x00'; cat "$f"; } >"$seeds/stl_$i"; i=$((i + 1))
    done
    printf '\x01v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n' >"$seeds/tet.obj"
    printf '\x02ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n' >"$seeds/tri.ply" ;;
  fem_case)
    cp "$here"/tests/data/reference/fem/*.json "$seeds"/ ;;
  qp_case)
    cp "$here"/tests/data/reference/qp/*.json "$seeds"/ ;;
  lcp_case)
    cp "$here"/tests/data/reference/lcp/*.json "$seeds"/ ;;
  markups)
    # first byte: 0 = .mrk.json, 1 = .fcsv
    i=0
    for f in $(find "$here"/data "$here"/tests/data -name '*.mrk.json' | sort); do
      { printf '\x00'; cat "$f"; } >"$seeds/json_$i"; i=$((i + 1))
    done
    for f in $(find "$here"/data "$here"/tests/data -name '*.fcsv' | sort); do
      { printf '\x01'; cat "$f"; } >"$seeds/fcsv_$i"; i=$((i + 1))
    done ;;
  trajectory)
    # first byte: joint count − 1 (arm5: 4)
    printf '\x04t,q0,q1,q2,q3,q4\n0,0,0,0,0,0\n0.01,0.001,-0.002,0,0,0.1\n' >"$seeds/time.csv"
    printf '\x04# no header\n0 0 0 0 0\n0.1,0.2,0.3,0.4,0.5\n' >"$seeds/plain.csv"
    printf '\x04{"joints": [[0, 0, 0, 0, 0], [0.01, 0, 0, 0, 0]]}' >"$seeds/obj.json"
    printf '\x01[[0, 1], [2, 3]]' >"$seeds/list.json" ;;
  *) echo "fuzz.sh: unknown target '$target'" >&2; exit 2 ;;
esac
regressions="$here/tests/data/fuzz_regressions/$target"
[ -d "$regressions" ] && cp "$regressions"/* "$seeds"/ 2>/dev/null || true

export ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=1}"
export LSAN_OPTIONS="${LSAN_OPTIONS:-suppressions=$here/tests/fuzz/lsan.supp}"
export UBSAN_OPTIONS="${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}"
# -jobs=N writes fuzz-K.log into the working directory: keep those in the build directory
# (so relative paths among the extra libFuzzer flags resolve from the build directory too)
cd "$BUILD_DIR"
# timeout: a hang is a finding; rss/malloc limit: an input that makes hyplan allocate gigabytes is too
exec "$BUILD_DIR/fuzz/fuzz_$target" -max_total_time="$seconds" -timeout="${FUZZ_TIMEOUT:-10}" \
  -rss_limit_mb="${FUZZ_RSS_MB:-2048}" -max_len="${FUZZ_MAX_LEN:-65536}" -print_final_stats=1 \
  -artifact_prefix="$artifacts/" "$@" "$corpus" "$seeds"
