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
        [--bond-detection 1.3] [--check-seeds 6]

``--bond-detection F`` (ucs problem): the calibration's specimen bonded across gaps up to F x
(R1 + R2) (the twin keeps contact-only bonds: another modelling choice, calibrated like any).
``--check-seeds N``: after each calibration, its answer run on N packings (seeds 201, ...)
that neither the calibration nor the twin used, outside the budget: the honest "on packings
the calibration never used" error of each quantity, with its standard error and z.
"""
import argparse
import json
import os
from pathlib import Path

from twin_calibration import calibrate_twin, ucs_project

from yadecal.calibration.calibrate import Calibrator, rms
from yadecal.calibration.measurements import load_measurements
from yadecal.lab.laboratory import Laboratory

CHECK_SEEDS_FROM = 201      # calibrations use packings 1, 2, ...; the twins 101-103


def unseen_check(lab, result: dict, particles: int, bond_detection_factor: float, n: int, workers: int = 1):
    """The calibrated point of a ucs ``result`` run on ``n`` unseen packings (the calibration's
    own validation rule, ``Calibrator.validate`` on ``plan_on`` those packings, outside the
    budget): per quantity the mean's relative error, its standard error and z."""
    project = ucs_project(particles, result["tolerance"], 1, workers=workers, bond_detection_factor=bond_detection_factor)
    cal = Calibrator(lab, project, load_measurements(result["measurements"]), progress=False, log=lambda s: None)
    free = {k: result["parameters"][k] for k in project.free}
    seeds = list(range(CHECK_SEEDS_FROM, CHECK_SEEDS_FROM + n))
    rows, _ = cal.validate(free, None, plan=cal.plan_on(seeds), desc="unseen packings")
    out = {"seeds": min(r["seeds"] for r in rows), "first_seed": CHECK_SEEDS_FROM}
    for r in rows:
        if r["simulated_se"] is None:
            continue
        out[r["property"]] = {"measured": r["measured"], "mean": r["simulated"],
                              "sd_rel": r["simulated_std"] / abs(r["simulated"]),
                              "se_rel": r["simulated_se"] / abs(r["measured"]),
                              "relative_error": r["relative_error"], "z": r["z"]}
    errors = [q["relative_error"] for q in out.values() if isinstance(q, dict)]
    out["rms"] = rms(errors) if errors else None
    return out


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
    ap.add_argument("--bond-detection", type=float, default=1.0,
                    help="ucs problem: bond detection factor of the calibration's specimen (the twin's is 1)")
    ap.add_argument("--check-seeds", type=int, default=0,
                    help="ucs problem: run each answer on this many unseen packings afterwards (outside the budget)")
    a = ap.parse_args()
    lab = Laboratory(a.store and str(Path(a.store).resolve()))
    results = {}
    for method in a.methods:
        print(f"\n=== {method} ===")
        results[method] = calibrate_twin(lab, a.problem, method, a.particles, a.tolerance, a.budget, a.out,
                                         progress=False, criterion=a.criterion, workers=a.workers,
                                         bond_detection_factor=a.bond_detection)
        print(results[method]["summary"])
        if a.check_seeds and a.problem == "ucs" and results[method].get("parameters"):
            chk = unseen_check(lab, results[method], a.particles, a.bond_detection, a.check_seeds, a.workers)
            results[method]["unseen_check"] = chk
            print(f"the answer on {chk['seeds']} unseen packings (seeds {chk['first_seed']}-): " + ", ".join(
                f"{k} {100 * q['relative_error']:+.2f} % (se {100 * q['se_rel']:.2f} %, z {q['z']:+.2f}, "
                f"sd {100 * q['sd_rel']:.1f} %)" for k, q in chk.items() if isinstance(q, dict))
                + f"; rms {100 * chk['rms']:.2f} %")
        if a.json:                              # after every loop: a long comparison keeps what it has
            json.dump(results, open(a.json, "w"), indent=1, default=float)
    load = os.getloadavg()
    bonding = f", calibration bonded across gaps to {a.bond_detection:g} x (R1 + R2)" if a.bond_detection != 1 else ""
    print(f"\n{a.problem} twin, {a.particles} spheres{bonding}, tolerance {100 * a.tolerance:g} %, budget {a.budget}, "
          f"load average at the end {load[0]:.1f} {load[1]:.1f} {load[2]:.1f}")
    print(f"{'loop':8s} {'runs':>5s} {'to tol.':>8s} {'rms err':>8s} {'max|z|':>7s} {'resolved':>9s} {'wall s':>7s}  stop")
    for m, r in results.items():
        print(f"{m:8s} {r['runs']:5d} {str(r['runs_to_tolerance']):>8s} {100 * r['error']:7.2f}% "
              f"{(r['max_abs_z'] or float('nan')):7.2f} {str(r['resolved']):>9s} {r['wall_time_s']:7.0f}  {r['stop_reason']}")
    if a.json:
        json.dump(results, open(a.json, "w"), indent=1, default=float)


if __name__ == "__main__":
    main()
