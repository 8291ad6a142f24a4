"""How well do the scaled loop's surfaces predict a point they have not seen?  Leave-one-out
on the DEM runs a calibration left in its store (no new run).

Every parameter point of the calibration's specimen size found in ``--store`` (but the
pilot's) is evaluated
from the store, as the scaled loop would (each run taken to the mean packing by the packing
offsets of the other points); each point *near the optimum* (not a corner of the first
design) is then left out in turn, the surfaces are fitted to the rest and the left-out
point's mean is predicted.  Printed: the prediction error of every measured quantity and its
rms, for the polynomial the points allow alone (the loop before residual kriging) and for the
low-order polynomial with its residuals kriged (``sequential.RESIDUAL_KRIGING``).

    python workflows/surrogate_check.py --store out/rpa5_store --measurements out/rpa5/twin_full_500.csv
        [--particles 500]
"""
import argparse
import json
import math
import sqlite3
from pathlib import Path

import numpy as np

import yadecal.calibration.sequential as sequential
from yadecal.calibration import packings
from yadecal.calibration.calibrate import Calibrator
from yadecal.calibration.measurements import MeasurementError, load_measurements
from yadecal.calibration.ranges import REFERENCE, default_project, free_parameter_names
from yadecal.calibration.scaling import ScaledSpace
from yadecal.calibration.settings import default_specimen
from yadecal.lab.laboratory import Laboratory


def stored_points(store: Path, calibrator: Calibrator, particles: int) -> None:
    """Evaluate every (free values, seed) of the store's runs at ``particles`` (from the store
    only), but the pilot's (the loop does not fit it: it ran at other scales)."""
    free = list(calibrator.project.free)
    seen = [(pilot_point(calibrator.measurements), calibrator.project.specimen.seed)]
    with sqlite3.connect(store / "runs.sqlite") as db:
        for (req,) in db.execute("select request from runs where status = 'ok' order by created"):
            q = json.loads(req)
            if q["specimen"]["n_particles"] != particles or not all(k in q["material"] for k in free):
                continue
            point = ({k: q["material"][k] for k in free}, q["specimen"]["seed"])
            if point not in seen:
                seen.append(point)
    for factors, seed in seen[1:]:
        try:
            calibrator.evaluate([(factors, seed)], "from the store", budget_left=0)
        except RuntimeError:            # a point whose tests are not all stored
            continue


def pilot_point(measurements) -> dict:
    return {n: REFERENCE[n] for n in free_parameter_names(measurements)}


def leave_one_out(calibrator: Calibrator, space: ScaledSpace, factors: dict) -> list[float]:
    """Relative errors (%) of the surfaces' prediction at ``factors`` fitted without it."""
    meas = calibrator.measurements
    s_ref, _ = space.reference_scales()
    train = [p for p in calibrator.points if p["factors"] != factors]
    test = [p for p in calibrator.points if p["factors"] == factors]
    offsets = packings.packing_offsets(train, [m.key for m in meas])
    model = sequential.ScaledModel(space, meas, train, s_ref, {}, offsets)
    q, _ = model.q(space.shape_of(factors))
    slope = model.slopes(q)
    out = []
    for m in meas:
        pred = space.predict(m, q[m.key], slope, space.strength_of(factors), space.modulus_of(factors), s_ref)
        obs = np.mean([p["responses"][m.key] * (offsets[m.key].correction(p["seed"]) if m.key in offsets else 1.0)
                       for p in test if math.isfinite(p["responses"][m.key])])
        out.append(100 * (pred / obs - 1))
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--store", required=True)
    ap.add_argument("--measurements", required=True)
    ap.add_argument("--particles", type=int, default=500)
    a = ap.parse_args()
    store = Path(a.store).resolve()
    lab = Laboratory(str(store))
    try:
        meas = load_measurements(a.measurements)
    except MeasurementError as err:
        raise SystemExit(str(err))
    project = default_project(meas, lab, default_specimen(a.particles), progress=False, workers=1)
    calibrator = Calibrator(lab, project, meas, progress=False, log=lambda s: None, method="scaled")
    stored_points(store, calibrator, a.particles)
    space, why = ScaledSpace.of(project, meas)
    if space is None or space.shape_problem() is None:
        raise SystemExit(f"no dimensionless design to check: {why or 'every free parameter is a scale'}")
    problem = space.shape_problem()
    points = []
    for p in calibrator.points:
        if p["factors"] not in points:
            points.append(p["factors"])
    print(f"{len(calibrator.points)} (point, packing) pairs at {len(points)} points from {store}")
    print("quantities: " + ", ".join(m.label for m in meas))
    for kriging in (False, True):
        sequential.RESIDUAL_KRIGING = kriging
        errors = []
        print(f"\n{'low-order polynomial + kriged residuals' if kriging else 'polynomial alone (as before)'}")
        for f in points:
            coded = problem.to_coded(np.array([[space.shape_of(f)[n] for n in problem.names]]))[0]
            if np.all(np.abs(np.abs(coded) - 1) < 1e-6):       # a corner of the first design: extrapolation
                continue
            seeds = sorted(p["seed"] for p in calibrator.points if p["factors"] == f)
            e = leave_one_out(calibrator, space, f)
            errors += e
            shape = ", ".join(f"{n} {v:.3g}" for n, v in space.shape_of(f).items())
            print(f"  {shape}; packings {seeds}: " + " ".join(f"{x:+6.1f}" for x in e)
                  + f"  rms {math.sqrt(np.mean(np.square(e))):.1f} %")
        print(f"  all: rms {math.sqrt(np.mean(np.square(errors))):.1f} %")


if __name__ == "__main__":
    main()
