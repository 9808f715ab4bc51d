#!/usr/bin/env bash
# Runs every libFuzzer target for RUNS executions (default 1,000,000) one after the other and
# appends libFuzzer's final statistics to build-fuzz/campaign.log. Not part of CI (docs/hardening.md).
#   bash scripts/fuzz_campaign.sh [RUNS] [TARGET...]
set -uo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
runs="${1:-1000000}"
shift || true
targets=("$@")
[ ${#targets[@]} -eq 0 ] && targets=(lcp_case markups trajectory urdf qp_case scene fem_case mesh)
log="${FUZZ_CAMPAIGN_LOG:-${FUZZ_BUILD_DIR:-$here/build-fuzz}/campaign.log}"
mkdir -p "$(dirname "$log")"
for t in "${targets[@]}"; do
  start=$(date +%s)
  echo "== $t: $(date -u +%FT%TZ) start, $runs runs, commit $(git -C "$here" rev-parse --short HEAD)" >>"$log"
  bash "$here/scripts/fuzz.sh" "$t" 86400 -runs="$runs" >"${log%.log}_$t.out" 2>&1
  rc=$?
  {
    grep -E '^stat::|^#[0-9]+ +DONE|^==[0-9]+==ERROR|^SUMMARY|artifact' "${log%.log}_$t.out" | tail -n 12
    echo "== $t: exit $rc after $(( $(date +%s) - start )) s"
  } >>"$log"
done
