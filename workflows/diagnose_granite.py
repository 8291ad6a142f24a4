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

With ``--confirm-by scaled`` the screen is scaled (each level's runs rescaled in closed form
before the projection; the pair to check run together along the diagonal of its single
screens, projected with the interaction those runs measure), the check runs the closed-form
scales, and each candidate is re-fitted by the runs-per-answer method
(yadecal/diagnosis/scaled_refit.py: scales in closed form, Gauss-Newton on the dimensionless
factors, kn/ks free), and the base as hard.  The diagnosis's own path on the granite
(docs/diagnosis.md, session 6):

    python workflows/diagnose_granite.py --start refit500 --confirm-by scaled --confirm 1 \
        --budget 270 --store DIR --out out/granite_s6
  ``--confirm-from "a + b:name=value,..."`` starts
that candidate's re-fit at the given point instead of the screen's optimum, and
``--confirm-only "a + b"`` confirms that one candidate without a screen (baseline, re-fit,
the base re-fitted the same way, the switched-off control, verdict):

    python workflows/diagnose_granite.py --start refit500 --confirm-by scaled --budget 120 \
        --confirm-only "interaction_range + grain_shape" --confirm-from "interaction_range + grain_shape:\
    bond_tensile_strength=5.6e6,bond_shear_strength=56e6,contact_modulus=76e9,friction_angle=30,\
    bond_detection_factor=1.4,clump_aspect=1.9" --store DIR --out out/granite500s5

The budget bounds the new DEM runs: when it runs out, diagnosis.json is written marked
incomplete with what was reached.  The previous session's calibrate-compare-diagnose script
at 300 spheres (``workflows/granite/project.yaml``) is ``git show 4885bdd:workflows/diagnose_granite.py``.
"""
import argparse
from dataclasses import replace
from pathlib import Path

from yadecal.calibration.measurements import MeasurementError, load_measurements
from yadecal.calibration.project import load_project
from yadecal.diagnosis import CONFIRM_BY
from yadecal.diagnosis.diagnose import Diagnoser
from yadecal.diagnosis.effects import apply_effects, effects_of, parse_point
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
    ap.add_argument("--confirm-by", choices=CONFIRM_BY, default="refit")
    ap.add_argument("--confirm-from", action="append", default=[],
                    help='"effect + effect:name=value,...": where that candidate\'s scaled re-fit starts')
    ap.add_argument("--confirm-only", default=None, help='"effect + effect": confirm this candidate, no screen')
    ap.add_argument("--refit-iterations", type=int, default=1, help="Gauss-Newton steps of each scaled re-fit")
    ap.add_argument("--effects", default="interaction_range,grain_shape")
    ap.add_argument("--start", choices=["optimum300", "refit500"], default="optimum300",
                    help="the base point to start from: the 300-sphere optimum or the 500-sphere re-fit")
    ap.add_argument("--project", default=str(HERE / "granite" / "project_500.yaml"))
    ap.add_argument("--measurements", default=str(DATA))
    ap.add_argument("--validation-seeds", type=int, default=None, help="override the project's")
    ap.add_argument("--store", default=None)
    ap.add_argument("--check", default=None, help="evaluate this one point instead (name=value,...)")
    a = ap.parse_args()
    try:
        meas = load_measurements(a.measurements, rock="shuichang_granite")
    except MeasurementError as err:
        raise SystemExit(str(err))
    project = load_project(a.project)
    if a.validation_seeds:
        project = replace(project, validation_seeds=a.validation_seeds)
    lab = Laboratory(a.store)
    start = REFIT_500 if a.start == "refit500" else START
    if a.check:
        return check(lab, meas, project, start, a.check, a.budget, a.out)
    starts = dict(parse_start(text) for text in a.confirm_from)
    effects = a.confirm_only.split(" + ") if a.confirm_only else a.effects.split(",")
    diagnoser = Diagnoser(lab, meas, project, start, effects=effects, budget=a.budget, confirm=a.confirm,
                          confirm_by=a.confirm_by, progress=False, log=print, confirm_from=starts,
                          refit_iterations=a.refit_iterations)
    diag = diagnoser.confirm_only(tuple(effects)) if a.confirm_only else diagnoser.run()
    write_diagnosis(diag, meas, a.out)
    print("\n".join(diag.explanation))
    print(f"verdict: {diag.verdict}{'' if diag.complete else ' (incomplete)'}; missing: {diag.missing_effect}; "
          f"{diag.dem_runs} new DEM runs; wrote {a.out}/diagnosis.json")


def parse_start(text):
    """'a + b:name=value,...' -> ('a + b', {name: value})."""
    label, _, body = text.partition(":")
    return label.strip(), parse_point(body, "--confirm-from")


def check(lab, meas, project, start, text, budget, out):
    point = {**start, **parse_point(text, "--check")}
    effects = effects_of(point)
    diag = Diagnoser(lab, meas, project, start, effects=effects, budget=budget, progress=False, log=print)
    comp = diag.model_comparison(apply_effects(project, effects), point, "check")
    Path(out).mkdir(parents=True, exist_ok=True)
    (Path(out) / "check.md").write_text("\n".join(comp.markdown()) + "\n")
    print("\n".join(comp.markdown()))
    print(f"point {point} (effects {', '.join(effects) or 'none'}): rms error {100 * comp.error:.1f} %, "
          f"{len(comp.failing)} of {len(meas)} quantities fail; {diag.dem_runs} new DEM runs; wrote {out}/check.md")


if __name__ == "__main__":
    main()
