#!/usr/bin/env bash
# Numerical-fault table (issue 9): runs `hyplan plan` on the default scene with extreme but legal
# parameters and prints one markdown row per case: exit code, insertion status/cause, target
# statuses/causes, and whether report.json holds a non-finite number (nlohmann writes NaN/Inf as
# null; entry_point_m is the one field that is null by definition, when the needle misses).
#   HYPLAN=build/hyplan bash scripts/fault_cases.sh [OUT_DIR]
set -uo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
hyplan="${HYPLAN:-$here/build/hyplan}"
out="${1:-$(mktemp -d)}"
mkdir -p "$out"
scene="$here/data/scenes/prostate_biopsy.yaml"
base=(--set planning.bed_search=false --set planning.alignment_frame_cap=40)
cases=(
  "baseline|"
  "cylinder E = 1 Pa|soft_part.material.young_modulus=1"
  "cylinder E = 1e12 Pa|soft_part.material.young_modulus=1e12"
  "tissue E = 1 Pa|patient.tissue.young_modulus=1"
  "tissue E = 1e12 Pa|patient.tissue.young_modulus=1e12"
  "time step 1e-6 s|time_step=1e-6"
  "time step 1 s|time_step=1"
  "force cap 0|planning.force_max=0"
  "probe starts in the wall (base +12 cm x, +2 cm z)|robot.base_pose.position=[-0.8292, 0, -0.494159]"
)
echo "| case | --set | exit | seconds | insertion (status, cause, frames) | targets (status/cause) | non-finite in report |"
echo "|---|---|---|---|---|---|---|"
i=0
for c in "${cases[@]}"; do
  name="${c%%|*}"
  set_arg="${c#*|}"
  dir="$out/case$i"
  extra=()
  [ -n "$set_arg" ] && extra=(--set "$set_arg")
  start=$(date +%s)
  timeout "${FAULT_TIMEOUT:-600}" "$hyplan" plan "$scene" -o "$dir" -q --no-vtk "${base[@]}" "${extra[@]}" \
    >"$out/case$i.stdout" 2>"$out/case$i.stderr"
  rc=$?
  secs=$(( $(date +%s) - start ))
  summary=$(python3 - "$dir/report.json" "$out/case$i.stderr" <<'PY'
import json, sys
try:
    r = json.load(open(sys.argv[1]))
except Exception:
    err = open(sys.argv[2]).read().strip().splitlines()
    print("no report | " + (err[-1][:160].replace("|", "/") if err else "") + " | n/a")
    sys.exit()
def nulls(v, path=""):
    # entry_point_m is null by definition when the needle misses the prostate (report-format.md)
    if v is None:
        if not path.endswith("entry_point_m"): yield path
    elif isinstance(v, dict):
        for k, x in v.items(): yield from nulls(x, path + "." + k)
    elif isinstance(v, list):
        for k, x in enumerate(v): yield from nulls(x, path + "[%d]" % k)
ins = r.get("insertion", {})
t = ", ".join("%s %s%s" % (x.get("name"), x.get("status"), (" (" + x["cause"] + ")") if x.get("cause") else "")
              for x in r.get("targets", []))
n = list(nulls(r))
print("%s, %s, %s | %s | %s" % (ins.get("status"), ins.get("cause") or "-", ins.get("frames"), t or "-",
      ("null at " + ", ".join(n[:3])) if n else "none"))
PY
)
  echo "| $name | \`$set_arg\` | $rc | $secs | $summary |"
  i=$((i + 1))
done
