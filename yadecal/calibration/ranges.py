"""Sensible free micro-parameters and ranges derived from the measurements.

Dimensional analysis of a bonded-particle model at fixed resolution and packing: strengths
scale with the bond strength, moduli with the contact modulus, and Poisson's ratio depends
on kn/ks only.  One pilot DEM run at reference micro-parameters measures those scale factors
on the user's own specimen; each free parameter's range is then centred on the value that
the scale factor says would hit the measurement, wide enough for the interactions (kn/ks also
changes E; shear and tensile bond strengths both enter the UCS).

Which parameters are free follows from what was measured:
- any strength (peak stress, tensile strength, cohesion, shear strength) -> bond_tensile_strength,
  with bond_shear_strength tied to it unless both compressive and tensile strengths are
  measured, in which case both are free;
- youngs_modulus -> contact_modulus;  poissons_ratio -> stiffness_ratio;
- triaxial peaks, friction angle or cohesion -> friction_angle.
"""
from __future__ import annotations

import math

from yadecal.lab.laboratory import Laboratory
from yadecal.calibration.measurements import Measurements
from yadecal.lab.parameters import MATERIAL
from yadecal.calibration.project import Project
from yadecal.lab.specimen import Specimen
from yadecal.calibration.settings import default_specimen
from yadecal.calibration.budget import BudgetPlan, calibration_plan
from yadecal.stats.problem import Factor, Problem

REFERENCE = {"contact_modulus": 20e9, "stiffness_ratio": 2.0, "friction_angle": 30.0,
             "bond_tensile_strength": 20e6, "bond_shear_strength": 20e6}
STRENGTHS = {"peak_stress", "tensile_strength", "tensile_strength_peak", "cohesion", "peak_shear_stress",
             "residual_shear_stress"}


def free_parameter_names(measurements: Measurements) -> list[str]:
    """The micro-parameters the measurements can calibrate (see the module docstring)."""
    props = {m.property for m in measurements}
    compressive = any(m.property in ("peak_stress", "cohesion") for m in measurements)
    tensile = any(m.property in ("tensile_strength", "tensile_strength_peak") for m in measurements)
    triaxial = any(m.test.startswith("triaxial") for m in measurements) or "friction_angle" in props
    free_names = []
    if props & STRENGTHS:
        free_names.append("bond_tensile_strength")
        if compressive and tensile:
            free_names.append("bond_shear_strength")
    if "youngs_modulus" in props:
        free_names.append("contact_modulus")
    if "poissons_ratio" in props:
        free_names.append("stiffness_ratio")
    if triaxial:
        free_names.append("friction_angle")
    if not free_names:
        raise ValueError(f"{measurements.path}: nothing measured that a micro-parameter controls")

    return free_names


def default_plan(measurements: Measurements, budget: int, validation_seeds: int = 3,
                 centre_points: int = 3) -> BudgetPlan:
    """The budget plan of a calibration with a default project, known before the pilot run:
    pilot (one point, every test), design over the dimensionless factors, probes, validation
    rounds (as the scaled loop will plan them after the pilot)."""
    from yadecal.calibration.scaled_loop import MAX_PROBES
    from yadecal.calibration.sequential import first_design
    names = free_parameter_names(measurements)
    tests = len(measurements.conditions())
    shape = [n for n in names if n not in ("bond_tensile_strength", "contact_modulus")]
    points, probes = 0, 0
    if shape:
        probes = MAX_PROBES if validation_seeds > 1 else 0
        d = first_design(Problem(tuple(Factor(n, 0.0, 1.0) for n in shape)), budget - tests, tests,
                         validation_seeds, centre_points, probes)
        points = d.n if d is not None else 0
    return calibration_plan(budget, tests, points, validation_seeds, pilot=True, probes=probes)


def default_project(measurements: Measurements, lab: Laboratory, specimen: Specimen | None = None,
                    progress: bool = True, **overrides) -> Project:
    from yadecal.calibration.calibrate import Calibrator   # the pilot run uses the same evaluation path

    specimen = specimen or default_specimen()
    free_names = free_parameter_names(measurements)
    fixed = {k: v for k, v in REFERENCE.items() if k not in free_names}
    tied = {} if "bond_shear_strength" in free_names else {"bond_shear_strength": ("bond_tensile_strength", 1.0)}
    fixed.pop("bond_shear_strength", None)
    if measurements.density:
        fixed["density"] = measurements.density
    # the pilot: one point at the reference values, every test of the measurements
    pilot_free = {n: REFERENCE[n] for n in free_names}
    pilot_project = Project(free={n: (0.5 * v, 1.5 * v) for n, v in pilot_free.items()},
                            fixed=fixed, tied=tied, specimen=specimen, ranges_from="pilot",
                            **({"workers": overrides["workers"]} if "workers" in overrides else {}))
    pilot = Calibrator(lab, pilot_project, measurements, progress=progress, log=lambda s: None)
    (responses,), failed = pilot.evaluate([(pilot_free, specimen.seed)], "pilot run")
    if not any(math.isfinite(v) for v in responses.values()):
        from yadecal.calibration.budget import CalibrationStopped
        why = "; ".join(f"{test}: {msg.splitlines()[0] if msg else 'failed'}" for _, test, msg in failed[:3])
        raise CalibrationStopped(f"the pilot run gave no valid result ({why})")

    def scaled(name, props_of_interest, reference):
        ests = [m.value / responses[m.key] * reference for m in measurements
                if m.property in props_of_interest and responses.get(m.key, 0) and math.isfinite(responses[m.key])
                and responses[m.key] > 0]
        return math.exp(sum(map(math.log, ests)) / len(ests)) if ests else reference

    free = {}
    for n in free_names:
        if n in ("bond_tensile_strength", "bond_shear_strength"):
            c = scaled(n, STRENGTHS, REFERENCE[n])
            free[n] = (0.5 * c, 2.0 * c)
        elif n == "contact_modulus":
            c = scaled(n, {"youngs_modulus"}, REFERENCE[n])
            free[n] = (0.5 * c, 2.5 * c)
        elif n == "stiffness_ratio":
            nu = max(m.value for m in measurements if m.property == "poissons_ratio")
            free[n] = (1.0, 6.0) if nu <= 0.28 else (1.0, 10.0)
        elif n == "friction_angle":
            free[n] = (10.0, 50.0)
    for n, (lo, hi) in free.items():
        p = MATERIAL[n]
        free[n] = (max(lo, p.low), min(hi, p.high))
    kw = dict(free=free, fixed=fixed, tied=tied, specimen=specimen, ranges_from="pilot run + scaling")
    kw.update(overrides)
    return Project(**kw)
