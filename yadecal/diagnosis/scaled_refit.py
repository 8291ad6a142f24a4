"""A candidate re-fitted by the runs-per-answer method: closed-form scales, Gauss-Newton on the
dimensionless factors.

At fixed dimensionless factors (kn/ks, friction, shear/tensile bond strength, an effect's
parameters) a bonded-sphere model's stresses scale with the bond strength and its moduli with
the contact modulus (``calibration/scaling.py``).  So the two scales need no run: from the runs
of one point, :func:`rescaled_runs` gives what the same point would give at other scales -
unconfined strengths times the strength factor, moduli times the modulus factor, and a
triaxial peak at the confinement s3 read from the point's own peaks at s3 / f (the
confinement that is the same fraction of the bond strength), times f.  :func:`best_scales`
fits the two factors to the measurements, and :class:`ScaledRefit` takes Gauss-Newton steps
on the dimensionless factors only (finite differences, one run set per factor), with the
scales' columns of the Jacobian in closed form.  A base whose UCS is 9x too low is one scale
away from its optimum, not a linear step; that is what a linear re-tune around it missed.

>>> refit = ScaledRefit(project, measurements, run_points, log=print)     # doctest: +SKIP
>>> result = refit.run(start)                # result.point, result.error, result.history
"""
from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field, replace
from types import SimpleNamespace
from typing import Callable

import numpy as np
from scipy.interpolate import PchipInterpolator
from scipy.optimize import least_squares, lsq_linear

from yadecal.calibration.calibrate import simulated_value
from yadecal.calibration.scaling import MODULUS, SHEAR, STRENGTH, dimension

STEP = 0.1          # finite-difference step of a dimensionless factor, fraction of its range
RIDGE = 1e-3        # weight of a factor change in the screen's projection (pins what no run constrains)
TRUST = 0.35        # largest step of a dimensionless factor, fraction of its range
SCALE_TRUST = 1.0   # largest step of a scale in one Gauss-Newton step, in ln (a factor of e)
SCALE_STEP = 0.05   # a closed-form scale change below this (relative) is not run separately
RATIO = "bond_strength_ratio"
# kn/ks is freed by the re-fit when the project fixes it and a Poisson's ratio is measured: at a
# fixed kn/ks the effects that add bonds or interlocking move nu, and nothing else can undo it
STIFFNESS_RATIO = "stiffness_ratio"
STIFFNESS_RANGE = (1.0, 4.0)
POISSON_MAX = 0.5   # a run with a larger Poisson's ratio is not physical (no isotropic elastic solid has one)


# ------------------------------------------------------------------------------------------
# The scaling law applied to one point's runs (pure)
# ------------------------------------------------------------------------------------------
def _peaks(runs: dict) -> list[tuple[float, float]]:
    """(confining pressure, peak) of the point's triaxial runs, with the UCS at 0."""
    pts = []
    for c, r in runs.items():
        if r is None or not r.ok or "peak_stress" not in r.properties or c[2] is not None:
            continue
        if c[0] == "ucs":
            pts.append((0.0, float(r.properties["peak_stress"])))
        elif c[0] == "triaxial_compression":
            pts.append((float(r.properties.get("confining_pressure", c[1])), float(r.properties["peak_stress"])))
    return sorted(pts)


def _interpolate(pts, x: float) -> float:
    """Piecewise-linear through ``pts``, continued linearly by the end segments."""
    xs, ys = np.array([p[0] for p in pts]), np.array([p[1] for p in pts])
    if len(xs) == 1:
        return float(ys[0])
    if x <= xs[0]:
        return float(ys[0] + (ys[1] - ys[0]) / (xs[1] - xs[0]) * (x - xs[0]))
    if x >= xs[-1]:
        return float(ys[-1] + (ys[-1] - ys[-2]) / (xs[-1] - xs[-2]) * (x - xs[-1]))
    return float(np.interp(x, xs, ys))


def rescaled_runs(runs: dict, strength_factor: float, modulus_factor: float) -> dict:
    """What the runs of one point would give with every bond strength times ``strength_factor``
    and the contact modulus times ``modulus_factor``, at the same confining pressures.

    A property of dimension strength^a modulus^b is multiplied by f_s^a f_m^b; a confined peak
    at s3 is f_s times the point's own peak curve at s3 / f_s (the UCS at 0, linear between and
    beyond the confinements run).  Returns run-like objects (``ok``, ``properties``) for
    ``simulated_value``."""
    fs, fm = float(strength_factor), float(modulus_factor)
    peaks = _peaks(runs)
    out = {}
    for c, r in runs.items():
        if r is None or not r.ok:
            out[c] = SimpleNamespace(ok=False, properties={})
            continue
        props = {}
        for k, v in r.properties.items():
            if k == "confining_pressure" or not isinstance(v, (int, float)):
                props[k] = v
                continue
            a, b = dimension(k)
            props[k] = v * fs ** a * fm ** b
        if c[0] == "triaxial_compression" and c[2] is None and len(peaks) >= 2 and "peak_stress" in r.properties:
            s3 = float(r.properties.get("confining_pressure", c[1]))
            props["peak_stress"] = fs * _interpolate(peaks, s3 / fs)
        out[c] = SimpleNamespace(ok=True, properties=props)
    return out


def mean_runs(per_packing: list[dict]) -> dict:
    """One point's runs on several packings as one run-like set: per test, the mean of every
    numeric property over the packings where the run succeeded (``ok`` False where none did).
    What a point is ranked by when it ran on more than one packing, scaled or not."""
    if len(per_packing) == 1:
        return per_packing[0]
    out = {}
    for c in per_packing[0]:
        ok = [runs[c] for runs in per_packing if runs.get(c) is not None and runs[c].ok]
        if not ok:
            out[c] = SimpleNamespace(ok=False, properties={})
            continue
        keys = [k for k, v in ok[0].properties.items() if isinstance(v, (int, float))]
        props = {k: float(np.mean([r.properties[k] for r in ok if k in r.properties])) for k in keys}
        out[c] = SimpleNamespace(ok=True, properties=props)
    return out


def relative_residuals(measurements, runs: dict) -> np.ndarray:
    """(simulated - measured) / |measured| of every measured quantity; NaN where it is missing."""
    return np.array([(simulated_value(m, runs) - m.value) / abs(m.value) for m in measurements], dtype=float)


def rms(r) -> float:
    """rms of the finite relative residuals; inf when none is finite (nothing could be simulated)."""
    r = np.asarray(r, dtype=float)
    r = r[np.isfinite(r)]
    return float(np.sqrt(np.mean(r ** 2))) if len(r) else float("inf")


def not_physical(measurements, r, expected=None) -> str | None:
    """Why a run's residuals ``r`` are not a physical reading, or None: a quantity that is not
    finite (where ``expected``, a mask, says it should be; default every one), or a Poisson's
    ratio outside (-1, POISSON_MAX].  On the granite a UCS test read nu = 2.28 (E half its
    triaxials'): such a run is not fitted, it is a failed run."""
    r = np.asarray(r, dtype=float)
    expected = np.ones(len(r), dtype=bool) if expected is None else np.asarray(expected, dtype=bool)
    bad = [SHORT.get(m.property, m.key) for m, v, e in zip(measurements, r, expected) if e and not np.isfinite(v)]
    if bad:
        return f"{', '.join(bad)} not finite"
    for m, v in zip(measurements, r):
        nu = m.value + v * abs(m.value)
        if m.property == "poissons_ratio" and np.isfinite(nu) and not -1.0 < nu <= POISSON_MAX:
            return f"{m.key} Poisson's ratio {nu:.3g} outside (-1, {POISSON_MAX:g}]"
    return None


def best_scales(measurements, runs: dict, bounds=((1e-3, 1e3), (1e-3, 1e3))) -> tuple[float, float, np.ndarray]:
    """The strength and modulus factors that minimise the rms relative error of one point's
    runs, rescaled (``rescaled_runs``); (f_s, f_m, residuals there)."""
    r0 = relative_residuals(measurements, runs)
    if not np.any(np.isfinite(r0)):
        return 1.0, 1.0, r0
    (ls_lo, ls_hi), (lm_lo, lm_hi) = [(math.log(lo), math.log(hi)) for lo, hi in bounds]

    def fun(x):
        r = relative_residuals(measurements, rescaled_runs(runs, math.exp(x[0]), math.exp(x[1])))
        return np.nan_to_num(r, nan=0.0)

    # the peaks are piecewise linear in the strength factor: start from the best of a grid
    grid = np.linspace(ls_lo, ls_hi, 61)
    m0 = min(max(0.0, lm_lo), lm_hi)
    x0 = min((np.array([g, m0]) for g in grid), key=lambda x: float(np.sum(fun(x) ** 2)))
    best = least_squares(fun, x0, bounds=([ls_lo, lm_lo], [ls_hi, lm_hi]), diff_step=1e-4)
    fs, fm = math.exp(best.x[0]), math.exp(best.x[1])
    return fs, fm, relative_residuals(measurements, rescaled_runs(runs, fs, fm))


def scale_bounds(project, point: dict) -> tuple:
    """Bounds of the scale factors around ``point``: a scale may leave the project's box (an
    effect changes the bond strength it needs, e.g. 3x more bonds per sphere) but stays within
    a factor 30 beyond it."""
    (tlo, thi), (mlo, mhi) = project.free[STRENGTH], project.free[MODULUS]
    return ((tlo / 30 / point[STRENGTH], thi * 30 / point[STRENGTH]),
            (mlo / 30 / point[MODULUS], mhi * 30 / point[MODULUS]))


def scaled_point(point: dict, strength_factor: float, modulus_factor: float) -> dict:
    """``point`` with every bond strength times ``strength_factor`` and the contact modulus
    times ``modulus_factor`` (the dimensionless factors, bond_shear/tensile included, kept)."""
    new = dict(point)
    new[STRENGTH], new[MODULUS] = point[STRENGTH] * strength_factor, point[MODULUS] * modulus_factor
    if SHEAR in point:
        new[SHEAR] = point[SHEAR] * strength_factor
    return new


# ------------------------------------------------------------------------------------------
# The dimensionless factors: coordinates in [0, 1] over their ranges
# ------------------------------------------------------------------------------------------
FIELD_WORDS = {"friction_angle": ("friction", "{:.1f}°"), RATIO: ("σs/σt", "{:.3g}"),
               STIFFNESS_RATIO: ("kn/ks", "{:.3g}")}


class Factors:
    """The dimensionless factors of ``project``: its free parameters but the two scales
    (bond_tensile_strength, contact_modulus), the shear bond strength as its ratio to the tensile
    one (``bond_strength_ratio``, in log over 0.5-50 within the two ranges), each mapped to [0, 1]
    over its range; the names in ``hold`` left out."""

    def __init__(self, project, hold: tuple = ()):
        self.project = project
        self.names = [RATIO if n == SHEAR else n for n in project.free
                      if n not in (STRENGTH, MODULUS) and n not in hold and not (n == SHEAR and RATIO in hold)]

    def bounds(self, name: str) -> tuple[float, float]:
        if name == RATIO:
            (slo, shi), (tlo, thi) = self.project.free[SHEAR], self.project.free[STRENGTH]
            return math.log(max(0.5, slo / thi)), math.log(min(50.0, shi / tlo))
        return tuple(map(float, self.project.free[name]))

    def coords(self, point: dict) -> np.ndarray:
        u = []
        for n in self.names:
            lo, hi = self.bounds(n)
            v = math.log(point[SHEAR] / point[STRENGTH]) if n == RATIO else point[n]
            u.append((v - lo) / (hi - lo))
        return np.array(u)

    def point(self, base: dict, u, strength: float, modulus: float) -> dict:
        """``base`` with the factors at coordinates ``u`` (clipped to [0, 1]) and the two scales."""
        out = dict(base)
        ratio = base[SHEAR] / base[STRENGTH] if SHEAR in base else None
        for n, v in zip(self.names, u):
            lo, hi = self.bounds(n)
            x = lo + float(np.clip(v, 0.0, 1.0)) * (hi - lo)
            if n == RATIO:
                ratio = math.exp(x)
            else:
                out[n] = float(x)
        out[STRENGTH], out[MODULUS] = float(strength), float(modulus)
        if ratio is not None:
            out[SHEAR] = float(ratio * strength)
        return out

    @staticmethod
    def centre_signs(u0) -> list[float]:
        """The one-sided finite difference of each factor (``STEP`` of its range), towards the
        centre of its range: +1 below it, -1 from it up.  On the granite a step up of the bond
        strength ratio from 20.6 changed no reading (no bond broke in shear either way): a point
        near the top of a range learns its slope from below, where the range's other end lies."""
        return [1.0 if u < 0.5 else -1.0 for u in u0]

    @staticmethod
    def trust_bounds(u0, trust: float = TRUST, held=None) -> tuple[np.ndarray, np.ndarray]:
        """Bounds of a change du of the factors: within the range and the trust region, zero
        for a factor ``held`` (its difference run was not physical)."""
        u0 = np.asarray(u0, dtype=float)
        lb, ub = np.minimum(np.maximum(-u0, -trust), 0.0), np.maximum(np.minimum(1 - u0, trust), 0.0)
        if held is not None:
            held = np.asarray(held, dtype=bool)
            lb[held], ub[held] = 0.0, 0.0
        return lb, ub

    def values(self, point: dict) -> dict:
        """The factors of ``point`` in the field's units: {name: degrees or ratio}."""
        return {n: (point[SHEAR] / point[STRENGTH] if n == RATIO else float(point[n])) for n in self.names}


def factor_words(values: dict) -> str:
    """'friction 23.0°, σs/σt 12, kn/ks 1.57' of ``Factors.values``."""
    return ", ".join(FIELD_WORDS.get(n, (n, "{:.3g}"))[0] + " " + FIELD_WORDS.get(n, (n, "{:.3g}"))[1].format(v)
                     for n, v in values.items())


class FactorResponse:
    """The base's runs and one run per dimensionless factor a one-sided step away (``steps``,
    normalised: +-STEP): every numeric property's change per unit change of each factor - in log
    space where it stays positive, as a difference where not (a Poisson's ratio near 0).  The
    change is linear in the factors' changes du: ``change(du)`` = sum_j slope_j du_j, added to an
    effect's changes by :func:`combined_runs`.  A factor ``held`` (its run failed or was not
    physical) has no slope."""

    def __init__(self, names, steps, base_runs: dict, runs: list[dict], held=None):
        if len(names) != len(steps) or len(names) != len(runs):
            raise ValueError("a factor response needs one run set and one step per factor")
        self.names, self.base = list(names), base_runs
        self.held = np.zeros(len(names), dtype=bool) if held is None else np.asarray(held, dtype=bool)
        self.slopes = {}
        for c, r0 in base_runs.items():
            if r0 is None or not r0.ok:
                continue
            for k, v0 in r0.properties.items():
                if (k == "confining_pressure" or isinstance(v0, bool) or not isinstance(v0, (int, float))
                        or not math.isfinite(v0)):
                    continue
                vs = [_value(runs_j, c, k) for runs_j in runs]
                log = v0 > 0 and all(v is None or v > 0 for v in vs)
                f = math.log if log else float
                slope = np.array([0.0 if v is None or h else (f(v) - f(v0)) / s
                                  for v, s, h in zip(vs, steps, self.held)])
                self.slopes[(c, k)] = (log, slope)

    def change(self, du) -> dict:
        """{(condition, property): (in log space?, change from the base)} at factor changes ``du``."""
        du = np.asarray(du, dtype=float)
        return {key: (log, float(slope @ du)) for key, (log, slope) in self.slopes.items()}


def _value(runs: dict, c, k) -> float | None:
    r = runs.get(c)
    if r is None or not r.ok:
        return None
    v = r.properties.get(k)
    return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) else None


def fit_scales_and_factors(measurements, runs_at: Callable, bounds, factor_bounds) -> tuple:
    """The two scales and a bounded change du of the dimensionless factors that minimise the rms
    relative error of ``runs_at(du)`` rescaled (``rescaled_runs``): the scales from
    :func:`best_scales` at du = 0, then a bounded least-squares problem over the log-scales and
    du together (``factor_bounds`` = (lower, upper) of du: the range and trust region; a factor
    whose bounds are both 0 is held).  (f_s, f_m, du, residuals there)."""
    lb, ub = (np.asarray(b, dtype=float) for b in factor_bounds)
    du0 = np.zeros(len(lb))
    fs, fm, r = best_scales(measurements, runs_at(du0), bounds)
    free = ub - lb > 1e-12
    if not free.any() or not np.any(np.isfinite(r)):
        return fs, fm, du0, r
    (ls_lo, ls_hi), (lm_lo, lm_hi) = [(math.log(lo), math.log(hi)) for lo, hi in bounds]

    def du_of(x):
        du = du0.copy()
        du[free] = x[2:]
        return du

    def fun(x):         # a tiny ridge keeps a factor the residuals do not see where it is
        res = relative_residuals(measurements, rescaled_runs(runs_at(du_of(x)), math.exp(x[0]), math.exp(x[1])))
        return np.concatenate([np.nan_to_num(res, nan=0.0), RIDGE * x[2:]])

    lo = np.concatenate([[ls_lo, lm_lo], lb[free]])
    hi = np.concatenate([[ls_hi, lm_hi], ub[free]])
    x0 = np.clip(np.concatenate([[math.log(fs), math.log(fm)], np.zeros(int(free.sum()))]), lo, hi)
    sol = least_squares(fun, x0, bounds=(lo, hi), diff_step=1e-4)
    du = du_of(sol.x)
    r_new = relative_residuals(measurements, rescaled_runs(runs_at(du), math.exp(sol.x[0]), math.exp(sol.x[1])))
    if rms(r_new) < rms(r):
        return math.exp(sol.x[0]), math.exp(sol.x[1]), du, r_new
    return fs, fm, du0, r


# ------------------------------------------------------------------------------------------
# The scaled screen: an effect's screened runs between its levels, pairs added in log space
# ------------------------------------------------------------------------------------------
class LevelResponse:
    """One effect's screen: the runs of the base (level 0) and of each level that ran, every
    numeric property of every run interpolated between the levels - a monotone cubic (PCHIP)
    through three or more levels, linear through two - in log space where it stays positive
    (the effects multiply strengths and moduli), linearly where not (a Poisson's ratio near 0).

    ``change(theta)`` is what the effect at ``theta`` does to each property, relative to the
    base: a log-ratio or a difference.  Changes of two effects are added (:func:`combined_runs`):
    a pair is projected from its two single screens, with no new run."""

    def __init__(self, levels, runs: list[dict]):
        if len(levels) != len(runs) or len(levels) < 2 or levels[0] != 0:
            raise ValueError("a level response needs the base runs at level 0 and at least one level more")
        self.levels, self.base = [float(t) for t in levels], runs[0]
        self.curves = {}
        for c, r0 in self.base.items():
            if r0 is None or not r0.ok:
                continue
            for k, v0 in r0.properties.items():
                if k == "confining_pressure" or not isinstance(v0, (int, float)) or not math.isfinite(v0):
                    continue
                pts = [(t, float(runs_t[c].properties[k])) for t, runs_t in zip(self.levels, runs)
                       if runs_t.get(c) is not None and runs_t[c].ok
                       and isinstance(runs_t[c].properties.get(k), (int, float))
                       and math.isfinite(runs_t[c].properties[k])]
                if len(pts) < 2:
                    continue                # not measured at any level: the base value stays
                ts, ys = np.array([p[0] for p in pts]), np.array([p[1] for p in pts])
                log = bool(np.all(ys > 0))
                ys = np.log(ys) if log else ys
                fn = PchipInterpolator(ts, ys) if len(ts) > 2 else (lambda th, ts=ts, ys=ys: np.interp(th, ts, ys))
                self.curves[(c, k)] = (log, fn, float(ys[0]))

    @property
    def top(self) -> float:
        return self.levels[-1]

    def change(self, theta: float) -> dict:
        """{(condition, property): (in log space?, change from the base)} at level ``theta``."""
        theta = float(np.clip(theta, 0.0, self.top))
        return {key: (log, float(fn(theta)) - y0) for key, (log, fn, y0) in self.curves.items()}


def interaction(responses: list[LevelResponse], together: LevelResponse, thetas) -> dict:
    """What two effects do together beyond the sum of their changes, from a screen that ran them
    together along the diagonal of their single screens (``together`` at level t: each effect at
    t of its own top): the excess there, I(t) = together(t) - sum_i single_i(t top_i), read at
    t = sqrt(x_a x_b), x_i = theta_i / top_i - exact on the diagonal, nothing when one effect is
    off (the response surface's cross term x_a x_b, along the diagonal t^2).  {key: (log, I)}."""
    x = [float(np.clip(th / r.top, 0.0, 1.0)) for r, th in zip(responses, thetas)]
    t = math.sqrt(x[0] * x[1]) * together.top
    singles = [r.change(t / together.top * r.top) for r in responses]
    out = {}
    for key, (log, d) in together.change(t).items():
        parts = [ch.get(key) for ch in singles]
        if all(p is not None and p[0] == log for p in parts):
            out[key] = (log, d - sum(p[1] for p in parts))
    return out


def combined_runs(responses: list[LevelResponse], thetas, together: LevelResponse | None = None,
                  factors: FactorResponse | None = None, du=None) -> dict:
    """Run-like objects of the base with each effect's change at its theta added (log-ratios
    multiply, differences add), and their interaction (:func:`interaction`) when a screen ran
    the two ``together``, and the base's dimensionless factors' linear change at ``du``
    (``factors``); the base is the first response's (the factors' when there is none)."""
    base = responses[0].base if responses else factors.base
    props = {c: dict(r.properties) for c, r in base.items() if r is not None and r.ok}
    changes = [resp.change(theta) for resp, theta in zip(responses, thetas)]
    if together is not None:
        changes.append(interaction(responses, together, thetas))
    if factors is not None and du is not None:
        changes.append(factors.change(du))
    for change in changes:
        for (c, k), (log, d) in change.items():
            if c in props and k in props[c]:
                props[c][k] = props[c][k] * math.exp(d) if log else props[c][k] + d
    return {c: SimpleNamespace(ok=c in props, properties=props.get(c, {})) for c in base}


def scaled_projection(measurements, responses: list[LevelResponse], bounds, grid: int | None = None,
                      together: LevelResponse | None = None, factors: FactorResponse | None = None,
                      factor_bounds=None) -> dict:
    """The screen's projection after the closed-form scales: min over the effects' levels
    (a grid over [0, top] for each) of the rms error of the combined runs with the best strength
    and modulus scales (:func:`best_scales`); a pair screened ``together`` adds its interaction.
    With ``factors`` (the base's finite differences) the base's dimensionless factors change
    too, linearly within ``factor_bounds`` (:func:`fit_scales_and_factors`).  No responses:
    the base re-tuned alone.  Returns error, theta (one per effect), the two scale factors, du
    (the factors' change, normalised) and the residual there."""
    grid = grid or (13 if len(responses) == 1 else 9)
    n = len(factors.names) if factors is not None else 0
    best = None
    for thetas in itertools.product(*[np.linspace(0.0, r.top, grid) for r in responses]):
        if factors is None:
            fs, fm, r = best_scales(measurements, combined_runs(responses, thetas, together), bounds)
            du = np.zeros(0)
        else:
            fs, fm, du, r = fit_scales_and_factors(
                measurements, lambda d: combined_runs(responses, thetas, together, factors, d), bounds,
                factor_bounds if factor_bounds is not None else (np.zeros(n), np.zeros(n)))
        err = rms(r)
        if best is None or err < best["error"]:
            best = {"error": err, "theta": [float(t) for t in thetas], "strength_factor": fs,
                    "modulus_factor": fm, "du": [float(x) for x in du], "residual": r}
    return best


# ------------------------------------------------------------------------------------------
# The re-fit
# ------------------------------------------------------------------------------------------
@dataclass
class RefitResult:
    point: dict                 # the best point run (free values)
    error: float                # its rms relative error on the re-fit's packing (real runs)
    start_error: float          # at the start point
    residual: np.ndarray
    history: list = field(default_factory=list)    # one sentence per step
    runs_used: int = 0          # parameter points run (each one run per measured test)
    start_not_physical: str | None = None   # why the start's runs are not physical (nothing fitted then)

    @property
    def start_physical(self) -> bool:
        return self.start_not_physical is None


class ScaledRefit:
    """Gauss-Newton on the dimensionless factors of ``project`` with the scales in closed form.

    ``run_points(points, desc)`` runs every point on the re-fit's packing and returns each
    point's runs ({condition: RunResult}); it may raise BudgetExhausted.  The project's free
    parameters are the coordinates: ``bond_tensile_strength`` and ``contact_modulus`` are the
    scales (``bond_shear_strength`` follows the tensile strength, its ratio is a dimensionless
    factor), the rest are dimensionless factors over their ranges."""

    def __init__(self, project, measurements, run_points: Callable, log: Callable[[str], None] = print,
                 iterations: int = 1, hold: tuple = ()):
        if STRENGTH not in project.free or MODULUS not in project.free:
            raise ValueError("the scaled re-fit needs bond_tensile_strength and contact_modulus free")
        self.project, self.measurements, self.run_points, self.log = project, list(measurements), run_points, log
        self.iterations, self.hold = int(iterations), tuple(hold)
        self.factors = Factors(project, self.hold)
        self.shape = self.factors.names
        self.points_run = 0

    # coordinates: the dimensionless factors (``Factors``) -------------------------------
    def _coords(self, point: dict) -> np.ndarray:
        return self.factors.coords(point)

    def _point(self, base: dict, u, strength: float, modulus: float) -> dict:
        return self.factors.point(base, u, strength, modulus)

    def _run(self, points, desc):
        runs = self.run_points(points, desc)
        self.points_run += len(points)
        return runs

    def _better(self, r_new, r) -> bool:
        """A new run is accepted when it is physical and its rms error is lower."""
        return not_physical(self.measurements, r_new) is None and rms(r_new) < rms(r)

    def _unphysical_note(self, r) -> str:
        why = not_physical(self.measurements, r)
        return f"; not physical ({why}): counts as failed" if why else ""

    def _rescaled_point(self, point, runs):
        fs, fm, r = best_scales(self.measurements, runs, scale_bounds(self.project, point))
        return scaled_point(point, fs, fm), fs, fm, r

    # the loop ----------------------------------------------------------------------------
    def run(self, start: dict) -> RefitResult:
        start = {k: float(v) for k, v in start.items()}
        runs = self._run([start], "scaled re-fit: start")[0]
        r = relative_residuals(self.measurements, runs)
        history = [f"start: rms error {100 * rms(r):.1f} % [{_residuals(self.measurements, r)}] ({fmt(start)})"]
        self.log(history[-1])
        start_error = rms(r)
        point = start
        why = not_physical(self.measurements, r)
        if why:                 # nothing is fitted to a run that is not physical
            history.append(f"start not physical ({why}): no scales fitted to it, no step")
            self.log(history[-1])
            return RefitResult(point, math.inf, start_error, r, history, self.points_run, start_not_physical=why)
        # 1. the scales in closed form from the start's runs (no run), then run there
        new, fs, fm, r_pred = self._rescaled_point(point, runs)
        if max(abs(fs - 1), abs(fm - 1)) > SCALE_STEP and rms(r_pred) < rms(r):
            runs_new = self._run([new], "scaled re-fit: the scales in closed form")[0]
            r_new = relative_residuals(self.measurements, runs_new)
            history.append(f"scales in closed form: bond strengths x{fs:.3g}, contact modulus x{fm:.3g}: "
                           f"predicted {100 * rms(r_pred):.1f} %, run {100 * rms(r_new):.1f} % "
                           f"[{_residuals(self.measurements, r_new)}]{self._unphysical_note(r_new)}")
            self.log(history[-1])
            if self._better(r_new, r):
                point, runs, r = new, runs_new, r_new
        # 2. Gauss-Newton on the dimensionless factors and the two scales
        for it in range(1, self.iterations + 1):
            if not self.shape:
                break
            u0 = self._coords(point)
            pts, signs = [], []
            for j, sign in enumerate(self.factors.centre_signs(u0)):
                du = np.zeros(len(u0))
                du[j] = sign * STEP
                pts.append(self._point(point, u0 + du, point[STRENGTH], point[MODULUS]))
                signs.append(sign)
            fd = self._run(pts, f"scaled re-fit: Jacobian {it}")
            ok = np.isfinite(r)
            r_fd = [relative_residuals(self.measurements, fr) for fr in fd]
            # a factor whose difference run is not physical is held this iteration (no slope fitted to it)
            # ... and so is one whose run moved no measured quantity: a zero column lets the bounded
            # step take it anywhere (on the granite sigma_s/sigma_t 20.6 -> 4.7 in one step, phi -87 %)
            held = np.array([not_physical(self.measurements, rf) is not None or unchanged(rf, r) for rf in r_fd])
            cols = [np.zeros(len(r)) if h else np.nan_to_num((rf - r) / (s * STEP))
                    for rf, s, h in zip(r_fd, signs, held)]
            h = 0.01
            for fs_, fm_ in ((math.exp(h), 1.0), (1.0, math.exp(h))):
                cols.append(np.nan_to_num((relative_residuals(self.measurements, rescaled_runs(runs, fs_, fm_)) - r)
                                          / h))
            J = np.column_stack(cols)
            accepted, last = False, None
            for trust in (TRUST, TRUST / 2, TRUST / 4):     # the responses are far from linear
                flb, fub = self.factors.trust_bounds(u0, trust, held)
                lb = np.concatenate([flb, [-SCALE_TRUST, -SCALE_TRUST]])
                ub = np.concatenate([fub, [SCALE_TRUST, SCALE_TRUST]])
                ub = np.where(ub - lb < 1e-12, lb + 1e-12, ub)
                x = lsq_linear(J[ok], -r[ok], bounds=(lb, ub)).x
                if last is not None and np.allclose(x, last, atol=1e-6):
                    x = 0.5 * last                  # the region no longer binds: half the step
                last = x
                du, dls, dlm = x[:-2], x[-2], x[-1]
                new = self._point(point, u0 + du, point[STRENGTH] * math.exp(dls), point[MODULUS] * math.exp(dlm))
                predicted = rms(r[ok] + J[ok] @ x)
                runs_new = self._run([new], f"scaled re-fit: step {it}")[0]
                r_new = relative_residuals(self.measurements, runs_new)
                history.append(f"step {it} (trust {trust:.2f}): predicted {100 * predicted:.1f} %, run "
                               f"{100 * rms(r_new):.1f} % [{_residuals(self.measurements, r_new)}] ({fmt(new)})"
                               f"{self._unphysical_note(r_new)}")
                self.log(history[-1])
                if self._better(r_new, r):     # a step to a run that is not physical failed: trust halves
                    point, runs, r, accepted = new, runs_new, r_new, True
                    break
            if not accepted:
                break
        return RefitResult(point, rms(r), start_error, r, history, self.points_run)


def unchanged(r_new, r) -> bool:
    """Whether two runs' residuals are the same in every measured quantity (a factor's
    difference run that moved nothing: its slope is not known to be zero, only not seen)."""
    return bool(np.allclose(np.nan_to_num(r_new), np.nan_to_num(r), rtol=0.0, atol=1e-9))


def with_free_stiffness_ratio(project, measurements):
    """The project with kn/ks free over STIFFNESS_RANGE when it is fixed (or defaulted) and a
    Poisson's ratio is measured; otherwise the project itself."""
    if STIFFNESS_RATIO in project.free or not any(m.property == "poissons_ratio" for m in measurements):
        return project
    fixed = {k: v for k, v in project.fixed.items() if k != STIFFNESS_RATIO}
    return replace(project, free={**project.free, STIFFNESS_RATIO: STIFFNESS_RANGE}, fixed=fixed)


SHORT = {"youngs_modulus": "E", "poissons_ratio": "nu", "peak_stress": "UCS", "cohesion": "c",
         "friction_angle": "phi", "tensile_strength": "T"}


def _residuals(measurements, r) -> str:
    """'E +3.3 %, nu +26.4 %, ...': each quantity's relative error."""
    return ", ".join(f"{SHORT.get(m.property, m.key)} {100 * v:+.1f} %" for m, v in zip(measurements, r))


def fmt(point: dict) -> str:
    """'name value, ...' of a parameter point (3 significant digits), for logs and evidence."""
    return ", ".join(f"{k} {v:.3g}" for k, v in point.items())
