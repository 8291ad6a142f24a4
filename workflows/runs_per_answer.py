"""Old loop vs new loop, side by side on the same twin (workflows/twin_calibration.py's
honest conditions: cylinders of H/D 2.5 against the calibration's D x 2D, seeds 101-103,
thinner glued end layers, 2 % noise): DEM runs to
tolerance, final validated error and wall time.  Old = ``method="full"`` (a full quadratic
design in every free parameter at every iteration, as before issue 13); new =
``method="scaled"`` (design over the dimensionless factors only, scales in closed form,
sequential validation rounds).  Both run in one process, one engine at a time, on the same
store (the twin's runs are shared; the calibrations share none).

    python workflows/runs_per_answer.py [--problem ucs|full] [--particles 300] [--tolerance 0.02]
        [--budget 150] [--store DIR] [--json OUT] [--workers 1]
"""
import argparse
import json
import os
from pathlib import Path

from twin_calibration import calibrate_twin

from yadecal.lab.laboratory import Laboratory


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--problem", choices=["ucs", "full"], default="ucs")
    ap.add_argument("--particles", type=int, default=300)
    ap.add_argument("--tolerance", type=float, default=0.02)
    ap.add_argument("--budget", type=int, default=150)
    ap.add_argument("--store", default=None)
    ap.add_argument("--out", default="out/runs_per_answer")
    ap.add_argument("--methods", nargs="+", default=["full", "scaled"])
    ap.add_argument("--criterion", choices=["each", "rms"], default=None)
    ap.add_argument("--json", default=None)
    ap.add_argument("--workers", type=int, default=1, help="YADE processes side by side (the calibration's)")
    a = ap.parse_args()
    lab = Laboratory(a.store and str(Path(a.store).resolve()))
    results = {}
    for method in a.methods:
        print(f"\n=== {method} ===")
        results[method] = calibrate_twin(lab, a.problem, method, a.particles, a.tolerance, a.budget, a.out,
                                         progress=False, criterion=a.criterion, workers=a.workers)
        print(results[method]["summary"])
        if a.json:                              # after every loop: a long comparison keeps what it has
            json.dump(results, open(a.json, "w"), indent=1, default=float)
    load = os.getloadavg()
    print(f"\n{a.problem} twin, {a.particles} spheres, tolerance {100 * a.tolerance:g} %, budget {a.budget}, "
          f"load average at the end {load[0]:.1f} {load[1]:.1f} {load[2]:.1f}")
    print(f"{'loop':8s} {'runs':>5s} {'to tol.':>8s} {'rms err':>8s} {'max|z|':>7s} {'resolved':>9s} {'wall s':>7s}  stop")
    for m, r in results.items():
        print(f"{m:8s} {r['runs']:5d} {str(r['runs_to_tolerance']):>8s} {100 * r['error']:7.2f}% "
              f"{(r['max_abs_z'] or float('nan')):7.2f} {str(r['resolved']):>9s} {r['wall_time_s']:7.0f}  {r['stop_reason']}")
    if a.json:
        json.dump(results, open(a.json, "w"), indent=1, default=float)


if __name__ == "__main__":
    main()
