"""Calibrate the frictional part of a non-bonded (granular) DEM model on LIGGGHTS against a
friction angle at a porosity (003_da92f10f9c887c06.txt, Fig. 10c), with the normal
calibration loop (yadecal.calibration.calibrate.Calibrator: design -> LIGGGHTS runs -> response
surfaces -> desirability optimum -> validation over packing seeds).

The project file (workflows/granular/project.yaml) sends the measured triaxial test to
LIGGGHTS (``engines: {triaxial_compression: liggghts}``) and frees the grain sliding friction
angle and the compaction friction (which sets the porosity); the targets are
friction_angle_peak and porosity at sigma3 = 0.1 MPa (workflows/granular/friction_porosity.csv,
where every number's origin is given: the friction angle is an example value, the text of
the paper has no numbers for Fig. 10c).  Runs go to the normal run store: a second call
performs no new LIGGGHTS run.

    python workflows/calibrate_granular_friction.py [--particles 500] [--store DIR] [--json OUT]
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import replace
from pathlib import Path

from yadecal.calibration.calibrate import Calibrator
from yadecal.calibration.result import save_calibration
from yadecal.lab.laboratory import Laboratory
from yadecal.calibration.measurements import MeasurementError, load_measurements
from yadecal.calibration.project import load_project

HERE = Path(__file__).resolve().parent / "granular"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--project", default=str(HERE / "project.yaml"))
    ap.add_argument("--measurements", default=str(HERE / "friction_porosity.csv"))
    ap.add_argument("--particles", type=int, default=None, help="override the project's n_particles")
    ap.add_argument("--store", default=None, help="run store directory (default: the yadecal store)")
    ap.add_argument("--json", dest="json_out", default=None, help="write calibration.json here")
    ap.add_argument("--quiet", action="store_true", help="no progress bars")
    a = ap.parse_args(argv)

    project = load_project(a.project)
    if a.particles:
        project = replace(project, specimen=replace(project.specimen, n_particles=a.particles))
    try:
        measurements = load_measurements(a.measurements)
    except MeasurementError as err:
        raise SystemExit(str(err))
    t0 = time.perf_counter()
    cal = Calibrator(Laboratory(a.store), project, measurements, progress=not a.quiet).run()
    print(cal.summary())
    if "friction_angle" in cal.parameters:
        print(f"sliding friction coefficient mu = tan(friction_angle) = "
              f"{math.tan(math.radians(cal.parameters['friction_angle'])):.3f}")
    print(f"wall time {time.perf_counter() - t0:.0f} s, {project.specimen.n_particles} grains")
    if a.json_out:
        save_calibration(cal, a.json_out)
        print(f"wrote {a.json_out}")
    return 0 if cal.converged else 1


if __name__ == "__main__":
    sys.exit(main())
