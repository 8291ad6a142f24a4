"""The scaled screen (``confirm_by="scaled"``): the screen projects after the closed-form
scales, as the scaled confirmation re-fits.

Each level's runs are interpolated (in log space; a pair's two changes added) and rescaled by
the closed-form bond-strength and contact-modulus scales (``scaled_refit.scaled_projection``)
instead of the linear re-tune.  The base's free dimensionless factors (friction, sigma_s /
sigma_t, kn/ks when nu is measured; all but those in ``hold_factors``) get one-sided finite
differences at the base (one point each, a tenth of the range towards its centre), and every
projection - the base alone, each single, each pair - fits a bounded linear change of them
(trust region, ranges) with the two scales: it says what the candidate gives with the base
re-tuned in its factors and scales, and its checked point carries those factors.  A pair to
be checked is first run together along the diagonal of its single screens.  The check runs
the closed-form scales (the first two steps of the scaled re-fit) instead of the linear
screen's Jacobian and Gauss-Newton step.
"""
from __future__ import annotations

import numpy as np

from yadecal.diagnosis.effects import apply_effects, get
from yadecal.diagnosis.gauss_newton import TRUST
from yadecal.diagnosis.results import Candidate, penalised
from yadecal.diagnosis.scaled_refit import (STEP as FACTOR_STEP, FactorResponse, Factors, LevelResponse,
                                            ScaledRefit, factor_words, not_physical, relative_residuals,
                                            scale_bounds, scaled_projection, unchanged, with_free_stiffness_ratio)
from yadecal.diagnosis.scaled_refit import fmt as _fmt, rms as _rms
from yadecal.diagnosis.screen import LEVELS, Screen, levels_ran, start_from_singles
from yadecal.lab.parameters import MATERIAL


class ScaledScreen(Screen):
    """The runs of each level kept and rescaled in closed form; the base's factors re-tuned."""

    pair_words = " in log space, then the scales in closed form"

    def __init__(self, diagnoser, hold_factors: tuple = ()):
        # the base's dimensionless factors free (kn/ks too when a Poisson's ratio is measured)
        # but those in ``hold_factors`` (e.g. "friction_angle", "bond_strength_ratio")
        super().__init__(diagnoser, with_free_stiffness_ratio(diagnoser.project, diagnoser.measurements))
        self.factors = Factors(self.project, tuple(hold_factors))

    # -- the screen ---------------------------------------------------------------------------
    def prepare(self, base_point: dict):
        """The scaled screen's base on one packing and one-sided finite differences of its free
        dimensionless factors (one point per factor, ``scaled_refit.STEP`` of its range towards
        the inside): the slopes every projection uses to re-tune the base's factors along with
        its scales.  A factor whose run is not physical is held.  Then the base re-tuned alone,
        projected the same way (``base_projection``): what every candidate is ranked against."""
        d = self.diagnoser
        s = d._state
        base = self.with_factor_defaults(base_point)
        s["screen_base"] = base
        s["screen_base_runs"] = d._runs(d.project, [base_point], "screen: the base on one packing")[0]
        f = self.factors
        u0 = f.coords(base)
        signs = f.centre_signs(u0)
        pts = []
        for j, sign in enumerate(signs):
            du = np.zeros(len(u0))
            du[j] = sign * FACTOR_STEP
            pts.append(f.point(base, u0 + du, base["bond_tensile_strength"], base["contact_modulus"]))
        runs = d._runs(self.project, pts, "screen: the base's factors") if pts else []
        r0 = relative_residuals(d.measurements, s["screen_base_runs"])
        why = []
        for q in runs:                 # a run that is not physical, or that moved nothing measured: held
            r = relative_residuals(d.measurements, q)
            bad = not_physical(d.measurements, r)
            why.append(f"held, not physical ({bad})" if bad else
                       "held, no measured quantity changed" if unchanged(r, r0) else None)
        held = [w is not None for w in why]
        s["factor_response"] = FactorResponse(f.names, [sg * FACTOR_STEP for sg in signs], s["screen_base_runs"],
                                              runs, held)
        s["factor_bounds"] = f.trust_bounds(u0, TRUST, held)
        s["factor_notes"] = {n: w for n, w in zip(f.names, why) if w}
        if f.names:
            d.log("screened the base's factors (one run each, a tenth of the range towards its centre): "
                  + ", ".join(f"{n} {'at ' + factor_words({n: f.values(q_pt)[n]})} {w or 'free'}"
                              for n, w, q_pt in zip(f.names, why, pts)))
        best = self.project_scaled(base_point, [], [])
        s["base_projection"] = best
        d.log(f"the base re-tuned alone, projected: rms error {100 * best['error']:.1f} % "
              f"({factor_words(best['factors']) or 'no factor free'})")

    def run_levels(self, project, points, desc):
        """The runs themselves: the projection rescales them."""
        d = self.diagnoser
        level_runs = d._runs(project, points, desc)
        return [relative_residuals(d.measurements, runs) for runs in level_runs], level_runs

    def response(self, levels, shift, runs, ran):
        base_runs = self.diagnoser._state["screen_base_runs"]
        return {**super().response(levels, shift, runs, ran),
                "runs": LevelResponse(levels, [base_runs] + [q for q, k in zip(runs, ran) if k])}

    def projection(self, base_point, r_base, J, responses, effects):
        """Log-ratios added, then the closed-form scales and factors (``project_scaled``)."""
        return self.project_scaled(base_point, [r["runs"] for r in responses], effects)

    def projection_words(self, best: dict) -> str:
        return (f" (bond strengths x{best['strength_factor']:.3g}, contact modulus "
                f"x{best['modulus_factor']:.3g} in closed form; the base's factors "
                f"{factor_words(best['factors']) or 'none free'})")

    def with_factor_defaults(self, point: dict) -> dict:
        """``point`` with every free factor of the screen given (kn/ks freed: its fixed value)."""
        out = {k: float(v) for k, v in point.items()}
        for n in self.project.free:
            if n not in out:
                out[n] = float(self.diagnoser.project.fixed.get(n, MATERIAL[n].default))
        return out

    def project_scaled(self, base_point: dict, responses: list, effects: list, together=None) -> dict:
        """The scaled screen's projection: the effects' screened runs at each theta (pairs:
        changes added in log space, and their interaction when run ``together``), then the
        bond-strength and contact-modulus scales and a bounded linear change of the base's
        dimensionless factors (scaled_refit.scaled_projection), instead of a linear re-tune
        around a base whose strengths may be many times too low.  Adds the screened point (with
        those factors) and the factors in field units (``factors``)."""
        d = self.diagnoser
        s = d._state
        best = scaled_projection(d.measurements, responses, scale_bounds(d.project, base_point),
                                 together=together, factors=s.get("factor_response"),
                                 factor_bounds=s.get("factor_bounds"))
        base = self.with_factor_defaults(base_point)
        point = {**base, **{k: v for e, t in zip(effects, best["theta"]) for k, v in e.value_at(t).items()}}
        f = self.factors
        u = f.coords(base) + np.asarray(best["du"] or np.zeros(len(f.names)))
        best["point"] = f.point(point, u, base["bond_tensile_strength"] * best["strength_factor"],
                                base["contact_modulus"] * best["modulus_factor"])
        best["factors"] = f.values(best["point"])
        return best

    def ready_pair(self, pair: Candidate, singles: list[Candidate]):
        """The scaled screen of a pair with its own runs: the two effects run together along the
        diagonal of their single screens (at level t each effect is t of the way from 'off' to
        the top level its own screen ran), three levels.  Two effects need not multiply: on the
        granite, range 1.3 with clumps 1.23 projected 29 % from the added singles and ran
        150 %.  The pair is projected again over both levels with the singles' changes added
        and the interaction these runs measure (scaled_refit.interaction), after the
        closed-form scales."""
        d, c = self.diagnoser, pair
        base_point, base_runs = d._state["screen_base"], d._state["screen_base_runs"]
        by = {x.effects[0]: x for x in singles if x.response is not None}
        if not all(e in by for e in c.effects):
            return
        effects, tops = [get(e) for e in c.effects], [by[e].response["levels"][-1] for e in c.effects]

        def at(t):
            return {**base_point, **{k: v for e, top in zip(effects, tops) for k, v in e.value_at(t * top).items()}}
        runs = d._runs(apply_effects(d.project, c.effects), [at(t) for t in LEVELS],
                       f"screen: the pair {c.effect} together")
        rs = [relative_residuals(d.measurements, q) for q in runs]
        levels, ran = levels_ran(d.measurements, rs, np.isfinite(relative_residuals(d.measurements, base_runs)))
        if len(levels) == 1:
            c.evidence.append(f"its runs together at {_fmt(at(LEVELS[0]))} failed: the added projection stands")
            return
        together = LevelResponse(levels, [base_runs] + [q for q, k in zip(runs, ran) if k])
        best = self.project_scaled(base_point, [by[e].response["runs"] for e in c.effects], effects, together)
        c.response = {"levels": levels, "together": together}
        c.screened_error = best["error"]
        c.screened_point, c.projected_point = best["point"], dict(best["point"])
        c.projected_factors = best["factors"]
        c.thetas = list(best["theta"])
        c.score = penalised(best["error"], len(d.project.free) + len(c.parameters), len(d.measurements))
        c.evidence.append(f"run together along the diagonal of its single screens (up to "
                          f"{_fmt({k: v for e, top in zip(effects, tops) for k, v in e.value_at(top).items()})}, "
                          f"{len(levels) - 1} level(s) ran): projected with their interaction, rms error "
                          f"{100 * best['error']:.1f} % "
                          f"({_fmt(c.screened_point)}; the base's factors {factor_words(best['factors'])})")
        d.log(f"pair {c.effect} screened together: projected rms error {100 * best['error']:.1f} % "
              f"({_fmt(c.screened_point)})")

    # -- the check ----------------------------------------------------------------------------
    def checked_singles_of(self, pair: Candidate) -> tuple[Candidate, Candidate] | None:
        """The pair's two singles, both checked, the better first; None if one is not."""
        by = {c.effects[0]: c for c in self.diagnoser._state["cands"]
              if len(c.effects) == 1 and c.checked_error is not None}
        if not all(e in by for e in pair.effects):
            return None
        return tuple(sorted((by[e] for e in pair.effects), key=lambda c: c.checked_error))

    def check(self, c: Candidate | None, base_point: dict, r_base: np.ndarray, J=None,
              steps=None) -> tuple[dict, np.ndarray]:
        """The check of the scaled screen: run the screened optimum of ``c`` (None: the base) on
        the screen packing, then the closed-form scales from its own runs, run if they promise
        a better fit - the first two steps of the scaled re-fit (ScaledRefit with no
        Gauss-Newton iteration), so that the confirmation starts where the check ended, from the
        store.  A start that is not physical (scaled_refit.not_physical) gets no scales and an
        infinite checked error; a pair's is checked again from its two singles' checked points
        (on the granite the pair's point read nu 2.28).  Returns the better point and its
        residual, like the linear check (``J`` and ``steps`` are not used)."""
        d = self.diagnoser
        proj = apply_effects(self.project, c.effects if c is not None else ())
        label = c.effect if c is not None else "the base"
        projected = d._state.get("base_projection")
        start = self.with_factor_defaults(c.screened_point if c is not None else
                                          (projected["point"] if projected else base_point))

        def checked(start):
            refit = ScaledRefit(proj, d.measurements,
                                lambda pts, desc: d._runs(proj, pts, f"check {label}: {desc}"),
                                log=lambda line: d.log(f"check {label}: {line}"), iterations=0)
            start = self.with_factor_defaults(start)
            result = refit.run({k: start[k] for k in proj.free})
            moved = result.error < result.start_error
            return result, ({**start, **result.point} if moved else start)
        result, point = checked(start)
        if c is not None:
            where = "at the scaled screen's optimum"
            singles = self.checked_singles_of(c) if len(c.effects) == 2 else None
            if not result.start_physical and singles:
                # its own point is not physical: start again where its two singles were checked
                c.evidence.append(f"its run at the scaled screen's optimum is not physical "
                                  f"({result.start_not_physical}): checked from the "
                                  f"two singles' checked points instead")
                start_from_singles(c, *singles, d.project.free)
                start = dict(c.screened_point)
                result, point = checked(start)
                where = "at the two singles' checked points"
            shown = f"{100 * result.start_error:.1f} %" + ("" if result.start_physical else " (not physical)")
            c.checked_error, c.screened_point = result.error, point
            c.evidence.append(f"checked on one packing: rms error {shown} {where} "
                              f"(projected {100 * c.screened_error:.1f} %), "
                              f"{100 * result.error:.1f} % with the scales in closed form from its runs ({_fmt(point)})")
            return point, result.residual
        # the base started from its own projection (factors and scales): kept if it beats the re-fit
        return (point, result.residual) if result.error < _rms(r_base) else (base_point, r_base)

    def check_words(self, steps: int) -> str:
        return "its projection (the factors, then the closed-form scales from its runs)"

    def check_points(self, checked: int, steps: int, pairs: bool, base_parameters: int = 0,
                     effect_parameters: int = 1) -> int:
        """The base's projected point and scales, per checked single its optimum and scales, and
        the pair screened together first (three levels), then its optimum and scales."""
        return 2 + checked * 2 + int(pairs) * (len(LEVELS) + 2)

    def factor_points(self) -> int:
        """The finite differences of the base's factors: one point per factor."""
        return len(self.factors.names)
