"""A real rock the base model is known not to fit: the Shuichang granite (UCS/T ~ 19,
friction angle 41.5 deg).  Diagnose the fully bonded base model at 500 spheres, starting
from the base optimum the 300-sphere calibration reached (docs/diagnosis.md), which the
diagnosis re-fits itself before screening; candidates default to the two remedies of the
literature for low UCS/T and friction that the single-run exploration (workflows/granite_explore.py)
found able to raise UCS/T: interaction_range and grain_shape, and their pair.

    python workflows/diagnose_granite.py [--out out/granite500] [--budget 120] [--confirm 1]
        [--confirm-by refit] [--effects interaction_range,grain_shape] [--start refit500] [--store DIR]

With ``--check "name=value,..."`` it runs no diagnosis: it evaluates that one point (base
parameters and effect parameters; bond_detection_factor switches interaction_range on,
clump_aspect grain_shape) on the validation packings and prints the comparison, e.g. a point
scaled by hand from workflows/granite_explore.py, to see whether a pair can fit at all.

The budget bounds the new DEM runs: when it runs out, diagnosis.json is written marked
incomplete with what was reached.  The previous session's calibrate-compare-diagnose script
at 300 spheres (``workflows/granite/project.yaml``) is ``git show 4885bdd:workflows/diagnose_granite.py``.
"""
import argparse
from dataclasses import replace
from pathlib import Path

from yadecal.calibration.measurements import load_measurements
from yadecal.calibration.project import load_project
from yadecal.diagnosis.diagnose import Diagnoser
from yadecal.diagnosis.effects import EFFECTS, apply_effects
from yadecal.diagnosis.report import write_diagnosis
from yadecal.lab.laboratory import Laboratory

HERE = Path(__file__).resolve().parent
DATA = HERE.parent.parent / "shared" / "reference" / "lab_measurements.csv"
# The 300-sphere base optimum (docs/diagnosis.md, "Base calibration: where it fails").
START = {"bond_tensile_strength": 62e6, "bond_shear_strength": 500e6, "contact_modulus": 268e9,
         "friction_angle": 15.0}
# The base as the previous 500-sphere diagnosis re-fitted it (docs/diagnosis.md): rms 44.6 %.
REFIT_500 = {"bond_tensile_strength": 18.5e6, "bond_shear_strength": 500e6, "contact_modulus": 287e9,
             "friction_angle": 10.0}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="out/granite500")
    ap.add_argument("--budget", type=int, default=120)
    ap.add_argument("--confirm", type=int, default=1)
    ap.add_argument("--confirm-by", choices=["refit", "screened_optimum", "recalibration"], default="refit")
    ap.add_argument("--effects", default="interaction_range,grain_shape")
    ap.add_argument("--start", choices=["optimum300", "refit500"], default="optimum300",
                    help="the base point to start from: the 300-sphere optimum or the 500-sphere re-fit")
    ap.add_argument("--project", default=str(HERE / "granite" / "project_500.yaml"))
    ap.add_argument("--measurements", default=str(DATA))
    ap.add_argument("--validation-seeds", type=int, default=None, help="override the project's")
    ap.add_argument("--store", default=None)
    ap.add_argument("--check", default=None, help="evaluate this one point instead (name=value,...)")
    a = ap.parse_args()
    meas = load_measurements(a.measurements, rock="shuichang_granite")
    project = load_project(a.project)
    if a.validation_seeds:
        project = replace(project, validation_seeds=a.validation_seeds)
    lab = Laboratory(a.store)
    start = REFIT_500 if a.start == "refit500" else START
    if a.check:
        return check(lab, meas, project, start, a.check, a.budget, a.out)
    diag = Diagnoser(lab, meas, project, start, effects=a.effects.split(","), budget=a.budget,
                     confirm=a.confirm, confirm_by=a.confirm_by, progress=False, log=print).run()
    write_diagnosis(diag, meas, a.out)
    print("\n".join(diag.explanation))
    print(f"verdict: {diag.verdict}{'' if diag.complete else ' (incomplete)'}; missing: {diag.missing_effect}; "
          f"{diag.dem_runs} new DEM runs; wrote {a.out}/diagnosis.json")


def check(lab, meas, project, start, text, budget, out):
    point = {**start, **{k.strip(): float(v) for k, v in (item.split("=") for item in text.split(",") if item)}}
    effects = [name for name, e in EFFECTS.items() if set(e.free) & set(point)]
    diag = Diagnoser(lab, meas, project, start, effects=effects, budget=budget, progress=False, log=print)
    comp = diag.model_comparison(apply_effects(project, effects), point, "check")
    Path(out).mkdir(parents=True, exist_ok=True)
    (Path(out) / "check.md").write_text("\n".join(comp.markdown()) + "\n")
    print("\n".join(comp.markdown()))
    print(f"point {point} (effects {', '.join(effects) or 'none'}): rms error {100 * comp.error:.1f} %, "
          f"{len(comp.failing)} of {len(meas)} quantities fail; {diag.dem_runs} new DEM runs; wrote {out}/check.md")


if __name__ == "__main__":
    main()
