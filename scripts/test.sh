#!/usr/bin/env bash
# Sets up (packages + Release build) and runs the whole test suite through ctest.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bash "$here/scripts/setup.sh"
ctest --test-dir "${BUILD_DIR:-$here/build}" --output-on-failure -j "$(nproc 2>/dev/null || echo 2)" "$@"
