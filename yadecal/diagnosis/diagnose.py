"""Which physical effect is missing?  Screen every candidate cheaply, confirm the best by
recalibrating with it, rank with a penalty for the extra parameters, explain in words.

1. Baseline: the calibrated base model over the validation seeds -> residuals (compare.py).
2. Screen (a few DEM runs per effect, one packing seed, common to all): the effect's
   parameter at the middle and top of its range gives each quantity's response to the
   effect; finite differences of the base parameters (+10 %) give their Jacobian.  The
   linearised residual r0 + J_base db + g(theta) is minimised over db and theta in its range:
   the screened error is how far the misfit could fall with the effect added and the base
   re-tuned.
3. Confirm the top candidates with real DEM runs over the validation seeds -> confirmed error.
   ``confirm_by="recalibration"`` (default) recalibrates with the effect switched on (the
   real loop); ``confirm_by="screened_optimum"`` runs the model once, on every validation
   seed, at the screen's own optimum (effect value and re-tuned base): a few runs instead of
   a design, which shows whether the error falls at the screen's linear guess, not how far a
   full recalibration would take it.
4. Rank by BIC with known measurement uncertainty: chi2 + k ln n (k free parameters, n
   measured quantities).  An effect is judged missing only if it beats the base model after
   that penalty; if the base already fits within the uncertainty, nothing is missing.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.optimize import lsq_linear

from yadecal.calibration.calibrate import BudgetExhausted, Calibrator
from yadecal.diagnosis.compare import Comparison, compare
from yadecal.diagnosis.effects import EFFECTS, get
from yadecal.lab.laboratory import Laboratory
from yadecal.calibration.measurements import Measurements
from yadecal.calibration.project import Project


@dataclass
class Candidate:
    effect: str
    parameters: list
    screened_error: float | None = None
    screened_chi2: float | None = None
    confirmed_error: float | None = None
    confirmed_chi2: float | None = None
    score: float | None = None
    evidence: str = ""
    applicable: bool = True
    calibration: object = None          # the confirming Calibration
    comparison: Comparison | None = None
    screened_point: dict | None = None  # the screen's optimum: base factors re-tuned + effect value

    def to_json(self) -> dict:
        return {"effect": self.effect, "screened_error": self.screened_error,
                "confirmed_error": self.confirmed_error, "parameters": self.parameters,
                "evidence": self.evidence, "score": self.score, "applicable": self.applicable,
                "screened_point": self.screened_point,
                "confirmed_parameters": (self.calibration.parameters if self.calibration is not None
                                         else self.screened_point if self.confirmed_error is not None else None)}


@dataclass
class Diagnosis:
    baseline_error: float
    baseline_chi2: float
    baseline_score: float
    missing_effect: str | None
    ranking: list
    dem_runs: int
    explanation: list = field(default_factory=list)
    baseline: Comparison | None = None

    def to_json(self) -> dict:
        return {"baseline_error": self.baseline_error, "baseline_chi2": self.baseline_chi2,
                "baseline_score": self.baseline_score, "missing_effect": self.missing_effect,
                "ranking": [c.to_json() for c in self.ranking], "dem_runs": self.dem_runs,
                "explanation": self.explanation,
                "baseline_findings": self.baseline.findings if self.baseline else []}


CONFIRM_BY = ("recalibration", "screened_optimum")


def bic(chi2: float, k: int, n: int) -> float:
    return chi2 + k * math.log(max(n, 2))


class Diagnoser:
    def __init__(self, lab: Laboratory, measurements: Measurements, project: Project, factors: dict,
                 effects=None, budget: int = 400, confirm: int = 2, confirm_by: str = "recalibration",
                 progress: bool = True, log=print):
        if confirm_by not in CONFIRM_BY:
            raise ValueError(f"confirm_by = {confirm_by!r}; choose one of {', '.join(CONFIRM_BY)}")
        self.lab, self.measurements, self.project, self.factors = lab, measurements, project, dict(factors)
        self.effects = list(effects or EFFECTS)
        self.confirm_by = confirm_by
        self.budget, self.confirm, self.progress, self.log = budget, confirm, progress, log
        self.dem_runs = 0

    def _calibrator(self, project: Project) -> Calibrator:
        return Calibrator(self.lab, project, self.measurements, progress=self.progress, log=lambda s: None)

    def _evaluate(self, project: Project, points, desc):
        cal = self._calibrator(project)
        out, _ = cal.evaluate(points, desc, self.budget - self.dem_runs)
        self.dem_runs += cal.dem_runs
        return out

    def model_comparison(self, project: Project, factors: dict, desc: str) -> Comparison:
        cal = self._calibrator(project)
        mean, std, _ = cal.seed_statistics(factors, desc, self.budget - self.dem_runs)
        self.dem_runs += cal.dem_runs
        return compare(self.measurements, mean, std)

    # -- the screen ---------------------------------------------------------------------
    def applicable(self, name: str) -> tuple[bool, str]:
        e = get(name)
        if e.needs_joint_dip and not any(m.joint_dip is not None for m in self.measurements):
            return False, "no joint orientation (joint_dip_deg) in the measurements"
        if e.model and e.model != self.project.model and name != "joint_set":
            return False, f"needs the {e.model} model"
        if set(e.free) & set(self.project.free):
            return False, "its parameter is already calibrated"
        return True, ""

    def screen(self, base: Comparison) -> list[Candidate]:
        keys = [r["key"] for r in base.rows]
        meas = np.array([m.value for m in self.measurements])
        seed = self.project.specimen.seed
        # base point and base-parameter steps (+10 %) on one packing
        steps = {n: 0.1 * abs(v) if v else 0.1 for n, v in self.factors.items()}
        points = [(self.factors, seed)] + [({**self.factors, n: v + steps[n]}, seed) for n, v in self.factors.items()]
        cands, effect_points = [], {}
        for name in self.effects:
            ok, why = self.applicable(name)
            e = get(name)
            c = Candidate(name, list(e.free), applicable=ok, evidence="" if ok else f"not applicable: {why}")
            cands.append(c)
            if not ok:
                continue
            (pname, (lo, hi)), = e.free.items()
            proj = e.apply(self.project)
            lv = [lo + 0.5 * (hi - lo), hi]
            effect_points[name] = (proj, [({**self.factors, pname: v}, seed) for v in lv], lv)
        base_resp = self._evaluate(self.project, points, "screen: base and its Jacobian")
        r0 = np.array([base_resp[0][k] for k in keys])
        J = np.column_stack([(np.array([resp[k] for k in keys]) - r0) / steps[n]
                             for resp, n in zip(base_resp[1:], self.factors)]) / meas[:, None]
        J = np.nan_to_num(J, nan=0.0)         # a failed step run: that parameter is not re-tuned there
        rel0 = (r0 - meas) / np.abs(meas)
        scale = np.array([max(abs(v), 1e-30) for v in self.factors.values()])
        base_proj = self._project(rel0, J, scale, None)
        self.base_screened = base_proj
        for c in cands:
            if c.effect not in effect_points:
                continue
            proj, pts, levels = effect_points[c.effect]
            resp = self._evaluate(proj, pts, f"screen: {c.effect}")
            g = [(np.array([r[k] for k in keys]) - r0) / np.abs(meas) for r in resp]
            # a level whose runs failed (e.g. a specimen that fell apart) is not used: the
            # effect is then screened only up to the last level that ran
            ran = [bool(np.all(np.isfinite(gi[np.isfinite(rel0)]))) for gi in g]
            usable = g if all(ran) else g[:1] if ran[0] else []
            failed = [v for v, r in zip(levels, ran) if not r]
            if not usable:
                c.evidence = (f"not screened: the screen runs with {', '.join(c.parameters)} = "
                              f"{levels[0]:.3g} failed")
                continue
            best = self._project(rel0, J, scale, usable)
            (pname, (lo, hi)), = get(c.effect).free.items()
            c.screened_point = {**{n: v * (1 + dx) for (n, v), dx in zip(self.factors.items(), best["db"])},
                                pname: lo + best["theta"] * (hi - lo)}
            c.screened_error = best["error"]
            c.screened_chi2 = float(np.nansum((best["residual"] / self._u(base)) ** 2))
            top = levels[len(usable) - 1]
            shown = usable[-1]
            moved = sorted([(k, v) for k, v in zip(keys, shown) if np.isfinite(v)], key=lambda t: -abs(t[1]))[:3]
            c.evidence = (f"screen: {', '.join(c.parameters)} = {top:.3g} moves "
                          + ", ".join(f"{k} {100 * v:+.1f} %" for k, v in moved)
                          + f"; with the base re-tuned the projected rms error is {100 * best['error']:.1f} % "
                            f"(base re-tuned alone: {100 * base_proj['error']:.1f} %, as calibrated "
                            f"{100 * base.error:.1f} %)")
            if failed:
                c.evidence += (f"; the runs at {', '.join(f'{v:.3g}' for v in failed)} failed, so the "
                               f"effect was screened only up to {top:.3g}")
        return cands

    def _u(self, base: Comparison) -> np.ndarray:
        """Uncertainty per quantity in relative terms (as in the normalised residual)."""
        out = []
        for r in base.rows:
            u = math.sqrt((r["measured_std"] or 0) ** 2 + (r["simulated_std"] or 0) ** 2)
            out.append(max(u / abs(r["measured"]), 0.02))
        return np.array(out)

    @staticmethod
    def _project(rel0, J, scale, g) -> dict:
        """min over db (relative change of each base value, bounded to +-50 %) and theta in [0, 1] of
        |rel0 + J db + g(theta)|.  ``g`` holds the effect's shift at theta = 0.5 and 1 (then
        g is the quadratic through 0, g(0.5), g(1)), or at 0.5 only (then g is linear and theta
        stops at 0.5), or is None (the base re-tuned alone).  Quantities the base could not
        simulate (NaN) are left out."""
        ok = np.isfinite(rel0)
        rel0, J = rel0[ok], J[ok]
        if g is None:
            thetas, shift_at = [0.0], (lambda th: 0.0)
        elif len(g) == 1:
            g1 = g[0][ok]
            thetas, shift_at = np.linspace(0, 0.5, 11), (lambda th: 2 * th * g1)
        else:
            g1, g2 = g[0][ok], g[1][ok]                 # values at theta = 0.5 and 1
            b = 4 * g1 - g2
            a = g2 - b
            thetas, shift_at = np.linspace(0, 1, 21), (lambda th: a * th ** 2 + b * th)
        best = None
        for th in thetas:
            shift = shift_at(th)
            target = -(rel0 + shift)
            sol = lsq_linear(J * scale, target, bounds=(-0.5, 0.5)) if J.size else None
            db = sol.x if sol is not None else np.zeros(J.shape[1])
            res = rel0 + shift + J * scale @ db
            err = float(np.sqrt(np.mean(res ** 2)))
            if best is None or err < best["error"]:
                full = np.full(ok.shape, np.nan)
                full[ok] = res
                best = {"error": err, "theta": float(th), "residual": full, "db": db}
        return best

    # -- confirmation and ranking ---------------------------------------------------------
    def confirm_candidate(self, c: Candidate, base_project: Project):
        proj = replace(get(c.effect).apply(base_project), budget=max(0, self.budget - self.dem_runs))
        cal = self._calibrator(proj)
        cal.log = self.log
        try:
            result = cal.run()
        except (BudgetExhausted, RuntimeError) as exc:
            c.evidence += f"; not confirmed: {exc}"
            self.dem_runs += cal.dem_runs
            return
        self.dem_runs += cal.dem_runs
        comp = compare(self.measurements, {r["key"]: _si(r["simulated"], m) for r, m in zip(result.comparison, self.measurements)},
                       {r["key"]: _si(r["simulated_std"], m) for r, m in zip(result.comparison, self.measurements)})
        c.calibration, c.comparison = result, comp
        c.confirmed_error, c.confirmed_chi2 = result.error, comp.chi2
        c.evidence += (f"; confirmed by recalibration with the effect: rms error {100 * result.error:.1f} % "
                       f"(χ² {comp.chi2:.1f})")

    def confirm_at_optimum(self, c: Candidate):
        """Validation runs (every validation seed) at the screen's optimum, with the effect on."""
        proj = get(c.effect).apply(self.project)
        try:
            comp = self.model_comparison(proj, c.screened_point, f"confirm {c.effect} at the screened optimum")
        except (BudgetExhausted, RuntimeError) as exc:
            c.evidence += f"; not confirmed: {exc}"
            return
        c.comparison, c.confirmed_error, c.confirmed_chi2 = comp, comp.error, comp.chi2
        point = ", ".join(f"{k} {v:.3g}" for k, v in c.screened_point.items())
        c.evidence += (f"; confirmed by validation runs at the screened optimum ({point}): rms error "
                       f"{100 * comp.error:.1f} % (χ² {comp.chi2:.1f})")

    def run(self, base: Comparison | None = None) -> Diagnosis:
        n = len(self.measurements)
        k_base = len(self.project.free)
        base = base or self.model_comparison(self.project, self.factors, "baseline")
        base_score = bic(base.chi2, k_base, n)
        self.log(f"baseline: rms error {100 * base.error:.1f} %, χ² {base.chi2:.1f}, "
                 f"{len(base.failing)} of {n} quantities fail; " + "; ".join(base.findings))
        fits = not base.failing
        if fits:        # nothing to explain: no screen, no candidate, no DEM run spent
            cands = [Candidate(name, list(get(name).free), evidence="not screened: the base model fits")
                     for name in self.effects]
        else:
            cands = self.screen(base)
        screened = sorted([c for c in cands if c.screened_error is not None], key=lambda c: c.screened_error)
        if not fits:
            for c in screened[: self.confirm]:
                if c.screened_error < 0.9 * base.error:
                    self.log(f"confirming {c.effect} (screened error {100 * c.screened_error:.1f} %) "
                             f"by {self.confirm_by.replace('_', ' ')}")
                    if self.confirm_by == "recalibration":
                        self.confirm_candidate(c, self.project)
                    else:
                        self.confirm_at_optimum(c)
        for c in cands:
            if c.confirmed_chi2 is not None:
                c.score = bic(c.confirmed_chi2, k_base + len(c.parameters), n)
            elif c.screened_chi2 is not None:
                c.score = bic(c.screened_chi2, k_base + len(c.parameters), n)
        ranking = sorted(cands, key=lambda c: (c.score is None, c.confirmed_error is None,
                                               c.score if c.score is not None else 0.0))
        confirmed = [c for c in ranking if c.confirmed_error is not None]
        missing, words = None, []
        if fits:
            words.append("the base model already matches every measurement within its uncertainty "
                         "(|z| ≤ 2): no effect is needed")
        elif confirmed and confirmed[0].score < base_score and confirmed[0].confirmed_error < base.error:
            best = confirmed[0]
            missing = best.effect
            words.append(f"{best.effect} is judged missing: with it the validated rms error falls from "
                         f"{100 * base.error:.1f} % to {100 * best.confirmed_error:.1f} %, and its BIC "
                         f"{best.score:.1f} beats the base model's {base_score:.1f} after the penalty of "
                         f"{len(best.parameters) * math.log(max(n, 2)):.1f} for "
                         f"{len(best.parameters)} extra parameter(s)")
        elif not confirmed and screened:
            best = min(screened, key=lambda c: c.score)
            words.append(f"nothing is judged missing because no candidate was confirmed by DEM runs "
                         f"(screen only); the screen's best is {best.effect} (projected rms error "
                         f"{100 * best.screened_error:.1f} % against {100 * base.error:.1f} %): confirm it with "
                         f"`yadecal calibrate --with {best.effect}` or `yadecal diagnose --confirm 1`")
        else:
            words.append("no candidate beats the base model after the penalty for its extra parameters")
        for c in ranking:
            words.append(f"{c.effect}: {c.evidence}")
        return Diagnosis(base.error, base.chi2, base_score, missing, ranking, self.dem_runs, words, base)


def _si(display_value, m):
    if display_value is None:
        return None
    return display_value * (m.value / m.to_display(m.value)) if m.value else display_value
