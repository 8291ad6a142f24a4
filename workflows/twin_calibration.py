"""Twin calibration: measurements produced by the DEM itself at known micro-parameters (not a
design point); how many DEM runs the loop needs to bring every target within 2 % in the
validation runs, and how close the recovered parameters are.  (The BB-DFO paper: 17 runs +
one validation, E 6 % off.)

    python workflows/twin_calibration.py [--particles 300] [--tolerance 0.02] [--budget 150] [--json OUT]
"""
import argparse
import json
from pathlib import Path

from yadecal.calibration.calibrate import Calibrator
from yadecal.lab.laboratory import Laboratory
from yadecal.calibration.measurements import load_measurements
from yadecal.calibration.project import Project
from yadecal.lab.specimen import Specimen
from yadecal.diagnosis.twin import make_twin

TRUTH = {"bond_tensile_strength": 57e6, "bond_shear_strength": 57e6, "contact_modulus": 33e9,
         "stiffness_ratio": 2.7, "friction_angle": 30.0}
QUANTITIES = [("ucs", 0.0, None, "peak_stress"), ("ucs", 0.0, None, "youngs_modulus"),
              ("ucs", 0.0, None, "poissons_ratio")]


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--particles", type=int, default=300)
    ap.add_argument("--tolerance", type=float, default=0.02)
    ap.add_argument("--budget", type=int, default=150)
    ap.add_argument("--store", default=None)
    ap.add_argument("--out", default="out/twin_calibration")
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    lab = Laboratory(a.store)
    project = Project(free={"bond_tensile_strength": (30e6, 90e6), "contact_modulus": (15e9, 60e9),
                            "stiffness_ratio": (1.0, 4.0)},
                      fixed={"friction_angle": 30.0}, tied={"bond_shear_strength": ("bond_tensile_strength", 1.0)},
                      specimen=Specimen(n_particles=a.particles), tolerance=a.tolerance, budget=a.budget,
                      max_iterations=6, ranges_from="twin experiment")
    # The "lab" measures on the validation packings (seeds 1-3), without noise: the question is
    # how fast the loop gets there.  (On other packings the seed scatter of a few hundred
    # spheres, 5-15 % on the UCS, would make a 2 % target a matter of luck.)
    path = make_twin(lab, project, TRUTH, Path(a.out) / "measurements.csv", quantities=QUANTITIES,
                     noise=0.0, seeds=(1, 2, 3), progress=True)
    cal = Calibrator(lab, project, load_measurements(path)).run()
    print(cal.summary())
    rec = {k: {"true": TRUTH[k], "recovered": cal.parameters[k],
               "relative_difference": cal.parameters[k] / TRUTH[k] - 1} for k in project.free}
    print(f"\nDEM runs: {cal.dem_runs} new ({cal.cached_runs} cached) over {len(cal.iterations)} iteration(s); "
          f"converged: {cal.converged}")
    for k, v in rec.items():
        print(f"  {k:24s} true {v['true']:.4g}  recovered {v['recovered']:.4g}  ({100 * v['relative_difference']:+.1f} %)")
    if a.json:
        json.dump({"dem_runs": cal.dem_runs, "iterations": len(cal.iterations), "converged": cal.converged,
                   "error": cal.error, "recovery": rec,
                   "per_iteration_error": [it.error for it in cal.iterations]}, open(a.json, "w"), indent=1)


if __name__ == "__main__":
    main()
