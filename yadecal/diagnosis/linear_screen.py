"""The linear screen (every ``confirm_by`` but "scaled").

Each quantity's response to an effect is a monotone cubic (PCHIP) through off and the levels
that ran; the residual ``r(b) + J db + g(theta)`` is minimised over theta and the base change
db (the base Jacobian J, a bounded step in the range-normalised box) -> the projected error.
A pair adds the two singles' responses.  The check runs the projected optimum on one packing
and moves it by quasi-Newton steps: the base Jacobian corrected by Broyden's rank-one update
after every run, the effects' responses the screen's curves.
"""
from __future__ import annotations

import itertools

import numpy as np
from scipy.interpolate import PchipInterpolator

from yadecal.diagnosis.effects import apply_effects, get
from yadecal.diagnosis.gauss_newton import TRUST, bounded_step, coordinates, point_at
from yadecal.diagnosis.results import Candidate
from yadecal.diagnosis.scaled_refit import fmt as _fmt, rms as _rms
from yadecal.diagnosis.screen import Screen


def curve(levels, shift):
    """An effect's screened response as a function of its level: linear through two levels,
    a monotone cubic (PCHIP) through more."""
    shift = np.nan_to_num(np.asarray(shift, dtype=float))
    if len(levels) == 2:
        return lambda th: shift[0] + (shift[1] - shift[0]) * th / levels[1]
    return PchipInterpolator(levels, shift, axis=0)


def project_residual(r0, J, u0, effects, trust: float = 1.0) -> dict:
    """min over theta (one per effect, in [0, top level that ran]) and the base change du of
    |r0 + J du + sum g_i(theta_i)|, each g_i the PCHIP through its screen levels.  Quantities
    the base could not simulate (NaN) are left out."""
    ok = np.isfinite(r0)
    curves = [curve(levels, np.asarray(shift)[:, ok]) for levels, shift in effects]
    grids = [np.linspace(0, levels[-1], 13 if len(effects) == 1 else 9) for levels, _ in effects]
    best = None
    for thetas in itertools.product(*grids) if grids else [()]:
        shift = sum((f(th) for f, th in zip(curves, thetas)), np.zeros(int(ok.sum())))
        r = r0[ok] + shift
        du = bounded_step(r, J[ok], u0, trust=trust) if J.size else np.zeros(len(u0))
        res = r + (J[ok] @ du if J.size else 0.0)
        err = float(np.sqrt(np.mean(res ** 2)))
        if best is None or err < best["error"]:
            full = np.full(ok.shape, np.nan)
            full[ok] = res
            best = {"error": err, "theta": [float(t) for t in thetas], "residual": full, "du": du}
    return best


class LinearScreen(Screen):
    """Residuals at each level, PCHIP curves, a linear re-tune of the base, Broyden checks."""

    def __init__(self, diagnoser):
        super().__init__(diagnoser, diagnoser.project)

    def run_levels(self, project, points, desc):
        return self.diagnoser._rel(project, points, desc), None

    def projection(self, base_point, r_base, J, responses, effects):
        names = list(self.project.free)
        u0 = coordinates(self.project, base_point, names)
        best = project_residual(r_base, J, u0, [(r["levels"], r["shift"]) for r in responses])
        best["point"] = {**point_at(self.project, base_point, names, u0 + best["du"]),
                         **{k: v for e, t in zip(effects, best["theta"]) for k, v in e.value_at(t).items()}}
        return best

    def check(self, c: Candidate | None, base_point: dict, r_base: np.ndarray, J: np.ndarray,
              steps: int) -> tuple[dict, np.ndarray]:
        """Run the screen's optimum of ``c`` (None: the base re-tuned, no effect) on the screen
        packing, then ``steps`` trust-region steps on a surrogate that passes through the last
        run: residual = r_k + J_k (u - u_k) + sum g_i(theta_i) - g_i(theta_i,k), the base
        Jacobian J_k corrected after every run by Broyden's rank-one update (no new Jacobian
        runs), the effects' responses the screen's curves.  The linear projection from a base
        far from its optimum is 8-40x too optimistic (docs/diagnosis.md); this is the real
        error one packing gives, after the projection's own steps.  Returns the best point and
        its residual; for a candidate, sets checked_error and moves screened_point there."""
        d = self.diagnoser
        names = list(self.project.free)
        proj = apply_effects(d.project, c.effects) if c is not None else d.project
        effects = [get(e) for e in c.effects] if c is not None else []
        curves = [(lv, np.asarray(sh)) for lv, sh in (c.curves or [])] if c is not None else []
        fns = [curve(lv, sh) for lv, sh in curves]
        g = (lambda th: sum((f(t) for f, t in zip(fns, th)), np.zeros(len(r_base))))
        u = coordinates(self.project, base_point, names)      # a candidate's: its screened point
        theta = list(c.thetas) if c is not None else []
        point = c.screened_point if c is not None else base_point
        label = c.effect if c is not None else "the base"
        r = d._rel(proj, [point], f"check {label}: the screen's optimum")[0] if c is not None else r_base
        first = _rms(r)
        Jk, trust = np.array(J, dtype=float), TRUST
        best = (point, r)
        for _ in range(steps):
            if not np.isfinite(_rms(r)):
                break
            fit = project_residual(r - g(theta), Jk, u, curves, trust=trust)
            du, th_new = np.asarray(fit["du"]), fit["theta"]
            if max(np.max(np.abs(du), initial=0.0), *(abs(a - b) for a, b in zip(th_new, theta)), 0.0) < 1e-3:
                break
            new = point_at(self.project, point, names, u + du)
            for e, t in zip(effects, th_new):
                new.update(e.value_at(t))
            r_new = d._rel(proj, [new], f"check {label}: step")[0]
            ok = np.isfinite(r_new) & np.isfinite(r)
            if du @ du > 1e-12 and ok.any():       # Broyden: the model's change the curves did not explain
                delta = (r_new - r) - (g(th_new) - g(theta))
                Jk[ok] += np.outer(delta[ok] - Jk[ok] @ du, du) / (du @ du)
            if _rms(r_new) < _rms(r):
                point, r, u, theta, best = new, r_new, u + du, list(th_new), (new, r_new)
            else:
                trust /= 2
        if c is not None:
            c.checked_error, c.screened_point, c.thetas = _rms(best[1]), best[0], theta
            c.evidence.append(f"checked on one packing: rms error {100 * first:.1f} % at the screen's optimum "
                              f"(projected {100 * c.screened_error:.1f} %), {100 * c.checked_error:.1f} % after "
                              f"{steps} quasi-Newton step(s) ({_fmt({k: v for k, v in best[0].items() if k not in names})})")
        return best

    def check_words(self, steps: int) -> str:
        return f"{steps} quasi-Newton step(s)"

    def check_points(self, checked: int, steps: int, pairs: bool) -> int:
        """The base's steps, then per checked candidate its screened optimum and its steps."""
        return steps + (checked + int(pairs)) * (1 + steps)
