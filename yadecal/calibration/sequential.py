"""The scaled, sequential calibration loop: a small design over the dimensionless factors
only, scales in closed form, validation rounds that are data too.

1. Design (``fitting_design``: the largest quadratic-capable design the budget allows, over
   the shape factors of :class:`~yadecal.calibration.scaling.ScaledSpace`; none when every
   free parameter is a scale) at the reference scales, on one packing with centre
   replicates on the validation packings (the packings' offsets are known before the first
   probe, ``packings.py``).
2. Normalised responses of *every* run so far (design and validation, at whatever scales
   they were run, each taken to the mean packing) -> response surfaces over the shape
   factors (ANOVA as usual), of an order that keeps half the points as residual freedom,
   plus the kriging of their residuals (exact at every point sampled, ``surface_order``).
3. Desirability optimum over the shape factors, the two scales found in closed form at
   every candidate point.
4. Validation over the validation seeds.  The validated point corrects the surfaces where
   it matters (a bias term equal to the observed minus the fitted normalised response at
   the last validated point: the trust-region model is exact there), so the next optimum
   uses it; when the validated error stops falling, a star of new points around the optimum
   (half the range) refines the surfaces there.
5. Stop: every quantity within tolerance with its seed standard error inside the
   tolerance (extra seeds at the same point when that is what is missing, up to
   ``uncertainty.MAX_EXTRA_SEEDS``); a quantity out of reach (its optimum pinned to a bound,
   or its target beyond every normalised response sampled, and confirmed by validation);
   a validated error that does not fall in two rounds; the budget; the iteration limit.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.interpolate import RBFInterpolator
from scipy.optimize import minimize
from scipy.stats import qmc

from yadecal.calibration.budget import BudgetExhausted
from yadecal.calibration.scaling import CONFINED, ScaledSpace, dimension, point_slopes
import pyDOE3

from yadecal.stats.design import Design, fitting_design
from yadecal.stats.desirability import Goal, overall_desirability
from yadecal.stats.rsm import ResponseSurface, model_matrix, model_terms


RESIDUAL_KRIGING = True   # the surfaces' residuals interpolated (ScaledModel._fit_residuals)


def surface_order(k: int, distinct: int, runs: int) -> str:
    """The polynomial order of a normalised-response surface over ``distinct`` points
    (``runs`` rows).  With RESIDUAL_KRIGING the polynomial keeps half its points as residual
    freedom and the kriging of its residuals takes up the rest, exact at every point
    sampled; without, the highest order with 2 residual degrees of freedom.  Measured on the
    5-parameter twin's 500-sphere runs (``workflows/surrogate_check.py``, README):
    leave-one-out errors of 10.2 % rms with the polynomial the points allow, 4.0 % with the
    low-order one and its kriged residuals."""
    quad, tfi = len(model_terms(k, "quadratic")), len(model_terms(k, "2fi"))
    if RESIDUAL_KRIGING:
        for order, terms in (("quadratic", quad), ("2fi", tfi)):
            if distinct >= 2 * (terms + 1):
                return order
        return "linear"
    if distinct >= quad + 1 and runs >= quad + 2:
        return "quadratic"
    return "2fi" if distinct >= tfi + 3 else "linear"


class ScaledModel:
    """Surfaces of the normalised responses over the shape factors + closed-form scales."""

    def __init__(self, space: ScaledSpace, measurements, points: list, s_ref: float, weights: dict,
                 offsets: dict | None = None):
        """``offsets``: key -> ``packings.PackingOffsets``; every run is taken to the mean
        packing (its packing's offset removed) before the surfaces are fitted."""
        self.space, self.measurements, self.s_ref, self.weights = space, measurements, s_ref, weights
        self.offsets = offsets or {}
        self.problem = space.shape_problem()
        self.rows = [self._normalise(p) for p in points]
        self.rows = [r for r in self.rows if r is not None]
        self.surfaces = {}
        self._fast = {}       # key -> (terms, coefficients, covariance): predictions without statsmodels
        self._residual = {}   # key -> interpolant of the surface's residuals (_fit_residuals)
        self.bias = {m.key: 0.0 for m in measurements}
        self.pooled_slope = {}
        for test in CONFINED:
            v = [r["slopes"][test] for r in self.rows if test in r["slopes"]]
            if v:
                self.pooled_slope[test] = float(np.mean(v))
        if self.problem is not None:
            self._fit()

    def _normalise(self, p):
        f = p["factors"]
        s, e = self.space.strength_of(f), self.space.modulus_of(f)
        slopes = point_slopes(p["runs"])
        q = {}
        for m in self.measurements:
            y = p["responses"].get(m.key, float("nan"))
            if not math.isfinite(y):
                continue
            if m.key in self.offsets:
                y *= self.offsets[m.key].correction(p["seed"])
            v = self.space.normalised(m, y, s, e)
            if dimension(m.property) == (1, 0) and m.test in CONFINED and m.confining_pressure > 0 \
                    and not m.is_envelope:
                b = slopes.get(m.test, self.pooled_slope.get(m.test, 0.0) if hasattr(self, "pooled_slope") else 0.0)
                v += b * (m.confining_pressure / self.s_ref - m.confining_pressure / s)
            q[m.key] = v
        if not q:
            return None
        return {"shape": self.space.shape_of(f), "q": q, "slopes": slopes, "seed": p["seed"], "factors": f}

    def _fit(self):
        names = self.problem.names
        k = self.problem.k
        for m in self.measurements:
            pts = [r for r in self.rows if m.key in r["q"]
                   and self.problem.contains([r["shape"][n] for n in names], tol=1e-6)]
            if len(pts) < k + 2:
                continue
            X = np.array([[r["shape"][n] for n in names] for r in pts])
            y = np.array([r["q"][m.key] for r in pts])
            distinct = len({tuple(np.round(x, 9)) for x in X})
            order = surface_order(k, distinct, len(pts))
            try:
                surf = ResponseSurface(order).fit(X, y, self.problem, response=m.key)
            except (ValueError, np.linalg.LinAlgError):
                continue
            self.surfaces[m.key] = surf
            cov = np.asarray(surf.ols.cov_params(), dtype=float)
            self._fast[m.key] = (surf.terms, np.asarray(surf.ols.params, dtype=float), cov)
            self._fit_residuals(m.key, X, y, surf)

    def _fit_residuals(self, key: str, X: np.ndarray, y: np.ndarray, surf) -> None:
        """Kriging of what the surface misses: a radial-basis interpolant (scipy's
        ``RBFInterpolator``, linear kernel, a constant trend) through the surface's residuals
        at the distinct points sampled (replicates averaged), so the model is exact where it
        has been run and the surface still carries the trends between - the correction the
        trust region needs where a low-order surface lacks fit (RESIDUAL_KRIGING)."""
        if not RESIDUAL_KRIGING:
            return
        coded = self.problem.to_coded(X)
        resid = y - np.asarray(surf.ols.fittedvalues, dtype=float)
        groups: dict = {}
        for x, r in zip(np.round(coded, 9), resid):
            groups.setdefault(tuple(x), []).append(r)
        if len(groups) < self.problem.k + 2:
            return
        xs = np.array(list(groups))
        rs = np.array([np.mean(v) for v in groups.values()])
        try:
            self._residual[key] = RBFInterpolator(xs, rs, kernel="linear", degree=0)
        except (ValueError, np.linalg.LinAlgError):
            pass

    # -- prediction -------------------------------------------------------------------------
    def q(self, shape: dict) -> tuple[dict, dict]:
        """Normalised predictions (at the reference confinement) and their standard errors."""
        out, se = {}, {}
        x = None if self.problem is None else np.array([[shape[n] for n in self.problem.names]])
        for m in self.measurements:
            if m.key in self.surfaces:
                terms, beta, cov = self._fast[m.key]
                row = model_matrix(self.problem.to_coded(x), terms)[0]
                kriged = self._residual.get(m.key)
                out[m.key] = float(row @ beta) + self.bias[m.key] + \
                    (float(kriged(self.problem.to_coded(x))[0]) if kriged is not None else 0.0)
                v = float(row @ cov @ row)
                se[m.key] = math.sqrt(v) if v >= 0 and math.isfinite(v) else float("nan")
            else:
                vals = [r["q"][m.key] for r in self.rows if m.key in r["q"]]
                out[m.key] = (float(np.mean(vals)) if vals else float("nan")) + self.bias[m.key]
                se[m.key] = float(np.std(vals, ddof=1) / math.sqrt(len(vals))) if len(vals) > 1 else float("nan")
        return out, se

    def slopes(self, q: dict) -> dict:
        out = dict(self.pooled_slope)
        for test in CONFINED:
            prop = "peak_shear_stress" if test == "direct_shear" else "peak_stress"
            pts = [(m.confining_pressure / self.s_ref, q[m.key]) for m in self.measurements
                   if m.test == test and m.property == prop and not m.is_envelope and m.joint_dip is None
                   and math.isfinite(q.get(m.key, float("nan")))]
            if len({u for u, _ in pts}) >= 2:
                u, v = np.array(pts).T
                out[test] = float(np.polyfit(u, v, 1)[0])
        return out

    def evaluate(self, shape: dict) -> dict:
        """Shape factors -> scales in closed form and every measured quantity (SI)."""
        q, se = self.q(shape)
        slope = self.slopes(q)
        s, e = self.space.best_scales(self.measurements, q, slope, self.s_ref, self.weights)
        pred = {m.key: self.space.predict(m, q[m.key], slope, s, e, self.s_ref) for m in self.measurements}
        pred_se = {m.key: abs(self.space.scaled(m, se[m.key], s, e)) for m in self.measurements}
        return {"shape": dict(shape), "strength": s, "modulus": e, "predicted": pred, "se": pred_se,
                "q": q, "slopes": slope}

    def set_bias(self, shape: dict, observed_q: dict):
        """Make the model exact at a validated point (observed normalised means)."""
        self.bias = {k: 0.0 for k in self.bias}
        fitted, _ = self.q(shape)
        for k, v in observed_q.items():
            if math.isfinite(v) and math.isfinite(fitted.get(k, float("nan"))):
                self.bias[k] = v - fitted[k]

    # -- optimum ----------------------------------------------------------------------------
    def optimum(self, importance: dict, seed: int = 0, centre=None, radius: float = 1.0) -> dict:
        """Desirability optimum over the shape factors (scales in closed form at every point);
        with ``centre`` (coded) only within ``radius`` (coded, per factor) of it: a trust region."""
        meas = {m.key: m.value for m in self.measurements}
        if self.problem is None:
            ev = self.evaluate({})
            return {**ev, "coded": np.zeros(0), **self._desirability(ev, meas, importance, None)}
        k = self.problem.k
        lo, hi = -np.ones(k), np.ones(k)
        if centre is not None:
            c = np.asarray(centre, dtype=float)
            lo, hi = np.maximum(lo, c - radius), np.minimum(hi, c + radius)
        cand = lo + qmc.Sobol(k, seed=seed).random(128) * (hi - lo)
        design = (self.problem.to_coded(np.array([[r["shape"][n] for n in self.problem.names] for r in self.rows]))
                  if self.rows else np.zeros((0, k)))
        design = design[np.all((design >= lo - 1e-9) & (design <= hi + 1e-9), axis=1)] if len(design) else design
        cand = np.vstack([cand, design]) if len(design) else cand
        if centre is not None:
            cand = np.vstack([cand, np.clip(centre, lo, hi)])

        def shape_of(x):
            return dict(zip(self.problem.names, self.problem.to_actual(np.atleast_2d(x))[0]))

        evals = [self.evaluate(shape_of(x)) for x in cand]
        rel = np.array([[abs(ev["predicted"][key] / v - 1) if v else 0.0 for key, v in meas.items()] for ev in evals])
        rel = np.where(np.isfinite(rel), rel, 1.0)
        half = {key: max(0.5, 1.2 * float(np.max(rel[:, j]))) for j, key in enumerate(meas)}

        def neg_d(x):
            ev = self.evaluate(shape_of(np.clip(x, lo, hi)))
            return -self._desirability(ev, meas, importance, half)["desirability"]

        d0 = np.array([-neg_d(x) for x in cand])
        starts = cand[np.argsort(-d0)[:8]]
        best = None
        for x0 in starts:
            res = minimize(neg_d, x0, method="Nelder-Mead", bounds=list(zip(lo, hi)),
                           options={"xatol": 1e-6, "fatol": 1e-10, "maxiter": 600 * k})
            if best is None or res.fun < best.fun:
                best = res
        x = np.clip(best.x, lo, hi)
        ev = self.evaluate(shape_of(x))
        return {**ev, "coded": x, **self._desirability(ev, meas, importance, half)}

    def best_sampled(self, importance: dict) -> dict:
        """The shape of the sampled point whose model prediction (scales in closed form) is
        the most desirable: where the trust region starts."""
        meas = {m.key: m.value for m in self.measurements}
        evs = [self.evaluate(r["shape"]) for r in self.rows]
        half = {k: 0.5 for k in meas}
        return max(evs, key=lambda ev: self._desirability(ev, meas, importance, half)["desirability"])["shape"]

    def coded(self, shape: dict) -> np.ndarray:
        return self.problem.to_coded(np.array([[shape[n] for n in self.problem.names]]))[0]

    def _desirability(self, ev, meas, importance, half):
        ind, r = {}, []
        for key, v in meas.items():
            h = abs(v) * (half or {}).get(key, 0.5)
            g = Goal.target_is_best(v, low=v - h, high=v + h, importance=importance.get(key, 5))
            y = ev["predicted"][key]
            ind[key] = float(g.desirability(y)) if math.isfinite(y) else 0.0
            r.append(importance.get(key, 5))
        D = float(overall_desirability({k: np.array([d]) for k, d in ind.items()}, r)[0]) if ind else 0.0
        return {"desirability": D, "individual": ind}

    def report_goals(self, ev: dict) -> dict:
        """Target-is-best goals on the normalised responses at the optimum's scales (what the
        report's desirability contours show)."""
        goals = {}
        for m in self.measurements:
            if m.key not in self.surfaces:
                continue
            target = self.space.normalised(m, m.value, ev["strength"], ev["modulus"])
            if dimension(m.property) == (1, 0) and m.test in CONFINED and m.confining_pressure > 0 \
                    and not m.is_envelope:
                b = ev["slopes"].get(m.test, 0.0)
                target -= b * (m.confining_pressure / ev["strength"] - m.confining_pressure / self.s_ref)
            target -= self.bias[m.key]
            y = self.surfaces[m.key].y
            half = max(abs(target - float(np.min(y))), abs(float(np.max(y)) - target), 0.05 * abs(target))
            goals[m.key] = Goal.target_is_best(target, low=target - half, high=target + half,
                                               importance=5)
        return goals

    # -- reach --------------------------------------------------------------------------------
    def pinned(self, ev: dict) -> list[str]:
        """Factors (shape or scale) of an optimum on a bound of the project's ranges."""
        out = []
        if self.problem is not None:
            x = self.problem.to_coded(np.array([[ev["shape"][n] for n in self.problem.names]]))[0]
            for n, c in zip(self.problem.names, x):
                if abs(c) >= 0.98:
                    out.append(f"{n} at its {'upper' if c > 0 else 'lower'} bound")
        for name, val in (("bond_tensile_strength", ev["strength"]), ("contact_modulus", ev["modulus"])):
            if name in self.space.scale_names:
                lo, hi = self.space.scale_bounds(name)
                if val <= lo * 1.001 or val >= hi * 0.999:
                    out.append(f"{name} at its {'upper' if val >= hi * 0.999 else 'lower'} bound")
        return out

    def beyond_span(self, ev: dict) -> dict:
        """key -> 'above' / 'below' for targets (normalised at the optimum's scales) outside
        every normalised response sampled."""
        out = {}
        for m in self.measurements:
            vals = [r["q"][m.key] for r in self.rows if m.key in r["q"]]
            if len(vals) < 3:
                continue
            t = self.space.normalised(m, m.value, ev["strength"], ev["modulus"])
            if dimension(m.property) == (0, 0):    # scales cannot move it: a plain span test
                if t > max(vals):
                    out[m.key] = "above"
                elif t < min(vals):
                    out[m.key] = "below"
        return out


PROPERTY_WORDS = {"peak_stress": "peak strength", "youngs_modulus": "Young's modulus",
                  "poissons_ratio": "Poisson's ratio", "tensile_strength": "tensile strength",
                  "cohesion": "cohesion", "friction_angle": "friction angle", "strain_at_peak": "strain at peak",
                  "peak_shear_stress": "peak shear stress", "residual_shear_stress": "residual shear stress"}
TEST_WORDS = {"ucs": "in uniaxial compression", "direct_tension": "in direct tension",
              "brazilian": "in the Brazilian test", "triaxial_compression": "in triaxial compression",
              "triaxial_extension": "in triaxial extension", "direct_shear": "in direct shear",
              "uniaxial_strain": "in uniaxial strain"}
FACTOR_WORDS = {"stiffness_ratio": "kn/ks", "friction_angle": "the inter-particle friction angle",
                "bond_strength_ratio": "the shear/tensile bond strength ratio",
                "bond_tensile_strength": "the bond strength", "contact_modulus": "the contact modulus"}


def field_words(row: dict) -> str:
    """'Poisson's ratio in uniaxial compression', 'peak strength in triaxial compression at 20 MPa'."""
    text = f"{PROPERTY_WORDS.get(row['property'], row['property'])} {TEST_WORDS.get(row['test'], row['test'])}"
    cp = row.get("confining_pressure_MPa") or 0
    if cp and row["property"] not in ("cohesion", "friction_angle"):
        text += f" at {cp:g} MPa"
    return text


def factor_words(reason: str) -> str:
    for name, words in FACTOR_WORDS.items():
        if reason.startswith(name + " "):
            return words + reason[len(name):]
    return reason


def describe_reach(measurements, rows: list, tolerance: float, reasons: list, beyond: dict) -> tuple[list, str]:
    """Quantities out of reach (validated error beyond tolerance) in the field's words."""
    out = []
    for r in rows:
        e = r.get("relative_error")
        if e is None or abs(e) <= tolerance:
            continue
        if r.get("z") is not None and abs(r["z"]) <= 2:     # within the seed scatter and the
            continue                                       # measurement's std: noise, not reach
        direction = "too high" if e > 0 else "too low"
        out.append({"key": r["key"], "label": r["label"], "direction": direction,
                    "relative_error": e, "beyond_sampled_span": beyond.get(r["key"])})
    if not out:
        return [], ""
    words = {r["key"]: field_words(r) for r in rows}
    parts = [f"{words[o['key']]} (the model stays {o['direction']}: {100 * o['relative_error']:+.0f} %)"
             for o in out]
    why = ("; ".join(factor_words(r) for r in reasons) if reasons else "the validated error no longer falls")
    return out, ("out of the base model's reach: " + ", ".join(parts) + f" — at the best point found {why}; "
                 "run `yadecal diagnose` to find the physical effect that is missing")


def affordable_points(budget_left: int, tests: int, validation_seeds: int) -> int:
    return (budget_left - validation_seeds * tests) // max(tests, 1)


def screening_start(k: int) -> np.ndarray:
    """The cheapest sequential start in k coded factors: three levels for one factor; a
    two-level Plackett-Burman screen (a 2^(3-1) half fraction for three) plus the centre
    otherwise - linear effects and a curvature check, the rest learnt from the probes."""
    if k == 1:
        return np.array([[-1.0], [0.0], [1.0]])
    return np.vstack([np.asarray(pyDOE3.pbdesign(k), dtype=float)[:, :k], np.zeros((1, k))])


def first_design(problem, budget_left: int, tests: int, validation_seeds: int, centre_points: int = 1,
                 probes: int = 0):
    """The first design of the scaled loop (see :func:`design_points`), or None if no point
    fits.  ``centre_points``: runs at the centre in all, the first on the design's packing
    and each further one on the next packing (replicates, room permitting)."""
    n = affordable_points(budget_left - probes * tests, tests, validation_seeds)
    if n < 1:
        return None
    quad = fitting_design(problem, n, centre_points=centre_points, prefer="smallest_quadratic")
    screen = screening_start(problem.k)
    room_quad = affordable_points(budget_left - probes * tests, tests, 2 * validation_seeds)
    if len(quad.coded) <= room_quad and quad.kind != "partial_star" or len(screen) > n:
        return quad
    extra = min(max(0, centre_points - 1), n - len(screen))
    screen = np.vstack([screen, np.zeros((extra, problem.k))])
    return Design(problem=problem, coded=screen, kind="screening_start",
                  is_centre=np.all(np.abs(screen) < 1e-9, axis=1))


def design_points(space: ScaledSpace, budget_left: int, tests: int, validation_seeds: int,
                  centre_points: int, s_ref: float, e_ref: float, seed: int, probes: int = 0):
    """The first design (free values, seed) over the shape factors, shrunk to the budget:
    the smallest design a full quadratic fits when it leaves room for ``probes`` probes and
    two validation rounds, else the screening start (:func:`screening_start`), else a part
    of the star."""
    problem = space.shape_problem()
    if problem is None:
        return [], None
    d = first_design(problem, budget_left, tests, validation_seeds, centre_points, probes)
    if d is None:
        return [], None
    d = d.with_seeds(seed)
    pts = [(space.free_values(dict(zip(problem.names, map(float, row))), s_ref, e_ref), int(sd))
           for row, sd in zip(d.actual, d.seeds)]
    return pts, d


def star_points(space: ScaledSpace, shape: dict, radius: float, strength: float, modulus: float, seed: int,
                existing: list):
    """A star of half-width ``radius`` (fraction of each range) around ``shape``, clipped to the
    bounds, minus points already run."""
    problem = space.shape_problem()
    if problem is None:
        return []
    pts = []
    for f in problem.factors:
        for sign in (-1, 1):
            s = dict(shape)
            s[f.name] = float(np.clip(shape[f.name] + sign * radius * f.half_range, f.low, f.high))
            if abs(s[f.name] - shape[f.name]) < 1e-9 * max(1.0, abs(shape[f.name])):
                continue
            if any(all(abs(s[n] - e.get(n, np.inf)) <= 0.02 * problem[n].half_range for n in problem.names)
                   for e in existing):
                continue
            pts.append((space.free_values(s, strength, modulus), seed))
    return pts


__all__ = ["ScaledModel", "describe_reach", "design_points", "star_points", "affordable_points",
           "BudgetExhausted"]
