#!/usr/bin/env bash
# Numerical-fault table (docs/validation.md): runs `hyplan plan` on the default scene with extreme but legal
# parameters and prints one markdown row per case: exit code, insertion status/cause, target
# statuses/causes, and whether report.json holds a non-finite number (nlohmann writes NaN/Inf as
# null; entry_point_P_m is the one field that is null by definition, when the needle misses).
#   HYPLAN=build/hyplan bash scripts/fault_cases.sh [OUT_DIR]
set -uo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
hyplan="${HYPLAN:-$here/build/hyplan}"
out="${1:-$(mktemp -d)}"
mkdir -p "$out"
scene="$here/data/scenes/prostate_biopsy.yaml"
base=(--set planning.bed_search=false --no-certificate)
# Scenes with inline targets (a targets_file cannot be overridden by --set) sit next to the default
# scene so its relative paths still resolve; removed on exit.
tmp_scenes=()
trap 'rm -f "${tmp_scenes[@]}"' EXIT
inline_targets() {  # FILE TARGETS_YAML: the default scene with TARGETS_YAML as its targets
  sed "s|^targets_file:.*|targets: $2|" "$scene" >"$1"
}
# grid box of the default scene: [-0.08, -0.08, -0.06] .. [0.12, 0.08, 0.12]
boundary_face="$here/data/scenes/.fault_face_$$.yaml"
boundary_corner="$here/data/scenes/.fault_corner_$$.yaml"
outside="$here/data/scenes/.fault_outside_$$.yaml"
tmp_scenes+=("$boundary_face" "$boundary_corner" "$outside")  # in this shell, for the trap
inline_targets "$boundary_face" '[{name: F, center: [0.12, 0, 0.03], radius: 0.005}]'
inline_targets "$boundary_corner" '[{name: C, center: [0.12, 0.08, 0.12], radius: 0.005}]'
inline_targets "$outside" '[{name: O, center: [0.1201, 0, 0.03], radius: 0.005}]'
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
  "tiny meshes: 1-cell grid (2x2x2 nodes), 2-layer cylinder|patient.grid_nodes=[2, 2, 2];soft_part.cylinder.layers=2"
  "huge meshes: 16x16x10 grid (2560 nodes), 88-layer cylinder (1408 nodes), 20 alignment frames|patient.grid_nodes=[16, 16, 10];soft_part.cylinder.layers=88;planning.alignment_frame_cap=20;planning.insertion_frame_cap=100"
  "tiny scale: cylinder radius 1 mm|soft_part.cylinder.radius=0.001"
  "target on the grid's +x face|@$boundary_face"
  "target on the grid's far corner|@$boundary_corner"
  "target 0.1 mm outside the grid|@$outside"
)
echo "| case | --set | exit | seconds | insertion (status, cause, frames) | targets (status/cause) | non-finite in report |"
echo "|---|---|---|---|---|---|---|"
i=0
for c in "${cases[@]}"; do
  name="${c%%|*}"
  set_arg="${c#*|}"
  dir="$out/case$i"
  extra=()
  case_scene="$scene"
  if [ "${set_arg:0:1}" = "@" ]; then  # @SCENE: another scene file, no override
    case_scene="${set_arg:1}"
    set_arg="(scene with inline targets)"
  elif [ -n "$set_arg" ]; then
    IFS=';' read -ra sets <<<"$set_arg"
    for x in "${sets[@]}"; do extra+=(--set "$x"); done
  fi
  start=$(date +%s)
  timeout "${FAULT_TIMEOUT:-600}" "$hyplan" plan "$case_scene" -o "$dir" -q --no-vtk "${base[@]}" "${extra[@]}" \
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
    # entry_point_P_m is null by definition when the needle misses the prostate (report-format.md)
    if v is None:
        if not path.endswith("entry_point_P_m"): yield path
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

# The "probe starts in the wall" case, checked: one simulated frame at the start pose (zero joints)
# reports the smallest contact gap at the start of the frame (negative: penetration).
printf '0,0,0,0,0\n0,0,0,0,0\n' >"$out/hold.csv"
"$hyplan" simulate "$scene" --joints "$out/hold.csv" -o "$out/penetration" --no-vtk \
  --set "robot.base_pose.position=[-0.8292, 0, -0.494159]" >/dev/null 2>&1
python3 - "$out/penetration/simulation.json" <<'PY'
import json, sys
try:
    f = json.load(open(sys.argv[1]))["frames"][0]
    print("\nprobe-in-the-wall start: frame 0 min_gap_m = %.4g, contacts = %s" % (f["min_gap_m"], f.get("contacts")))
except Exception as e:
    print("\nprobe-in-the-wall start: no simulation report (%s)" % e)
PY
