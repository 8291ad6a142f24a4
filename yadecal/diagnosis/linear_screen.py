"""The linear screen (every ``confirm_by`` but "scaled").

Each quantity's response to an effect is a monotone cubic (PCHIP) through off and the levels
that ran; the residual ``r(b) + J db + g(theta)`` is minimised over theta and the base change
db (the base Jacobian J, a bounded step in the range-normalised box) -> the projected error.
A pair adds the two singles' responses.  The projection only orders what to check.  The check
is a cheap re-fit on the first validation packings (the Diagnoser's ``rank_packings``, their
runs averaged): the candidate's start run, the closed-form scale step from
those runs (``scale_step``: an effect that puts 3x more bonds per sphere needs bond strengths 3x
lower, one scale away, which a linear step in a bounded box cannot reach), the candidate's own
Jacobian on each check packing (their mean, a parameter two packings step opposite ways held), and
bounded Gauss-Newton steps.  A single the projection left off starts at the
screen level whose runs, scaled in closed form, predict the least error (``level_start``).  A
sampled single (grain shape: its parameter builds another packing) is not differentiated in its
parameter: its check samples the screen levels, and the screen's optimum, on the check's packings
(``sampled_start``).
"""
from __future__ import annotations

import itertools
from dataclasses import replace

import numpy as np
from scipy.interpolate import PchipInterpolator

from yadecal.calibration.scaling import MODULUS, SHEAR, STRENGTH
from yadecal.diagnosis.effects import apply_effects, get
from yadecal.diagnosis.gauss_newton import NIL, TRUST, agreed_jacobian, bounded_step, coordinates, point_at
from yadecal.diagnosis.results import Candidate
from yadecal.diagnosis.scaled_refit import (SCALE_STEP, best_scales, fmt as _fmt, mean_runs, relative_residuals,
                                            rms as _rms, scale_bounds, scaled_point)
from yadecal.diagnosis.screen import LEVELS, Screen


def curve(levels, shift):
    """An effect's screened response as a function of its level: linear through two levels,
    a monotone cubic (PCHIP) through more."""
    shift = np.nan_to_num(np.asarray(shift, dtype=float))
    if len(levels) == 2:
        return lambda th: shift[0] + (shift[1] - shift[0]) * th / levels[1]
    return PchipInterpolator(levels, shift, axis=0)


def project_residual(r0, J, u0, effects, trust: float = 1.0, held=()) -> dict:
    """min over theta (one per effect, in [0, top level that ran]) and the base change du of
    |r0 + J du + sum g_i(theta_i)|, each g_i the PCHIP through its screen levels, the base
    coordinates ``held`` (indices) not moved.  Quantities the base could not simulate (NaN) are
    left out."""
    ok = np.isfinite(r0)
    curves = [curve(levels, np.asarray(shift)[:, ok]) for levels, shift in effects]
    grids = [np.linspace(0, levels[-1], 13 if len(effects) == 1 else 9) for levels, _ in effects]
    best = None
    for thetas in itertools.product(*grids) if grids else [()]:
        shift = sum((f(th) for f, th in zip(curves, thetas)), np.zeros(int(ok.sum())))
        r = r0[ok] + shift
        du = bounded_step(r, J[ok], u0, trust=trust, held=held) if J.size else np.zeros(len(u0))
        res = r + (J[ok] @ du if J.size else 0.0)
        err = float(np.sqrt(np.mean(res ** 2)))
        if best is None or err < best["error"]:
            full = np.full(ok.shape, np.nan)
            full[ok] = res
            best = {"error": err, "theta": [float(t) for t in thetas], "residual": full, "du": du}
    return best


SCALES = (STRENGTH, SHEAR, MODULUS)
GAIN = 0.9              # the scale step is taken when it promises at most this fraction of the rms error


def scalable(project, point: dict) -> bool:
    """Whether both scales are free at ``point``: bond tensile strength and contact modulus free,
    the shear bond strength free too or tied to the tensile one (so that scaling keeps the ratio)."""
    shear_follows = (SHEAR in project.free and SHEAR in point) or \
        (project.tied.get(SHEAR, (None,))[0] == STRENGTH)
    return all(k in project.free and k in point for k in (STRENGTH, MODULUS)) and shear_follows


def scale_step(measurements, project, point: dict, runs: dict):
    """The closed-form scale step from one run point (``scaled_refit.best_scales``): every bond
    strength times f_s and the contact modulus times f_m, with the residual it predicts (no
    run).  The scales may leave the project's box by up to 30x (``scaled_refit.scale_bounds``):
    the box was drawn for the base, and an effect changes the scales it needs (bonds across gaps
    at 1.3 need a third of the bond strength; the 500-sphere range twin's truth, 40 MPa, lies
    below its box's 74 MPa).  None when a scale is not free or the step gains little."""
    if not scalable(project, point):
        return None
    (s_lo, s_hi), (m_lo, m_hi) = scale_bounds(project, point)
    r0 = relative_residuals(measurements, runs)
    fs, fm, r_hat = best_scales(measurements, runs, ((s_lo, s_hi), (m_lo, m_hi)))
    if max(abs(np.log(fs)), abs(np.log(fm))) < SCALE_STEP or not _rms(r_hat) < GAIN * _rms(r0):
        return None
    return scaled_point(point, fs, fm), r_hat, (fs, fm)


def boxed_around(project, points):
    """``project`` with each scale's range moved where ``points`` leave it: from half their
    lowest value, or to twice their highest, and wholly around them when they all lie outside;
    the check's Jacobian steps (10 % of a range) and trust region (35 %) then stay in
    proportion to the scale it works at."""
    free = dict(project.free)
    for k in SCALES:
        values = [p[k] for p in points if k in p]
        if k not in free or not values:
            continue
        lo, hi = free[k]
        v_lo, v_hi = min(values), max(values)
        if v_hi < lo or v_lo > hi:                  # all outside: a box of their own
            free[k] = (v_lo / 2, v_hi * 2)
        else:
            free[k] = (min(lo, v_lo / 2) if v_lo < lo else lo, max(hi, v_hi * 2) if v_hi > hi else hi)
    return replace(project, free=free)


def rescaled_jacobian(J: np.ndarray, names: list, r_from: np.ndarray, p_from: dict, r_to: np.ndarray,
                      p_to: dict) -> np.ndarray:
    """The base Jacobian (at ``p_from``, residual ``r_from``) carried to ``p_to`` (``r_to``) with
    each quantity's elasticities d ln y / d ln p held: row i times y_i(to) / y_i(from), a scale's
    column times p(from) / p(to).  Per range-normalised parameter dy/du = e y / p, so the same
    relative change of a strength needs a smaller step once its value is 3x lower."""
    rows = (1 + np.asarray(r_to, dtype=float)) / (1 + np.asarray(r_from, dtype=float))
    rows = np.where(np.isfinite(rows) & (rows > 0), rows, 1.0)
    cols = np.array([p_from[n] / p_to[n] if n in SCALES and p_to.get(n) else 1.0 for n in names])
    return J * rows[:, None] * cols[None, :]


def theta_of(effect, point: dict) -> float:
    """How far ``point`` puts ``effect`` from 'off' to the top of its range (the mean over its
    parameters), the screen's level coordinate."""
    ts = [(point[k] - effect.off.get(k, lo)) / (hi - effect.off.get(k, lo))
          for k, (lo, hi) in effect.free.items() if k in point and hi != effect.off.get(k, lo)]
    return float(np.mean(ts)) if ts else 0.0


class LinearScreen(Screen):
    """Residuals at each level, PCHIP curves, a linear re-tune of the base; checks that re-fit."""

    refits = True

    def __init__(self, diagnoser):
        super().__init__(diagnoser, diagnoser.project)
        self.base_point = None          # where the screen's levels ran, once it has run (``prepare``)

    def run_levels(self, project, points, desc):
        return self.diagnoser._rel(project, points, desc), None

    def projection(self, base_point, r_base, J, responses, effects):
        names = list(self.project.free)
        u0 = coordinates(self.project, base_point, names)
        held = [names.index(n) for n in self.diagnoser.base_held if n in names]    # their packings disagree
        best = project_residual(r_base, J, u0, [(r["levels"], r["shift"]) for r in responses], held=held)
        best["point"] = {**point_at(self.project, base_point, names, u0 + best["du"]),
                         **{k: v for e, t in zip(effects, best["theta"]) for k, v in e.value_at(t).items()}}
        return best

    def prepare(self, base_point: dict):
        self.base_point = dict(base_point)          # where the levels ran (``level_start``)

    def check_seeds(self) -> list[int]:
        """The check's packings: the screen's and the next validation ones (``rank_packings``)."""
        return list(self.diagnoser.rank_seeds)

    def _ranked(self, project, point: dict, desc: str) -> tuple[dict, list[dict]]:
        """``point`` run on the check's packings: (the runs averaged over them, each packing's
        own runs, the screen packing's first)."""
        per_packing = self.diagnoser._runs_on_packings(project, point, desc, self.check_seeds())
        return mean_runs(per_packing), per_packing

    def level_start(self, c: Candidate):
        """Where to check a single that the projection left off: the level that ran whose runs,
        at their closed-form scales, predict the lowest error (the runs come from the run store:
        no new run).  (point, predicted error), or None."""
        d = self.diagnoser
        e = get(c.effects[0])
        proj = e.apply(d.project)
        best = None
        for t in (c.curves[0][0][1:] if c.curves else []):
            point = {**self.base_point, **e.value_at(t)}
            if not scalable(self.project, point):
                return None
            runs = d._runs(proj, [point], f"screen: {c.effect}")[0]
            step = scale_step(d.measurements, self.project, point, runs)
            start, err = (step[0], _rms(step[1])) if step else (point, _rms(relative_residuals(d.measurements, runs)))
            if best is None or err < best[1]:
                best = (start, err, t)
        return best

    def sampled(self, c: Candidate):
        """The effect of a single whose check samples its levels (``Effect.sampled``), else None."""
        if len(c.effects) != 1 or self.base_point is None:
            return None
        e = get(c.effects[0])
        return e if e.sampled else None

    def sampled_start(self, c: Candidate, proj) -> tuple[dict, dict, list, np.ndarray, str]:
        """Where the check of a sampled single starts, and its parameter's Jacobian column
        (``Effect.sampled``: its parameter builds another packing, so a finite difference of 10 %
        of its range in it is rough; from the 300-sphere grain-shape twin's projected clump
        aspect 1.15 no step helped, session 10).  Each screen level (at the base the levels ran
        at, whose screen-packing runs are in the store) and the screen's own optimum (its value
        with the base factors the projection re-tuned with it) run on the check's packings; the
        start is the one whose runs, at their closed-form scales, predict the least error.  The
        levels alone keep the screen's base: on the 500-sphere grain-shape twin (session 14) they
        started at 12.9 % where the projection, which re-tunes friction and kn/ks with the
        clumps, had put 4.8 % (run, that optimum read 138 % at its scales: session 15).  The
        column is the least-squares slope of the levels' averaged residuals over the parameter's
        range coordinate (a secant across the whole range, not a difference).
        (start point, its averaged runs, each packing's runs, the column, the words)."""
        e, d = get(c.effects[0]), self.diagnoser
        (name, (lo, hi)), = e.free.items()
        starts = [({**self.base_point, **e.value_at(t)}, f"level {_fmt(e.value_at(t))}", True) for t in LEVELS]
        if c.screened_point and all(c.screened_point != p for p, _, _ in starts):
            starts.append((dict(c.screened_point), f"the screen's optimum ({_fmt(c.screened_point)})", False))
        best, said, levels = None, [], []
        for point, what, is_level in starts:
            runs, per_packing = self._ranked(proj, point, f"check {c.effect}: {what}")
            r = relative_residuals(d.measurements, runs)
            if is_level:
                levels.append(((point[name] - lo) / (hi - lo), r))
            step = scale_step(d.measurements, self.project, point, runs)
            err = _rms(step[1] if step else r)
            said.append(f"{what} {100 * err:.1f} %")
            if best is None or err < best[0]:
                best = (err, point, runs, per_packing, what)
        u = np.array([x for x, _ in levels])
        R = np.array([r for _, r in levels])
        column = np.nan_to_num(((u - u.mean()) @ (R - R.mean(axis=0))) / ((u - u.mean()) @ (u - u.mean())))
        words = (f"; {name} sampled at its screen levels and the screen's optimum, each at its scales "
                 f"({', '.join(said)}): started at {best[4]}, its Jacobian column the slope through the levels")
        return best[1], best[2], best[3], column, words

    def effect_points(self, effect) -> int:
        """Check points a single's own part costs beyond its start: its Jacobian columns on each
        check packing, or for a sampled effect its screen levels on the check's other packings
        (their screen-packing runs are stored), and the screen's optimum on every check packing,
        less the start they replace."""
        if effect.sampled:
            return (len(self.check_seeds()) - 1) * len(LEVELS)
        return effect.n_parameters * len(self.check_seeds())

    def fallback(self, c: Candidate, start: dict, error: float) -> dict | None:
        """The last try of a check in which no step helped: the single's best screen level at the
        closed-form scales its runs call for (``level_start``, no new run to find it), when that
        predicts less than ``error`` and is not where the check started.  A clump packing changes
        with the clump aspect, so a finite difference in it is rough: on the 300-sphere grain-shape
        twin neither step helped from 16.3 %, and its level 1.9 at its scales ran 14.8 % (session 10)."""
        if len(c.effects) != 1 or self.base_point is None:
            return None
        found = self.level_start(c)
        if found is None or not found[1] < error or found[0] == start:
            return None
        return dict(found[0])

    def check(self, c: Candidate | None, base_point: dict, r_base: np.ndarray, J: np.ndarray,
              steps: int) -> tuple[dict, np.ndarray]:
        """A cheap re-fit of ``c`` on the check's packings (``check_seeds``: the screen's and the
        next validation packings, their runs averaged), every parameter (base and effect) free:
        run its start (``start``: the screen's optimum, or a sampled single's best of its levels
        and that optimum), take the closed-form scale step from those runs, compute the
        candidate's own Jacobian there (``own_jacobians``, one point per parameter on each check
        packing: bonds across gaps multiply the UCS 6-8x at the top screen level, so the base's
        Jacobian is no guide there; corrected by rank-one updates it ranked rolling resistance at
        32.7 % where one step on its own Jacobian reached 7.5 %, session 8), then up to
        ``steps`` bounded Gauss-Newton tries (``tries``), a parameter that two packings' Jacobians
        step opposite ways from the scaled start held (``agreed``).  Every point, start,
        differences and tries, runs on every check packing: one 300-sphere packing put grain
        shape's truth at 18.7 % where three put it at 7.8 %, and one 500-sphere packing's
        friction column pointed away from another's (session 16).  Sets
        ``checked_error`` and moves ``screened_point`` to the best point run (its confirmation
        then only compares: ``Diagnoser.refitted``).  The base (``c`` None) was re-fitted on its
        Jacobian on the same packings before the screen: returned as it is."""
        if c is None:
            return base_point, r_base
        d = self.diagnoser
        proj = apply_effects(d.project, c.effects)
        names = list(proj.free)
        point, runs, per_packing, column, words = self.start(c, proj)
        r = relative_residuals(d.measurements, runs)
        anchor, r_anchor = point, r
        scaled = scale_step(d.measurements, self.project, point, runs)       # None when not scalable
        if scaled is not None:                 # the steps start where the scales put it (not run)
            anchor, r_anchor, (fs, fm) = scaled
            words += (f"; scale step (bond strengths x {fs:.3g}, contact modulus x {fm:.3g}) predicted "
                      f"{100 * _rms(r_anchor):.1f} %")
        proj = boxed_around(proj, [point, anchor])      # the scales may have left the base's box
        Js = [rescaled_jacobian(J, names, r, point, r_anchor, anchor)
              for J in self.own_jacobians(c, proj, names, point, per_packing, column)]
        Jc, held, said_held = self.agreed(c, names, Js, r_anchor, coordinates(proj, anchor, names))
        best, said = self.tries(c, proj, names, (point, r), (anchor, r_anchor, scaled is None), Jc, steps,
                                fallback=column is None, held=held)
        said = said_held + said
        c.checked_error, c.screened_point = _rms(best[1]), best[0]
        c.thetas = [theta_of(get(e), best[0]) for e in c.effects]
        c.evidence.append(f"checked on {d.checked_on} (re-fitted on its own Jacobian, {len(names)} parameters): "
                          f"rms error {100 * _rms(r):.1f} % at the start (projected {100 * c.screened_error:.1f} %)"
                          f"{words}{said}, {100 * c.checked_error:.1f} % at the best point run "
                          f"({_fmt({k: v for k, v in best[0].items() if k not in self.project.free})})")
        return best

    def start(self, c: Candidate, proj) -> tuple[dict, dict, list, np.ndarray | None, str]:
        """The check's start, run on its packings: the screen's optimum, or for a sampled single
        the best of its levels and that optimum (``sampled_start``, with its parameter's Jacobian column).
        (point, averaged runs, each packing's runs, the sampled column or None, words)."""
        if self.sampled(c) is not None:
            return self.sampled_start(c, proj)
        point = dict(c.screened_point)
        runs, per_packing = self._ranked(proj, point, f"check {c.effect}: start")
        return point, runs, per_packing, None, ""

    def own_jacobians(self, c: Candidate, proj, names: list, point: dict, per_packing: list,
                      column: np.ndarray | None) -> list[np.ndarray]:
        """The candidate's Jacobian at its start on each check packing: one finite difference per
        parameter there (``per_packing``: the start's runs on each); a sampled parameter's column
        is the slope through its levels (``column``), the same on every packing."""
        d, sampled = self.diagnoser, self.sampled(c)
        differenced = [n for n in names if column is None or n not in sampled.free]
        Js = [d._jacobian(proj, point, differenced, relative_residuals(d.measurements, runs),
                          f"check {c.effect}: its Jacobian", seed=seed)
              for seed, runs in zip(self.check_seeds(), per_packing)]
        if column is None:
            return Js
        return [np.column_stack([J[:, differenced.index(n)] if n in differenced else column for n in names])
                for J in Js]

    def agreed(self, c: Candidate, names: list, Js: list, r0: np.ndarray, u0: np.ndarray
               ) -> tuple[np.ndarray, list[int], str]:
        """The packings' Jacobians as one (``gauss_newton.agreed_jacobian``: their mean, a parameter
        two packings would step opposite ways from ``r0`` held; a sampled parameter never held).
        (the Jacobian, the held columns' indices in ``names``, the words)."""
        J, held, least = agreed_jacobian(Js, r0, u0)
        sampled = self.sampled(c)
        held = [j for j in held if sampled is None or names[j] not in sampled.free]
        if len(Js) < 2:
            return J, held, ""
        return J, held, (f"; its Jacobian on {self.diagnoser.checked_on} (the packings' columns' cosines "
                         + ", ".join(f"{n} {x:+.2f}" for n, x in zip(names, least)) + ")"
                         + (f": {', '.join(names[j] for j in held)} held (its packings step it opposite ways)"
                            if held else ""))

    def tries(self, c: Candidate, proj, names: list, start: tuple, anchor: tuple, Jc: np.ndarray, steps: int,
              fallback: bool = True, held=()) -> tuple[tuple[dict, np.ndarray], str]:
        """Up to ``steps`` bounded Gauss-Newton tries from ``anchor`` = (point, residual, whether
        it ran), each run on the check's packings: one that helps (no worse than its anchor, run
        or predicted by the scales) is the next one's anchor, its Jacobian carried there; one that
        does not halves the trust region; the last try runs the scaled anchor itself if it never
        ran (so does a try whose step from it is nil, and later tries step from its runs), or
        (``fallback``, from a run start where no step helped) the single's best screen level at
        its scales.  The parameters ``held`` (indices in ``names``) are not stepped.  The best
        (point, residual) run, ``start`` included, and the words."""
        d, words, ran = self.diagnoser, "", []
        point = start[0]
        (a_point, r_anchor, run_anchor), best, trust = anchor, start, TRUST
        for k in range(steps):
            last = k == steps - 1 and k > 0
            level = (self.fallback(c, point, _rms(best[1]))
                     if fallback and last and run_anchor and best[0] is point else None)
            if not run_anchor and last:
                new = a_point                  # the last try: the scaled point itself
            elif level is not None:
                new = level                    # nothing helped: the best screen level, scaled
                words += "; no step helped, so the last try ran its best screen level at its scales"
            else:
                u = coordinates(proj, a_point, names)
                du = bounded_step(r_anchor, Jc, u, trust, held=held)
                if np.max(np.abs(du), initial=0.0) < NIL:
                    if run_anchor:
                        break
                    new = a_point              # no step from the scaled point: run it
                else:
                    new = point_at(proj, a_point, names, u + du)
            r_new = relative_residuals(d.measurements, self._ranked(proj, new, f"check {c.effect}: step")[0])
            ran.append(f"{100 * _rms(r_new):.1f} %")
            d.log(f"check {c.effect}: try {k + 1} ran {ran[-1]} ({_fmt(new)})")
            if _rms(r_new) < _rms(best[1]):
                best = (new, r_new)
            if _rms(r_new) <= _rms(r_anchor) and new is not a_point:
                # a try that helped (as good as its start, run or predicted by the scales): the
                # next one starts from it, the Jacobian carried there (the 500-sphere range twin's
                # check went 29.8 -> 11.4 % in one try, its truth 5.8 %)
                Jc = rescaled_jacobian(Jc, names, r_anchor, a_point, r_new, new)
                a_point, r_anchor, run_anchor = new, r_new, True
                continue
            if new is a_point:
                # the scaled point itself ran: a later try steps from its runs (until session 15
                # the check stopped here, or ran it again: unbonded contacts on the 500-sphere
                # grain-shape twin ran one point for both its tries)
                Jc = rescaled_jacobian(Jc, names, r_anchor, a_point, r_new, new)
                r_anchor, run_anchor = r_new, True
                continue
            trust /= 2
        return best, words + (f"; its tries ran {', '.join(ran)}" if ran else "")

    def check_words(self, steps: int) -> str:
        return "nothing (re-fitted on its own Jacobian before the screen)"

    def check_points(self, checked: int, steps: int, pairs: bool, base_parameters: int = 0,
                     effect_parameters: int = 1) -> int:
        """Per checked single its start, its tries and its Jacobian's base columns on each of the
        check's packings, and its own part (``effect_points``); the pair likewise with both
        effects' parameters."""
        single = len(self.check_seeds()) * (1 + steps + base_parameters) + effect_parameters
        return checked * single + int(pairs) * (single + effect_parameters)
