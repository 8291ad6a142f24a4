"""The default diagnose path (issue 13, target 3): `yadecal diagnose --measurements m.csv --out d`
with no other option, on a dataset of the realistic kind (UCS peak, E, nu, direct tension,
triaxial peaks at 5, 10 and 20 MPa) that hides an effect, made unlike the model:

- cylinders of H/D 2.5 (the calibration's default: D x 2D), the same sphere size;
- packings 101-103 (the calibration's: 1, 2, 3, ...);
- glued end layers 2 radii thick (default 3), 2 % noise
  (yadecal.calibration.twin_data.honest_twin).

    python workflows/default_diagnose.py --effect interaction_range [--particles 500] [--out out/default_diag]
        [--workers 1] [--make-only] [--truth-check] [--hidden clump_aspect=1.5]

``--particles`` is the sphere count of the default D x 2D specimen whose sphere size the twin
keeps (500 is the default of `yadecal diagnose`; another count is passed to it as --particles).  The diagnose command runs with the default
budget (``yadecal.cli.diagnose.DEFAULT_BUDGET``) and the default specimen; ``--workers 1`` is added (machine rule: one engine
process at a time), which changes the wall time only.  Set YADECAL_STORE to keep the runs.

``--hidden`` sets the hidden effect's values (default: ``yadecal.diagnosis.twin.HIDDEN``), so
that a twin need not sit on one of the screen's levels (clumps 1.6 is the grain-shape screen's
middle level); the results then go to ``<out>/<effect>_<name><value>`` (e.g.
``grain_shape_clump_aspect1.5``), apart from the default twin's.

``--truth-check`` then runs the twin's own truth (its base parameters and hidden effect) on the
model that diagnosed it (the project of the diagnosis's base calibration), at its closed-form
scales, on the validation packings (``workflows/factor_grid.py``): the error the hidden effect
can reach on this model.  A named candidate that fits as well says these measurements do not
tell the two apart; a truth that fits better says the diagnosis missed it.
"""
import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

from yadecal.calibration.project import SPECIMEN_FACTORS
from yadecal.calibration.twin_data import FULL_QUANTITIES, TWIN_NUMERICS, honest_twin
from yadecal.lab.laboratory import Laboratory
from yadecal.lab.parameters import NUMERICS

# the base micro-parameters of the twin (as workflows/twin_calibration.py --problem full)
TRUTH = {"bond_tensile_strength": 40e6, "bond_shear_strength": 60e6, "contact_modulus": 30e9,
         "stiffness_ratio": 2.5, "friction_angle": 35.0}


def main():
    from yadecal.diagnosis.effects import parse_point
    from yadecal.diagnosis.twin import HIDDEN
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--effect", default="interaction_range", help="hidden effect(s), 'a+b' for a pair, or 'none'")
    ap.add_argument("--particles", type=int, default=500)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--out", default="out/default_diag")
    ap.add_argument("--hidden", default="", help="the hidden effect's values, name=value,... (default: twin.HIDDEN)")
    ap.add_argument("--make-only", action="store_true", help="write the measurements and stop")
    ap.add_argument("--truth-check", action="store_true",
                    help="then run the twin's truth on the diagnosing model (validation packings)")
    a = ap.parse_args()
    if a.truth_check and a.effect == "none":
        ap.error("--truth-check needs a hidden effect: --effect none has no truth beyond the base to check")
    names = [] if a.effect == "none" else a.effect.split("+")
    if set(names) - set(HIDDEN):
        ap.error(f"--effect: {', '.join(sorted(set(names) - set(HIDDEN)))} has no twin; known: {', '.join(HIDDEN)}")
    hidden = {k: v for name in names for k, v in HIDDEN[name].items()}
    given = parse_point(a.hidden, "--hidden")
    if set(given) - set(hidden):
        ap.error(f"--hidden: {', '.join(sorted(set(given) - set(hidden)))} is not a parameter of {a.effect}")
    hidden.update(given)
    out = Path(a.out) / (a.effect + "".join(f"_{k}{v:g}" for k, v in given.items()))
    out.mkdir(parents=True, exist_ok=True)
    truth, numerics, packing = dict(TRUTH), dict(TWIN_NUMERICS), {}
    for k, v in hidden.items():
        (numerics if k in NUMERICS else packing if k in SPECIMEN_FACTORS else truth)[k] = v
    t0 = time.perf_counter()
    path = honest_twin(Laboratory(), truth, out / "measurements.csv", quantities=FULL_QUANTITIES,
                       particles=a.particles, numerics=numerics, progress=False, packing=packing)
    print(f"twin measurements: {path} ({time.perf_counter() - t0:.0f} s); hidden {a.effect}: {truth} {numerics} {packing}")
    if a.make_only:
        return
    cmd = [str(Path(sys.executable).with_name("yadecal")), "diagnose", "--measurements", str(path),
           "--out", str(out / "diagnosis"), "--workers", str(a.workers), "--quiet"]
    if a.particles != 500:              # the default specimen's sphere count; say when it is not
        cmd += ["--particles", str(a.particles)]
    load_start = os.getloadavg()[0]
    print("$ " + " ".join(cmd), f"(load {load_start:.2f})", flush=True)
    t0 = time.perf_counter()
    rc = subprocess.call(cmd)
    wall = time.perf_counter() - t0
    diag_path = out / "diagnosis" / "diagnosis.json"
    d = json.loads(diag_path.read_text()) if diag_path.exists() else {}
    named = next((c for c in d.get("ranking", []) if c["effect"] == d.get("missing_effect")), {})
    base = d.get("base_calibration") or {}
    summary = {"hidden": a.effect, "command": " ".join(cmd), "exit_code": rc, "wall_s": wall,
               "load_start": load_start, "load_end": os.getloadavg()[0],
               "verdict": d.get("verdict"), "missing_effect": d.get("missing_effect"),
               "complete": d.get("complete"), "left_undone": d.get("left_undone"),
               "budget": d.get("total_budget"), "dem_runs_base_calibration": base.get("dem_runs"),
               "dem_runs_diagnosis": d.get("dem_runs"), "runs_from_store_diagnosis": d.get("runs_from_store"),
               "plan": d.get("plan"),
               "baseline_error": d.get("baseline_error"), "reference": d.get("reference"),
               "reference_error": d.get("reference_error"), "confirmed_error": named.get("confirmed_error"),
               "confirmed_parameters": named.get("confirmed_parameters"),
               "still_failing": [f"{r['label']} {100 * r['relative_error']:+.1f} %" for r in named.get("rows", [])
                                 if r.get("fails")]}
    if a.truth_check and (out / "diagnosis" / "base_calibration.json").exists():
        hidden_numerics = {k: v for k, v in numerics.items() if k not in TWIN_NUMERICS}
        summary["truth"] = truth_check(out, {**truth, **hidden_numerics}, packing)
    elif a.truth_check:
        print(f"--truth-check not run: the diagnosis wrote no {out / 'diagnosis' / 'base_calibration.json'}")
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    print(json.dumps(summary, indent=1))


def truth_check(out: Path, truth: dict, packing: dict) -> dict:
    """The twin's truth on the diagnosing model, at its closed-form scales (factor_grid.py)."""
    hidden = {k: v for k, v in {**truth, **packing}.items() if k not in TRUTH}
    at = {k: v for k, v in {**truth, **packing}.items() if k in TRUTH}
    cmd = [sys.executable, str(Path(__file__).with_name("factor_grid.py")),
           "--calibration", str(out / "diagnosis" / "base_calibration.json"),
           "--measurements", str(out / "measurements.csv"),
           "--at", ",".join(f"{k}={v:g}" for k, v in at.items()),
           "--grid", ";".join(f"{k}={v:g}" for k, v in hidden.items()),
           "--confirm", "1", "--budget", "40", "--out", str(out / "truth")]
    if os.environ.get("YADECAL_STORE"):
        cmd += ["--store", os.environ["YADECAL_STORE"]]
    print("$ " + " ".join(cmd), flush=True)
    rc = subprocess.call(cmd)
    grid = json.loads((out / "truth" / "grid.json").read_text()) if rc == 0 else {}
    confirmed = (grid.get("confirmed") or [{}])[0]
    return {"command": " ".join(cmd), "exit_code": rc, "hidden": hidden,
            "error": confirmed.get("error"), "failing": confirmed.get("failing"),
            "predicted_one_packing": confirmed.get("predicted")}


if __name__ == "__main__":
    main()
