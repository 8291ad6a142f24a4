"""Twin calibration under honest conditions: measurements made by the DEM at known
micro-parameters on *other* specimens than the calibration's (cylinders of H/D 2.5 instead of
the default D x 2D cylinders, same sphere size; packing seeds 101-103 instead of 1, 2, ...;
glued end layers 2 instead of 3 radii thick) with 2 % noise; how many DEM runs the calibration needs to bring every quantity within tolerance, and
how close the recovered parameters are.  (The BB-DFO paper: 17 runs + one validation, E 6 % off.)

    python workflows/twin_calibration.py [--problem ucs|full] [--method auto|scaled|full]
        [--particles 300] [--tolerance 0.02] [--budget 150] [--store DIR] [--json OUT]

``--problem ucs``: UCS peak, E and nu; free bond strength, contact modulus, kn/ks (the papers'
3-parameter problem).  ``--problem full``: + direct tension and triaxial peaks at 5, 10 and
20 MPa; five free micro-parameters with ranges from the pilot run (as `yadecal calibrate`).
"""
import argparse
import json
import os
import time
from pathlib import Path

from yadecal.calibration.calibrate import Calibrator, CalibrationStopped
from yadecal.calibration.measurements import load_measurements
from yadecal.calibration.project import Project
from yadecal.calibration.ranges import default_project
from yadecal.calibration.settings import default_specimen
from yadecal.calibration.twin_data import FULL_QUANTITIES, UCS_QUANTITIES, honest_twin
from yadecal.lab.laboratory import Laboratory

TRUTH = {"bond_tensile_strength": 57e6, "bond_shear_strength": 57e6, "contact_modulus": 33e9,
         "stiffness_ratio": 2.7, "friction_angle": 30.0}
TRUTH_FULL = {"bond_tensile_strength": 40e6, "bond_shear_strength": 60e6, "contact_modulus": 30e9,
              "stiffness_ratio": 2.5, "friction_angle": 35.0}


def ucs_project(particles, tolerance, budget, workers=1, bond_detection_factor=1.0, **kw):
    """The 3-parameter UCS project.  ``bond_detection_factor`` > 1: the calibration's specimen
    is bonded across small gaps too (the twin keeps contact-only bonds): another modelling
    choice, stronger, stiffer and less dilatant per unit bond strength, so its ranges reach
    lower strengths and moduli and higher kn/ks (measured at 1000 spheres and 1.3: the twin's
    nu 0.204 lies beyond kn/ks 10, where the mean packing gives 0.198-0.199)."""
    if bond_detection_factor == 1.0:
        free = {"bond_tensile_strength": (30e6, 90e6), "contact_modulus": (15e9, 60e9), "stiffness_ratio": (1.0, 4.0)}
        fixed = {"friction_angle": 30.0}
    else:
        free = {"bond_tensile_strength": (10e6, 90e6), "contact_modulus": (5e9, 60e9), "stiffness_ratio": (1.0, 16.0)}
        fixed = {"friction_angle": 30.0, "bond_detection_factor": bond_detection_factor}
    return Project(free=free, fixed=fixed, tied={"bond_shear_strength": ("bond_tensile_strength", 1.0)},
                   specimen=default_specimen(particles), tolerance=tolerance, budget=budget,
                   max_iterations=6, ranges_from="twin experiment", workers=workers, **kw)


def calibrate_twin(lab, problem, method, particles, tolerance, budget, out, log=print, progress=True,
                   criterion=None, workers=1, bond_detection_factor=1.0):
    """Make (or reuse) the twin data, calibrate; returns a dict of figures.  ``criterion``:
    when a validated point is within tolerance (Calibrator's; default: "each" quantity within
    the tolerance for ucs, "rms" within it with every |z| <= 2 for full - the issue's targets)."""
    criterion = criterion or ("each" if problem == "ucs" else "rms")
    truth = TRUTH if problem == "ucs" else TRUTH_FULL
    quantities = UCS_QUANTITIES if problem == "ucs" else FULL_QUANTITIES
    path = honest_twin(lab, truth, Path(out) / f"twin_{problem}_{particles}.csv", quantities=quantities,
                       particles=particles, progress=progress)
    meas = load_measurements(path)
    t0 = time.perf_counter()
    pilot = 0
    if problem == "ucs":
        project = ucs_project(particles, tolerance, budget, workers=workers,
                              bond_detection_factor=bond_detection_factor)
    else:
        project = default_project(meas, lab, default_specimen(particles), progress=progress,
                                  tolerance=tolerance, budget=budget, workers=workers)
        pilot = len(meas.conditions())
        from dataclasses import replace
        project = replace(project, budget=budget - pilot)
    cal_obj = Calibrator(lab, project, meas, progress=progress, log=log, method=method, criterion=criterion)
    try:
        cal = cal_obj.run()
    except CalibrationStopped as exc:
        cal = exc.calibration
    wall = time.perf_counter() - t0
    runs = cal.runs_used + pilot            # distinct DEM runs behind the answer, pilot included
    runs_to_tol, trace = None, []
    for it in cal.iterations:
        acc = it.runs_used + pilot
        zs_it = [abs(r["z"]) for r in it.validation if r.get("z") is not None]
        trace.append({"round": it.number, "kind": it.kind, "seeds": it.validation[0]["seeds"] if it.validation else 0,
                      "runs_so_far": acc, "error": it.error, "max_abs_z": max(zs_it, default=None),
                      "within_tolerance": it.within_tolerance})
        if it.within_tolerance and runs_to_tol is None:
            runs_to_tol = acc
    rec = {k: {"true": truth[k], "recovered": cal.parameters.get(k),
               "relative_difference": cal.parameters[k] / truth[k] - 1 if k in cal.parameters else None}
           for k in project.free}
    zs = [r.get("z") for r in cal.comparison]
    return {"problem": problem, "method": cal.method, "particles": particles, "tolerance": tolerance,
            "runs": runs, "new_runs": cal.dem_runs, "pilot_runs": pilot, "runs_to_tolerance": runs_to_tol,
            "error": cal.error, "max_abs_z": max((abs(z) for z in zs if z is not None), default=None),
            "converged": cal.converged, "complete": cal.complete, "stop_reason": cal.stop_reason,
            "resolved": cal.resolved, "wall_time_s": wall, "recovery": rec,
            "criterion": criterion, "rounds": trace, "load_average": os.getloadavg(),
            "per_iteration_error": [it.error for it in cal.iterations], "warnings": cal.warnings,
            "summary": cal.summary(), "measurements": str(path), "parameters": dict(cal.parameters)}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--problem", choices=["ucs", "full"], default="ucs")
    ap.add_argument("--method", choices=["auto", "scaled", "full"], default="auto")
    ap.add_argument("--particles", type=int, default=300)
    ap.add_argument("--tolerance", type=float, default=0.02)
    ap.add_argument("--budget", type=int, default=150)
    ap.add_argument("--store", default=None)
    ap.add_argument("--out", default="out/twin_calibration")
    ap.add_argument("--criterion", choices=["each", "rms"], default=None,
                    help="within tolerance: each quantity (ucs default) or rms with |z| <= 2 (full default)")
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    lab = Laboratory(a.store and str(Path(a.store).resolve()))
    r = calibrate_twin(lab, a.problem, a.method, a.particles, a.tolerance, a.budget, a.out, criterion=a.criterion)
    print(r["summary"])
    print(f"\nDEM runs: {r['runs']} ({r['new_runs']} new, pilot {r['pilot_runs']}); runs to tolerance: "
          f"{r['runs_to_tolerance']}; converged: {r['converged']}; wall {r['wall_time_s']:.0f} s")
    for t in r["rounds"]:
        print(f"  round {t['round']} ({t['kind']}, {t['seeds']} seeds): {t['runs_so_far']} runs, rms "
              f"{100 * t['error']:.2f} %, max |z| {t['max_abs_z'] if t['max_abs_z'] is None else round(t['max_abs_z'], 2)}")
    la = os.getloadavg()
    print(f"load average at the end: {la[0]:.1f} {la[1]:.1f} {la[2]:.1f}")
    for k, v in r["recovery"].items():
        print(f"  {k:24s} true {v['true']:.4g}  recovered {v['recovered']:.4g}  ({100 * v['relative_difference']:+.1f} %)")
    if a.json:
        json.dump(r, open(a.json, "w"), indent=1, default=float)


if __name__ == "__main__":
    main()
