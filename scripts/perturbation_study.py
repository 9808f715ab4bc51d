#!/usr/bin/env python3
"""The perturbation study of docs/validation.md ("well-posedness"): the default plan against many
small perturbations of its inputs — every lesion moved 0.1 to 0.9 mm (a seeded random direction per
run), the cylinder's, the tissue's and the prostate's Young's modulus and the force cap changed by
up to ±1 % — each at the nominal bed height without the certificate. For each run and target it
records the status, whether the alignment converged at rest, and how far the final joints and the
needle's entry point moved from the unperturbed plan.

    python3 scripts/perturbation_study.py [--hyplan build/hyplan] [--runs 54] [--seed 1] [--out DIR]

Prints one line per run and a summary (worst joint change [deg], worst entry-point move [mm], runs
with a changed status or an alignment that did not converge). Deterministic for a seed.
"""
import argparse
import json
import math
import pathlib
import random
import subprocess
import sys
import tempfile

HERE = pathlib.Path(__file__).resolve().parent.parent
SCENE = HERE / "data" / "scenes" / "prostate_biopsy.yaml"
TARGETS = HERE / "data" / "meshes" / "targets.json"
BASE = ["--no-vtk", "--quiet", "--no-certificate", "--set", "planning.bed_search=false"]


def plan(hyplan, out, sets):
    args = [hyplan, "plan", str(SCENE), "--out", str(out)] + BASE
    for s in sets:
        args += ["--set", s]
    rc = subprocess.run(args, capture_output=True, text=True).returncode
    return rc, json.loads((out / "report.json").read_text())


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--hyplan", default=str(HERE / "build" / "hyplan"))
    p.add_argument("--runs", type=int, default=54)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--out", default=None, help="keep the reports here (default: a temporary folder)")
    a = p.parse_args()
    rng = random.Random(a.seed)
    work = pathlib.Path(a.out) if a.out else pathlib.Path(tempfile.mkdtemp(prefix="hyplan_study_"))
    work.mkdir(parents=True, exist_ok=True)
    targets = json.loads(TARGETS.read_text())
    rc0, nominal = plan(a.hyplan, work / "nominal", [])
    kinds = ["targets", "cylinder E", "tissue E", "prostate E", "force cap"]
    worst_q = worst_e = 0.0
    changed = not_converged = 0
    for i in range(a.runs):
        kind = kinds[i % len(kinds)]
        sets, what = [], ""
        if kind == "targets":
            d = rng.uniform(1e-4, 9e-4)
            moved = json.loads(json.dumps(targets))
            for t in moved["targets"]:
                v = [rng.gauss(0, 1) for _ in range(3)]
                n = math.sqrt(sum(x * x for x in v))
                t["center"] = [c + d * x / n for c, x in zip(t["center"], v)]
            f = work / f"targets_{i}.json"
            f.write_text(json.dumps(moved))
            sets.append(f"targets_file={f}")
            what = f"lesions moved {d * 1e3:.2f} mm"
        else:
            r = rng.uniform(-0.01, 0.01)
            key, base = {"cylinder E": ("soft_part.material.young_modulus", 0.8e6),
                         "tissue E": ("patient.tissue.young_modulus", 5e3),
                         "prostate E": ("patient.organs.1.material.young_modulus", 1e3),
                         "force cap": ("planning.force_max", 5.0)}[kind]
            sets.append(f"{key}={base * (1 + r):.17g}")
            what = f"{kind} {r * 100:+.2f} %"
        rc, rep = plan(a.hyplan, work / f"run_{i}", sets)
        line = []
        for t0, t in zip(nominal["targets"], rep["targets"]):
            dq = max(abs(x - y) for x, y in zip(t0["joint_angles_rad"], t["joint_angles_rad"])) * 180 / math.pi \
                if t0["joint_angles_rad"] and t["joint_angles_rad"] else float("nan")
            e0, e1 = t0["needle"]["entry_point_P_m"], t["needle"]["entry_point_P_m"]
            de = math.dist(e0, e1) * 1e3 if e0 and e1 else float("nan")
            conv = t["steps"]["alignment"]["status"] == "converged"
            changed += t["status"] != t0["status"]
            not_converged += not conv
            worst_q = max(worst_q, dq)
            worst_e = max(worst_e, de)
            line.append(f"{t['name']} {t['status']}{'' if conv else '(' + t['steps']['alignment']['status'] + ')'} "
                        f"{dq:.2f} deg {de:.2f} mm")
        print(f"{i:3d} {what:28s} " + " | ".join(line), flush=True)
    print(f"{a.runs} runs x {len(nominal['targets'])} targets: worst joint change {worst_q:.3f} deg, worst entry "
          f"point move {worst_e:.3f} mm, {changed} changed statuses, {not_converged} alignments not converged")
    return 0 if changed == 0 and not_converged == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
