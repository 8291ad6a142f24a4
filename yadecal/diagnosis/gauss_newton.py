"""Coordinates and steps of the diagnosis's re-fits: each free parameter's range mapped to
[0, 1], forward-difference Jacobians of the relative residuals in those coordinates, and
bounded (trust-region) Gauss-Newton steps.

The functions that run points take ``rel(project, points, desc) -> [relative residual]``,
the diagnosis's DEM entry point (``Diagnoser._rel``: one packing, within the budget)."""
from __future__ import annotations

import itertools
from typing import Callable

import numpy as np
from scipy.optimize import lsq_linear

from yadecal.calibration.project import Project
from yadecal.diagnosis.scaled_refit import rms

STEP = 0.1              # finite-difference step, fraction of each parameter's range
TRUST = 0.35            # largest Gauss-Newton step, fraction of each range
NIL = 1e-3              # a step shorter than this (fraction of the range) moves nothing

Residuals = Callable[[Project, list, str], list]


def box(project: Project, names) -> tuple[np.ndarray, np.ndarray]:
    """The lower and upper ends of the ranges of ``names``."""
    lo = np.array([float(project.free[n][0]) for n in names])
    hi = np.array([float(project.free[n][1]) for n in names])
    return lo, hi


def coordinates(project: Project, point: dict, names) -> np.ndarray:
    """``point``'s values of ``names`` in [0, 1] over their ranges (clipped)."""
    lo, hi = box(project, names)
    return np.clip((np.array([point[n] for n in names]) - lo) / (hi - lo), 0.0, 1.0)


def point_at(project: Project, point: dict, names, u) -> dict:
    """``point`` with ``names`` at the coordinates ``u``."""
    lo, hi = box(project, names)
    return {**point, **{n: float(a + v * (b - a)) for n, a, b, v in zip(names, lo, hi, u)}}


def jacobian(rel: Residuals, project: Project, point: dict, names: list, r0: np.ndarray, desc: str,
             step: float = STEP) -> np.ndarray:
    """d(relative residual) / d(normalised parameter), forward differences of ``step`` (a fraction
    of each range) into the box."""
    lo, hi = box(project, names)
    pts, signs = [], []
    for n, a, b in zip(names, lo, hi):
        h = step * (b - a)
        sign = 1.0 if point[n] + h <= b else -1.0
        pts.append({**point, n: point[n] + sign * h})
        signs.append(sign)
    rs = rel(project, pts, desc)
    J = np.column_stack([(r - r0) / (s * step) for r, s in zip(rs, signs)]) if rs else np.zeros((len(r0), 0))
    return np.nan_to_num(J, nan=0.0)      # a failed step run: that parameter is not moved


def agreed_jacobian(jacobians: list, r0, u0, trust: float = TRUST) -> tuple[np.ndarray, list[int], np.ndarray]:
    """One Jacobian from the same differences on several packings: their mean, and the columns
    whose packings disagree on the way to move that parameter, to be held.  Each packing's
    Jacobian gives its bounded step from the residual ``r0`` at the coordinates ``u0``; a column
    is held when two packings step it opposite ways (by more than ``NIL`` each), or is nil on
    one of them (a failed run, or no response).  How alike two columns look is not the test:
    at the 500-sphere range twin's base the friction columns (cosine -0.14) stepped it -0.01
    and +0.19 of its range (session 16), at the grain-shape twin's (cosine +0.34) both stepped
    it -0.35, from 50 deg towards the twin's 35 (session 18, ``workflows/jacobian_scatter.py``).
    (mean Jacobian, held column indices, each column's least cosine between two packings, for
    the words; +1 for one packing, which holds nothing)."""
    Js = [np.asarray(J, dtype=float) for J in jacobians]
    mean = np.mean(Js, axis=0)
    least = np.ones(mean.shape[1])
    for a, b in itertools.combinations(Js, 2):
        na, nb = np.linalg.norm(a, axis=0), np.linalg.norm(b, axis=0)
        with np.errstate(invalid="ignore", divide="ignore"):
            cos = np.where((na > 0) & (nb > 0), np.sum(a * b, axis=0) / (na * nb), -1.0)
        least = np.minimum(least, cos)
    if len(Js) < 2:
        return mean, [], least
    nil = np.any([np.linalg.norm(J, axis=0) == 0 for J in Js], axis=0)
    steps = np.array([bounded_step(np.asarray(r0, dtype=float), J, np.asarray(u0, dtype=float), trust) for J in Js])
    opposite = (steps.max(axis=0) > NIL) & (steps.min(axis=0) < -NIL)
    return mean, [j for j in range(mean.shape[1]) if nil[j] or opposite[j]], least


def bounded_step(r0, J, u0, trust=TRUST, held=()):
    """Bounded least-squares step du: min |r0 + J du|, u0 + du in [0, 1], |du| <= trust; the
    coordinates ``held`` (indices) do not move."""
    ok = np.isfinite(r0)
    if not J.size:
        return np.zeros(len(u0))
    lb = np.maximum(-u0, -trust)
    ub = np.minimum(1 - u0, trust)
    lb, ub = np.minimum(lb, 0.0), np.maximum(ub, 0.0)
    lb[list(held)], ub[list(held)] = 0.0, 0.0
    ub = np.where(ub - lb < 1e-12, lb + 1e-12, ub)
    du = lsq_linear(J[ok], -r0[ok], bounds=(lb, ub)).x
    du[list(held)] = 0.0
    return du


def gauss_newton(rel: Residuals, project: Project, point: dict, names: list, r0: np.ndarray, J: np.ndarray,
                 desc: str, held=()) -> tuple[dict, np.ndarray]:
    """One bounded Gauss-Newton step (halved once if it does not help), the coordinates ``held``
    (indices) not moved; the better point."""
    u0 = coordinates(project, point, names)
    best, rbest = point, r0
    for trust in (TRUST, TRUST / 2):
        du = bounded_step(r0, J, u0, trust, held=held)
        if np.max(np.abs(du), initial=0.0) < NIL:
            break
        new = point_at(project, point, names, u0 + du)
        r = rel(project, [new], desc)[0]
        if rms(r) < rms(rbest):
            return new, r
    return best, rbest
