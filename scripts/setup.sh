#!/usr/bin/env bash
# Installs the Debian packages hyplan needs (only those missing; quiet unless it fails) and
# builds hyplan (Release by default) into ./build.
#   BUILD_TYPE=Debug bash scripts/setup.sh     another build type
#   BUILD_DIR=build-x bash scripts/setup.sh    another build folder
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BUILD_TYPE="${BUILD_TYPE:-Release}"
BUILD_DIR="${BUILD_DIR:-$here/build}"

packages=(build-essential cmake ninja-build pkg-config
  libeigen3-dev libsuitesparse-dev liburdfdom-dev libassimp-dev libnlopt-cxx-dev
  libyaml-cpp-dev nlohmann-json3-dev libcli11-dev libgtest-dev libgmock-dev libbenchmark-dev
  calculix-ccx python3-jsonschema)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  sudo_cmd=""
  [ "$(id -u)" -ne 0 ] && sudo_cmd="sudo"
  log="$(mktemp)"
  if ! { $sudo_cmd apt-get update -qq && DEBIAN_FRONTEND=noninteractive $sudo_cmd apt-get install -y -qq \
      --no-install-recommends "${missing[@]}"; } >"$log" 2>&1; then
    cat "$log" >&2
    echo "setup: installing ${missing[*]} failed" >&2
    exit 1
  fi
  rm -f "$log"
fi

generator=()
command -v ninja >/dev/null && generator=(-G Ninja)
if [ ! -f "$BUILD_DIR/CMakeCache.txt" ]; then
  cmake -S "$here" -B "$BUILD_DIR" "${generator[@]}" -DCMAKE_BUILD_TYPE="$BUILD_TYPE" >/dev/null
fi
jobs="$(nproc 2>/dev/null || echo 2)"
cmake --build "$BUILD_DIR" -j "$jobs" >"$BUILD_DIR/build.log" 2>&1 || {
  tail -n 60 "$BUILD_DIR/build.log" >&2
  echo "setup: build failed (full log: $BUILD_DIR/build.log)" >&2
  exit 1
}
