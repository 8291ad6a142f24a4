"""The numeric settings of a calibration project: the one home of their defaults and valid
ranges.  The project file, the ``Project`` object and the command-line options all check
against these (this module is light, so that the options can be checked at parsing time)."""
from __future__ import annotations

from yadecal.lab.parameters import Parameter

SETTINGS = {p.name: p for p in [
    Parameter("tolerance", "-", 0.05, 1e-4, 1.0, "relative error allowed on every measured quantity", ()),
    Parameter("budget", "runs", 200, 1, 1e6, "new DEM runs at most", ()),
    Parameter("validation_seeds", "seeds", 3, 1, 50, "packing seeds of the validation runs", ()),
    Parameter("unseen_packings", "seeds", 2, 0, 50,
              "packings no step ran on, where the answer is run once more (the hold-out; 0: none)", ()),
    Parameter("max_iterations", "-", 4, 1, 50, "refinements of the ranges around the optimum", ()),
    Parameter("shrink", "-", 0.5, 0.05, 1.0, "range fraction kept around the optimum when refining", ()),
    Parameter("centre_points", "runs", 3, 0, 50, "centre replicates of the design (other packing seeds)", ()),
    Parameter("workers", "processes", 2, 1, 256, "engine processes side by side", ()),
    Parameter("timeout", "s", 1800.0, 1.0, 1e7, "an engine run is killed after this wall time", ()),
]}
DEFAULT_PARTICLES = 500
# The default specimen is the ISRM cylinder, D x 2D (50 x 100 mm).  Rule: the shape that needs
# fewer validation seeds, n = max over UCS, E, nu of (sd / tolerance)^2, unless the difference
# is within the sampling error of 8-packing sds (F test); on a tie the shape rock laboratories
# test.  Measured (workflows/seed_scatter.py, 8 packings, README "Seed scatter"): the UCS sets
# n for both shapes, 20 (cylinder) vs 23 (prism) at 500 spheres and 18 vs 14 at 1000 for 2 %
# (UCS sd 8.8/9.4 % and 8.3/7.4 %), a tie; so the cylinder.  LIGGGHTS tests need a prism.
DEFAULT_SHAPE = "cylinder"
LIGGGHTS_SHAPE = "prism"


def check_setting(name: str, value) -> float:
    """``value`` of the project setting ``name`` in its valid range, else ``ParameterError``."""
    return SETTINGS[name].check(value)


def default_specimen(n_particles: int | None = None, shape: str = DEFAULT_SHAPE):
    """The specimen of a project that names none (a 50 x 100 mm cylinder, 500 spheres); an
    ``n_particles`` outside the range a specimen accepts raises ``ParameterError``."""
    from yadecal.lab.specimen import Specimen
    return Specimen(shape=shape, n_particles=DEFAULT_PARTICLES if n_particles is None else n_particles)
