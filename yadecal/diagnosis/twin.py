"""Twin experiments: "measurements" produced by the DEM itself at known micro-parameters
(optionally with a hidden effect switched on and realistic noise), written as a normal
measurements CSV.  They test that calibration recovers what is known and that diagnosis
finds what was hidden."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from yadecal.calibration.measurements import write_measurements
from yadecal.calibration.project import SPECIMEN_FACTORS, Project
from yadecal.calibration.twin_data import TWIN_HEIGHT_RATIO, TWIN_NUMERICS, TWIN_SEEDS, TWIN_SHAPE, measured_row
from yadecal.lab.laboratory import Laboratory
from yadecal.lab.parameters import NUMERICS

# (test, confining pressure Pa, joint dip, property)
DEFAULT_QUANTITIES = [("ucs", 0.0, None, "peak_stress"), ("ucs", 0.0, None, "youngs_modulus"),
                      ("direct_tension", 0.0, None, "tensile_strength"),
                      ("triaxial_compression", 5e6, None, "peak_stress")]


def split_numerics(parameters: dict, numerics: dict | None = None) -> tuple[dict, dict]:
    """A twin's full parameter set as (material, numerics): a numerical setting among the
    parameters (bond_detection_factor) goes to the scene's numerics, over ``numerics``."""
    return ({k: v for k, v in parameters.items() if k not in NUMERICS},
            {**(numerics or {}), **{k: v for k, v in parameters.items() if k in NUMERICS}})


def make_twin(lab: Laboratory, project: Project, parameters: dict, path, quantities=None,
              noise: float = 0.02, seeds=TWIN_SEEDS, rng_seed: int = 0, progress: bool = False,
              specimen=None, numerics: dict | None = None) -> Path:
    """Run the model at ``parameters`` (full micro-parameter set incl. any effect; numerical
    settings such as bond_detection_factor go to the scene's numerics) on ``seeds`` (packings
    not used by the calibration), average, add ``noise`` (relative, normal) and write a
    measurements CSV whose std column holds the noise and the standard error of the seeds'
    mean combined (the rule of yadecal.calibration.twin_data).  ``specimen``
    and ``numerics`` let the twin differ from the model that will diagnose it (another
    shape, thicker glued platens)."""
    quantities = quantities or DEFAULT_QUANTITIES
    parameters, numerics = split_numerics(parameters, numerics)
    specimen = specimen or project.specimen
    rng = np.random.default_rng(rng_seed)
    reqs = {}
    for test, cp, dip, _ in quantities:
        cond = {}
        if test not in ("ucs", "direct_tension", "brazilian"):
            cond["confining_pressure"] = cp
        if dip is not None:
            cond["joint_dip"] = dip
        for s in seeds:
            reqs[(test, cp, dip, s)] = lab.request(test, model=project.model, material=parameters,
                                                   conditions=cond, specimen=specimen.with_seed(s),
                                                   numerics=numerics)
    results = dict(zip(reqs, lab.run_many(list(reqs.values()), workers=project.workers, progress=progress,
                                          desc="twin measurements")))
    rows = []
    for test, cp, dip, prop in quantities:
        vals = [results[(test, cp, dip, s)].properties.get(prop) for s in seeds
                if results[(test, cp, dip, s)].ok]
        rows.append({**measured_row(test, cp, prop, vals, noise, rng),
                     "joint_dip_deg": "" if dip is None else f"{dip:g}"})
    return write_measurements(rows, path)


# A small synthetic rock for twin diagnoses: base micro-parameters, the hidden effect's value.
TWIN_BASE = {"bond_tensile_strength": 20e6, "bond_shear_strength": 20e6, "contact_modulus": 20e9,
             "stiffness_ratio": 2.0, "friction_angle": 30.0}
HIDDEN = {"interaction_range": {"bond_detection_factor": 1.3},
          "rolling_resistance": {"rolling_stiffness": 1.0, "rolling_strength": 0.3},
          "unbonded_contacts": {"unbonded_fraction": 0.1},
          "strength_heterogeneity": {"strength_cv": 0.5},
          "porosity": {"compaction_friction_deg": 10.0},
          "grain_shape": {"clump_aspect": 1.6},
          "joint_set": {"joint_friction_angle": 15.0, "joint_normal_stiffness": 2.5e10,
                        "joint_shear_stiffness": 2.5e10}}
TWIN_QUANTITIES = DEFAULT_QUANTITIES + [("ucs", 0.0, None, "poissons_ratio")]
# Unconfined only (UCS peak, E, nu and direct tension): the cheap set the CI twins use.
UNCONFINED_QUANTITIES = [q for q in TWIN_QUANTITIES if q[0] != "triaxial_compression"]
# The realistic set (issue 13): UCS peak, E, nu, direct tension, triaxial peaks at 5, 10, 20 MPa.
FULL_QUANTITIES = UNCONFINED_QUANTITIES + [("triaxial_compression", p, None, "peak_stress") for p in (5e6, 10e6, 20e6)]
JOINT_QUANTITIES = [("ucs", 0.0, d, "peak_stress") for d in (0.0, 30.0, 60.0, 90.0)] + \
                   [("ucs", 0.0, 0.0, "youngs_modulus")]


def base_project(particles: int = 150, **kw) -> Project:
    """The base model a twin diagnosis starts from: bond strength and contact modulus free, on
    the calibration's default specimen (the ISRM D x 2D cylinder, as `yadecal diagnose` uses)."""
    from yadecal.calibration.settings import default_specimen
    opts = dict(free={"bond_tensile_strength": (10e6, 40e6), "contact_modulus": (10e9, 40e9)},
                fixed={"stiffness_ratio": 2.0, "friction_angle": 30.0},
                tied={"bond_shear_strength": ("bond_tensile_strength", 1.0)},
                specimen=default_specimen(particles), design="central_composite",
                max_iterations=1, ranges_from="twin experiment", workers=1)
    opts.update(kw)
    return Project(**opts)


# How a twin differs from the model that diagnoses it, the same rule as the calibration's twins
# (yadecal.calibration.twin_data): the model tests D x 2D cylinders, the "lab" cylinders of H/D
# 2.5 of the same sphere size, glues end layers 2 radii thick in direct tension (the model 3),
# and uses its own packings (seeds 101-103, the model's 1, 2, 3, ...).
def twin_specimen_like(model_specimen):
    """The twin's specimen: TWIN_SHAPE of H/D TWIN_HEIGHT_RATIO, the model's width and sphere size."""
    w = model_specimen.width
    return model_specimen.like(TWIN_SHAPE, w, TWIN_HEIGHT_RATIO * w)


def twin_diagnosis(lab: Laboratory, hidden: str | None, out_dir, particles: int = 150, noise: float = 0.02,
                   effects=None, confirm: int = 1, budget: int = 600, progress: bool = False, log=print,
                   quantities=None, calibrate_base: bool = True, confirm_by: str = "refit",
                   unlike: bool = True, pairs: bool = True):
    """Measurements made with ``hidden`` switched on (None: the base model itself; "a+b": two
    effects at once) -> base calibration -> diagnosis.  Returns (diagnosis, base calibration,
    measurements path).  ``unlike``: the twin is made on cylinders of H/D 2.5 with thinner glued
    platens (twin_specimen_like, TWIN_NUMERICS), the diagnosis runs on D x 2D cylinders.

    ``calibrate_base=False`` starts the diagnosis from the twin's own base parameters
    (TWIN_BASE) instead of calibrating them first (base calibration is then None): the
    diagnosis still re-tunes them, in its screen and in every confirmation.  It saves the
    base design, and every twin then shares one screen (the same runs, served by the store)."""
    from dataclasses import replace as _replace

    from yadecal.calibration.calibrate import Calibrator
    from yadecal.calibration.result import save_calibration
    from yadecal.diagnosis.diagnose import Diagnoser
    from yadecal.diagnosis.report import write_diagnosis
    from yadecal.calibration.measurements import load_measurements
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    project = base_project(particles)
    truth = dict(TWIN_BASE)
    truth_project = project
    quantities = quantities or TWIN_QUANTITIES
    spec_overrides = {}
    for name in (hidden.split("+") if hidden else []):
        values = HIDDEN[name]
        if name == "joint_set":
            truth_project = _replace(project, model="jcfpm")
            quantities = JOINT_QUANTITIES
        over = {k: v for k, v in values.items() if k in SPECIMEN_FACTORS}
        spec_overrides.update(over)
        truth.update({k: v for k, v in values.items() if k not in over})
    spec = truth_project.specimen
    if unlike:
        spec = twin_specimen_like(spec)
    if spec_overrides:
        spec = _replace(spec, **spec_overrides)
    path = make_twin(lab, truth_project, truth, out / "measurements.csv", quantities=quantities, noise=noise,
                     progress=progress, specimen=spec, numerics=TWIN_NUMERICS if unlike else None)
    meas = load_measurements(path)
    if calibrate_base:
        base = Calibrator(lab, project, meas, progress=progress, log=log).run()
        save_calibration(base, out / "base_calibration.json")
        factors = {k: base.parameters[k] for k in project.free}
    else:
        base, factors = None, {k: TWIN_BASE[k] for k in project.free}
    diag = Diagnoser(lab, meas, project, factors, effects=effects, budget=budget, confirm=confirm,
                     confirm_by=confirm_by, pairs=pairs, progress=progress, log=log).run()
    write_diagnosis(diag, meas, out)
    return diag, base, path
