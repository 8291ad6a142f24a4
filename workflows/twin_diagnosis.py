"""Twin diagnosis: measurements made by YADE with one effect hidden (and 2 % noise, std column
filled), a base calibration that cannot know it, then `diagnose`: is the hidden effect ranked
first, and does adding it lower the error?  `--effect none` is the negative control.

    python workflows/twin_diagnosis.py --effect rolling_resistance [--particles 150] [--out out/twin] [--json OUT]
    python workflows/twin_diagnosis.py --effect interaction_range+rolling_resistance   # a pair hidden at once
    python workflows/twin_diagnosis.py --effect all      # every effect and the control, one table

The diagnosis runs on the calibration's default specimen (D x 2D cylinders); the twin is measured
on cylinders of H/D 2.5 (same sphere size) with 2-radii glued platens and packings 101-103
(yadecal.diagnosis.twin.twin_specimen_like, yadecal.calibration.twin_data) unless --like-model.
"""
import argparse
import json
import time
from pathlib import Path

from yadecal.lab.laboratory import Laboratory
from yadecal.diagnosis import CONFIRM_BY
from yadecal.diagnosis.twin import FULL_QUANTITIES, HIDDEN, UNCONFINED_QUANTITIES, twin_diagnosis


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--effect", default="rolling_resistance", help="hidden effect, 'none' or 'all'")
    ap.add_argument("--particles", type=int, default=150)
    ap.add_argument("--noise", type=float, default=0.02)
    ap.add_argument("--confirm", type=int, default=1)
    ap.add_argument("--confirm-by", choices=CONFIRM_BY, default="refit")
    ap.add_argument("--effects", default=None, help="candidate effects, comma-separated (default: all)")
    ap.add_argument("--budget", type=int, default=600)
    ap.add_argument("--like-model", action="store_true", help="measure the twin on the model's own prisms and platens")
    ap.add_argument("--known-base", action="store_true",
                    help="start from the twin's base parameters instead of calibrating them first")
    ap.add_argument("--quantities", choices=["default", "unconfined", "full"], default="default",
                    help="default: UCS peak, E, nu, direct tension, triaxial 5 MPa; unconfined: no triaxial; "
                         "full: triaxials at 5, 10 and 20 MPa")
    ap.add_argument("--store", default=None)
    ap.add_argument("--out", default="out/twin")
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    names = list(HIDDEN) + ["none"] if a.effect == "all" else [a.effect]
    lab = Laboratory(a.store)
    rows = []
    for name in names:
        t0 = time.perf_counter()
        hidden = None if name == "none" else name
        diag, base, _ = twin_diagnosis(lab, hidden, Path(a.out) / name, particles=a.particles, noise=a.noise,
                                       confirm=a.confirm, progress=False, budget=a.budget,
                                       effects=a.effects.split(",") if a.effects else None,
                                       unlike=not a.like_model,
                                       calibrate_base=not a.known_base, confirm_by=a.confirm_by,
                                       quantities={"unconfined": UNCONFINED_QUANTITIES, "full": FULL_QUANTITIES,
                                                   "default": None}[a.quantities])
        first = diag.ranking[0] if diag.ranking else None
        confirmed = next((c for c in diag.ranking if c.confirmed_error is not None), None)
        rows.append({"hidden": name, "missing_effect": diag.missing_effect, "verdict": diag.verdict,
                     "complete": diag.complete, "reference_error": diag.reference_error,
                     "ranked_first": first.effect if first else None,
                     "checked": {c.effect: c.checked_error for c in diag.ranking if c.checked_error is not None},
                     "screened": {c.effect: c.screened_error for c in diag.ranking if c.screened_error is not None},
                     "baseline_error": diag.baseline_error,
                     "confirmed_effect": confirmed.effect if confirmed else None,
                     "confirmed_error": confirmed.confirmed_error if confirmed else None,
                     "dem_runs": diag.dem_runs + (base.dem_runs if base else 0), "wall_time_s": time.perf_counter() - t0})
        print("\n".join(diag.explanation))
    print(f"\n{'hidden':24s} {'found missing':24s} {'base err':>9s} {'with it':>9s} {'runs':>5s} {'wall s':>7s}")
    for r in rows:
        ce = "-" if r["confirmed_error"] is None else f"{100 * r['confirmed_error']:.1f}%"
        print(f"{r['hidden']:24s} {str(r['missing_effect']):24s} {100 * r['baseline_error']:8.1f}% {ce:>9s} "
              f"{r['dem_runs']:5d} {r['wall_time_s']:7.0f}")
    if a.json:
        Path(a.json).write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
