"""Honest twin data for calibration benchmarks: measurements made by the base model at known
micro-parameters, but *not* with the calibration's own settings - another specimen (cylinders
of H/D 2.5, the upper ISRM range, against the calibration's D x 2D; the same sphere size),
packing seeds the calibration never uses, another platen (glued end-layer thickness) - and
with relative noise, written as a normal measurements CSV (std = noise and seed scatter).

>>> path = honest_twin(lab, truth, "m.csv", quantities=UCS_QUANTITIES)     # doctest: +SKIP
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from yadecal.calibration.measurements import DISPLAY_UNIT, PROPERTIES, write_measurements
from yadecal.lab.specimen import Specimen

UCS_QUANTITIES = [("ucs", 0.0, "peak_stress"), ("ucs", 0.0, "youngs_modulus"), ("ucs", 0.0, "poissons_ratio")]
FULL_QUANTITIES = UCS_QUANTITIES + [("direct_tension", 0.0, "tensile_strength")] + \
    [("triaxial_compression", p, "peak_stress") for p in (5e6, 10e6, 20e6)]
TWIN_SEEDS = (101, 102, 103)            # calibrations use seeds 1, 2, 3, ...
TWIN_NUMERICS = {"clamp_thickness_radii": 2.0}   # calibrations: 3.0 (the default)
TWIN_SHAPE, TWIN_HEIGHT_RATIO = "cylinder", 2.5   # calibrations: cylinders of H/D 2 (settings.py)


def twin_specimen(particles: int, seed: int, shape: str = TWIN_SHAPE, height_ratio: float = TWIN_HEIGHT_RATIO,
                  width: float = 0.05, packing: dict | None = None) -> Specimen:
    """The twin's specimen: ``shape`` of width ``width`` and height ``height_ratio`` x width,
    with as many spheres as keeps the sphere size of a D x 2D specimen of ``particles``;
    ``packing``: specimen factors of a hidden effect (e.g. clump_aspect for grain_shape)."""
    return Specimen(shape=shape, width=width, height=height_ratio * width,
                    n_particles=round(particles * height_ratio / 2.0), seed=seed, **(packing or {}))


def honest_twin(lab, truth: dict, path, quantities=None, particles: int = 300, shape: str = TWIN_SHAPE,
                seeds=TWIN_SEEDS, noise: float = 0.02, numerics=None, rng_seed: int = 0, model: str = "cohfrict",
                workers: int = 1, progress: bool = False, height_ratio: float = TWIN_HEIGHT_RATIO,
                packing: dict | None = None) -> Path:
    """Run ``truth`` on ``twin_specimen`` specimens (with the specimen factors ``packing``) with
    ``seeds`` and ``numerics``; mean + noise -> CSV."""
    quantities = quantities or FULL_QUANTITIES
    numerics = TWIN_NUMERICS if numerics is None else numerics
    rng = np.random.default_rng(rng_seed)
    reqs = {}
    for test, cp, _ in quantities:
        cond = {"confining_pressure": cp} if test.startswith("triaxial") else {}
        for s in seeds:
            spec = twin_specimen(particles, s, shape, height_ratio, packing=packing)
            reqs[(test, cp, s)] = lab.request(test, model=model, material=truth, conditions=cond, specimen=spec,
                                              numerics=numerics)
    results = dict(zip(reqs, lab.run_many(list(reqs.values()), workers=workers, progress=progress,
                                          desc="twin measurements")))
    rows = []
    for test, cp, prop in quantities:
        vals = [results[(test, cp, s)].properties.get(prop) for s in seeds if results[(test, cp, s)].ok]
        rows.append({**measured_row(test, cp, prop, vals, noise, rng),
                     "source": f"twin: {shape} H/D {height_ratio:g}, seeds {','.join(map(str, seeds))}, "
                               f"noise {100 * noise:g} %"})
    return write_measurements(rows, path)


def measured_row(test: str, confining_pressure: float, prop: str, values: list, noise: float, rng) -> dict:
    """One row of a twin's measurements file from the runs' values of one quantity: their mean
    with a relative Gaussian ``noise`` drawn from ``rng``, and as its std the noise and the
    standard error of that mean combined; in the property's display unit."""
    vals = [v for v in values if v is not None]
    if not vals:
        raise RuntimeError(f"twin: every {test} run at {confining_pressure / 1e6:g} MPa failed")
    mean, sd = float(np.mean(vals)), float(np.std(vals, ddof=1)) if len(vals) > 1 else 0.0
    value = mean * (1 + noise * rng.standard_normal())
    unit = DISPLAY_UNIT[prop]
    f = PROPERTIES[prop][unit]
    std = float(np.hypot(noise * mean, sd / np.sqrt(len(vals))))
    return {"test": test, "confining_pressure_MPa": f"{confining_pressure / 1e6:g}", "property": prop,
            "value": f"{value / f:.6g}", "unit": unit, "std": f"{std / f:.3g}"}
