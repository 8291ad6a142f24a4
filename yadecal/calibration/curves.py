"""Measured stress–strain curves as calibration targets, and curve-to-curve misfits.

A curve is reduced to three numbers that do not depend on its stress scale or strain scale
together, so each can be a target next to the peak stress and the modulus:

- ``strain_at_peak``: axial strain at the peak stress;
- ``prepeak_shape``: the mean of σ/σ_peak over ε/ε_peak from 0 to 1 (0.5 for a straight line
  to the peak; above 0.5 the curve bends over before the peak, below it stiffens first, as
  when cracks close);
- ``postpeak_drop``: the strain beyond the peak needed to lose 10 % of the peak stress, as a
  fraction of the strain at peak (small: brittle; large: ductile).

``with_curve_targets(measurements)`` adds one ``CurveTarget`` per feature for every
measurement row that has a curve (``curve`` column); the calibration treats them as any
other measured quantity (response surface, target-is-best goal, validation over seeds).

``curve_misfit(simulated, measured)`` compares two curves on a common strain axis (the
strains both cover) and gives the rms stress difference per segment, pre-peak and
post-peak (split at the measured peak), relative to the measured peak stress.
``seed_band`` puts several simulated curves on one strain axis: mean, min and max.
"""
from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from yadecal.calibration.measurements import Measurement, MeasurementError, Measurements, load_curve

DROP = 0.10                 # post-peak drop: strain to lose this fraction of the peak stress
FEATURES = {                # name -> (display unit, factor from SI to it, meaning)
    "strain_at_peak": ("‰", 1e3, "axial strain at the peak"),
    "prepeak_shape": ("-", 1.0, "mean of σ/σ_peak over ε/ε_peak in [0, 1] (0.5: straight)"),
    "postpeak_drop": ("-", 1.0, f"strain past the peak to lose {100 * DROP:g} % of it, / strain at peak"),
}


@dataclass(frozen=True)
class Curve:
    """Axial strain (compression positive) and axial stress (Pa) of one test."""
    strain: np.ndarray
    stress: np.ndarray

    @classmethod
    def measured(cls, path) -> "Curve":
        c = load_curve(path)
        return cls(np.asarray(c["axial_strain"], float), 1e6 * np.asarray(c["axial_stress_MPa"], float))

    @classmethod
    def simulated(cls, path) -> "Curve":
        """A scene's curve.csv (axial_strain, axial_stress in Pa)."""
        with open(path, newline="") as fh:
            rows = list(csv.DictReader(fh))
        if not rows or "axial_strain" not in rows[0]:
            raise ValueError(f"{path}: no axial_strain column")
        return cls(np.array([float(r["axial_strain"]) for r in rows]),
                   np.array([float(r["axial_stress"]) for r in rows]))

    @property
    def peak_index(self) -> int:
        return int(np.argmax(self.stress))

    @property
    def peak_stress(self) -> float:
        return float(self.stress[self.peak_index])

    def at(self, strain) -> np.ndarray:
        """Stress at these strains, interpolated along the curve; a strain that steps back
        (noise, an unloading loop) is held at its running maximum so the axis stays ordered."""
        return np.interp(strain, np.maximum.accumulate(self.strain), self.stress)


def features(curve: Curve) -> dict:
    """strain_at_peak, prepeak_shape, postpeak_drop of one curve (NaN where undefined)."""
    k = curve.peak_index
    eps_p, sig_p = float(curve.strain[k]), float(curve.stress[k])
    out = {"strain_at_peak": eps_p, "prepeak_shape": float("nan"), "postpeak_drop": float("nan")}
    if not (eps_p > 0 and sig_p > 0) or k < 2:
        return out
    x = curve.strain[:k + 1] / eps_p
    y = curve.stress[:k + 1] / sig_p
    order = np.argsort(x, kind="stable")
    x, y = x[order], y[order]
    grid = np.linspace(0.0, 1.0, 201)
    out["prepeak_shape"] = float(np.trapezoid(np.interp(grid, x, y, left=0.0), grid))
    after = np.nonzero(curve.stress[k:] <= (1 - DROP) * sig_p)[0]
    if len(after):
        j = k + int(after[0])
        s0, s1 = curve.stress[j - 1], curve.stress[j]           # interpolate the crossing
        e0, e1 = curve.strain[j - 1], curve.strain[j]
        t = (s0 - (1 - DROP) * sig_p) / (s0 - s1) if s0 != s1 else 1.0
        out["postpeak_drop"] = float((e0 + t * (e1 - e0) - eps_p) / eps_p)
    return out


@dataclass(frozen=True)
class CurveTarget(Measurement):
    """One feature of a measured curve, as a calibration target (value in SI: strain)."""
    feature: str = "prepeak_shape"

    def to_display(self, v_si):
        return None if v_si is None else v_si * FEATURES[self.feature][1]

    def simulated(self, run) -> float:
        """The feature of a simulated run's curve (NaN for a failed run or no curve)."""
        if run is None or not run.ok or not run.curve or not Path(run.curve).exists():
            return float("nan")
        try:
            return features(Curve.simulated(run.curve))[self.feature]
        except (ValueError, KeyError):
            return float("nan")


def curve_targets(measurements: Measurements) -> list[CurveTarget]:
    """The curve features of every measurement row with a curve (one curve per condition);
    a feature the measurements already give as a row (e.g. strain_at_peak) is not repeated.
    A curve whose feature is undefined (e.g. it never falls 10 % below its peak) is a
    MeasurementError naming the file, before any DEM run."""
    base = Path(measurements.path).parent
    given = {(m.condition, m.property) for m in measurements}
    out, seen, problems = [], set(), []
    for m in measurements:
        if not m.curve or m.condition in seen or m.is_envelope:
            continue
        seen.add(m.condition)
        f = features(Curve.measured(base / m.curve))
        for name, (unit, _, _) in FEATURES.items():
            if (m.condition, name) in given:
                continue
            if not math.isfinite(f[name]):
                problems.append(f"{base / m.curve}: curve {name} undefined (a {name} target needs a curve "
                                f"{'that falls 10 % below its peak' if name == 'postpeak_drop' else 'with a rising branch'})")
                continue
            out.append(CurveTarget(test=m.test, property=name, value=f[name], unit=unit,
                                   confining_pressure=m.confining_pressure, joint_dip=m.joint_dip,
                                   specimen=m.specimen, curve=m.curve, line=m.line,
                                   source=f"curve {m.curve}", feature=name))
    if problems:
        raise MeasurementError(problems)
    return out


def with_curve_targets(measurements: Measurements) -> Measurements:
    """The measurements plus the features of their curves as targets."""
    return Measurements(rows=list(measurements.rows) + curve_targets(measurements),
                        path=measurements.path, density=measurements.density)


def common_axis(curves, n: int = 200) -> np.ndarray:
    """Strains from 0 to the largest strain that every curve reaches."""
    top = min(float(np.max(c.strain)) for c in curves)
    return np.linspace(0.0, max(top, 0.0), n)


def curve_misfit(simulated: Curve, measured: Curve, n: int = 200) -> dict:
    """rms stress difference / measured peak, pre-peak and post-peak (split at the measured
    peak strain), on the strains both curves cover; NaN for a segment they do not share."""
    grid = common_axis([simulated, measured], n)
    diff = (simulated.at(grid) - measured.at(grid)) / measured.peak_stress
    split = float(measured.strain[measured.peak_index])
    out = {"common_strain_max": float(grid[-1])}
    for name, sel in (("pre_peak", grid <= split), ("post_peak", grid > split)):
        out[name] = float(np.sqrt(np.mean(diff[sel] ** 2))) if sel.sum() >= 2 else float("nan")
    out["whole"] = float(np.sqrt(np.mean(diff ** 2)))
    return out


def seed_band(curves, n: int = 200) -> dict:
    """Simulated curves of several seeds on one strain axis (0 to the shortest curve's end):
    strain, mean, low and high stress (Pa)."""
    grid = common_axis(curves, n)
    ys = np.array([c.at(grid) for c in curves])
    return {"strain": grid, "mean": ys.mean(axis=0), "low": ys.min(axis=0), "high": ys.max(axis=0)}
