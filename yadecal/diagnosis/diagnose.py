"""Which physical effect is missing?  Re-fit the base, screen every candidate around the
re-fitted base, re-fit and confirm the best, judge with one measure of fit, explain in words.

One measure of fit, everywhere: the rms relative error e over the n measured quantities
(what the tables print).  Its penalised form, used to rank and to judge, is the Gaussian BIC
with unknown common variance, ``n ln(e^2) + k ln n`` (k free parameters): an effect with m
extra parameters earns its place only if its error falls below ``e_ref n^(-m / 2n)``
(``required_error``), and every sentence that says so quotes those two errors.

1. Baseline: the given base model over the validation seeds -> residuals (compare.py).  If
   every |z| <= 2 the verdict is ``base_fits`` and no run is spent.
2. Re-fit the base: finite differences of the base parameters (10 % of each range, one
   packing) give the Jacobian; a bounded Gauss-Newton step (a trust region in the range-
   normalised box) is run and kept if it lowers the error.  The candidates are screened
   around this re-fitted base, not around a base that may sit far from its own optimum.
3. Screen (one packing): each effect at three levels (1/3, 2/3 and all of the way from 'off'
   to the top of its range; every parameter of a multi-parameter effect together).  Each
   quantity's response is a monotone cubic (PCHIP) through off and the levels that ran; the
   residual ``r(b) + J db + g(theta)`` is minimised over theta and the base change db -> the
   projected error.  Pairs of effects are projected from their single screens (responses
   added, no new run).  With ``confirm_by="scaled"`` the screen is scaled: each level's runs
   are interpolated (in log space; a pair's two changes added) and rescaled by the closed-form
   bond-strength and contact-modulus scales (``scaled_refit.scaled_projection``) instead of
   the linear re-tune, and the check runs the closed-form scales instead of Broyden steps.
   The base's free dimensionless factors (friction, sigma_s / sigma_t, kn/ks when nu is
   measured) get one-sided finite differences at the base (one point each, a tenth of the
   range towards its centre), and every projection - the base alone, each single, each pair -
   fits a bounded linear change of them (trust region, ranges) with the two scales: it says
   what the candidate gives with the base re-tuned in its factors and scales, and its checked
   point carries those factors.
3b. Check, then rank: the projection only orders what to run (from a base far from its
   optimum it is 8-40x too optimistic).  The best ``CHECKED`` singles, the pair of the two
   best checked singles and the base are run at their screened optimum (one packing) and
   moved by ``CHECK_STEPS`` quasi-Newton steps (Broyden-corrected base Jacobian, the
   screen's curves for the effects; one point per step).  Candidates are ranked by the
   penalised score of this checked error, and a checked pair that outranks every checked
   single is confirmed first.  The budget plan (``plan``) is said before the
   first run and shrinks confirmations, then steps, then checked candidates to fit.
4. Re-fit and confirm the best candidates (``confirm_by``):
   - ``refit`` (default): a Gauss-Newton step on every parameter (base and effect) from the
     screen's optimum, with a fresh Jacobian there, then the validation seeds at the better
     point -- a cheap recalibration per candidate;
   - ``screened_optimum``: the validation seeds at the screen's optimum only;
   - ``recalibration``: a full calibration (design, surfaces, validation) with the effect;
   - ``scaled``: the runs-per-answer re-fit (``scaled_refit.py``): the bond-strength and
     contact-modulus scales in closed form, Gauss-Newton steps on the dimensionless factors
     only (shear/tensile bond strength, friction, the effect's parameters, and kn/ks, freed
     when a Poisson's ratio is measured), from the screen's optimum or from a start point
     given for the candidate (``confirm_from``); the base gets the same re-fit, once.
   The re-fitted base is confirmed on the validation seeds too, and so is the control of
   every confirmed candidate (its base parameters with the effect switched off): every
   candidate is judged against the best base version, fitted as hard as it was.  The best pair is confirmed when no
   single effect leaves every quantity within its uncertainty; the penalised score then
   chooses between the single effect and the pair.
5. Verdict, one of three:
   - ``base_fits``: every measurement within its uncertainty, as given or once re-tuned (and
     no candidate explains more);
   - ``effect_missing``: a confirmed candidate (one effect or a pair) earns its penalty and
     explains the misfit (halves the error, ``EXPLAINS``, or leaves every |z| <= 2); of several,
     one that leaves every |z| <= 2 is named before one that leaves quantities failing, and the
     penalised score chooses among those alike;
   - ``unexplained``: the base does not fit and nothing in the catalogue explains it; the
     best partial candidates are listed.
   ``undecided`` only when the budget (or ``confirm=0``) stopped the diagnosis before any
   confirmation; the diagnosis is then marked incomplete, never a traceback.
   An interrupt (Ctrl-C, SIGTERM) stops it the same way: the Diagnosis is marked incomplete
   and ``interrupted``, ``left_undone`` names the plan's phases not finished, and every
   finished run is in the run store (the same command resumes from it).
"""
from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.interpolate import PchipInterpolator
from scipy.optimize import lsq_linear

from yadecal.calibration.calibrate import BudgetExhausted, Calibrator
from yadecal.calibration.measurements import Measurements
from yadecal.calibration.project import Project
from yadecal.diagnosis import CONFIRM_BY
from yadecal.diagnosis.compare import Comparison, compare
from yadecal.diagnosis.effects import EFFECTS, get
from yadecal.diagnosis.scaled_refit import (POISSON_MAX, STEP as FACTOR_STEP, FactorResponse, Factors,
                                            LevelResponse, ScaledRefit, factor_words, not_physical,
                                            relative_residuals, scale_bounds, scaled_projection, unchanged,
                                            with_free_stiffness_ratio)
from yadecal.diagnosis.scaled_refit import fmt as _fmt, rms as _rms
from yadecal.lab.laboratory import Laboratory
from yadecal.lab.parameters import MATERIAL
from yadecal.lab.specimen import bond_coordination_number, disc_resolution

VERDICTS = ("base_fits", "effect_missing", "unexplained", "undecided")
EXPLAINS = 0.5          # an explanation at least halves the error (or fits every quantity)
LEVELS = (1 / 3, 2 / 3, 1.0)
STEP = 0.1              # finite-difference step, fraction of each parameter's range
TRUST = 0.35            # largest Gauss-Newton step, fraction of each range
CHECKED = 3             # single candidates whose screened optimum is run and re-fitted before ranking
CHECK_STEPS = 2         # Broyden trust-region steps per checked candidate (one point = every test once)
ON = 0.05               # an effect is on when a parameter is this fraction of its range away from 'off' 


def penalised(error: float, k: int, n: int) -> float:
    """The one score: n ln(e^2) + k ln n (BIC with unknown common variance)."""
    return n * math.log(max(error, 1e-12) ** 2) + k * math.log(max(n, 2))


def required_error(reference_error: float, extra_parameters: int, n: int) -> float:
    """The error below which ``extra_parameters`` more parameters earn their penalty."""
    return reference_error * max(n, 2) ** (-extra_parameters / (2 * max(n, 2)))


def bic(chi2: float, k: int, n: int) -> float:       # kept for callers of the old score
    return chi2 + k * math.log(max(n, 2))


@dataclass
class Candidate:
    effects: tuple
    parameters: list
    screened_error: float | None = None
    confirmed_error: float | None = None
    score: float | None = None           # penalised(confirmed or else projected error)
    evidence: list = field(default_factory=list)
    applicable: bool = True
    pointed_at: bool = False             # compare's symptoms point at it
    calibration: object = None           # the confirming Calibration (recalibration only)
    comparison: Comparison | None = None
    screened_point: dict | None = None   # the screen's optimum: re-fitted base + effect values
    confirmed_point: dict | None = None
    earns_penalty: bool | None = None
    explains: bool | None = None
    response: dict | None = None         # screen: levels and responses (for pairs)
    judgement: str = ""                  # earns its penalty / explains, against the final reference
    curves: list | None = None           # screen responses (levels, shift) of each effect
    thetas: list | None = None           # the screen's optimum along each effect's path
    checked_error: float | None = None   # run (one packing) at the screen's optimum, then re-fitted
    projected_factors: dict | None = None   # scaled screen: the base's dimensionless factors its projection chose

    @property
    def effect(self) -> str:
        return " + ".join(self.effects)

    @property
    def ranked_error(self) -> float | None:
        """The error the screen ranks by: run and re-tuned on one packing if checked, else projected."""
        return self.checked_error if self.checked_error is not None else self.screened_error

    def rank_key(self):
        """Checked candidates before those only projected, then by the penalised score."""
        return (self.checked_error is None, self.score if self.score is not None else math.inf)

    @property
    def is_pair(self) -> bool:
        return len(self.effects) > 1

    def to_json(self) -> dict:
        """The candidate for diagnosis.json; an error that is not finite (its check's runs were
        not physical) is null there, with checked_physical false."""
        def number(x):
            return x if x is None or math.isfinite(x) else None
        return {"effect": self.effect, "effects": list(self.effects), "parameters": self.parameters,
                "screened_error": number(self.screened_error), "checked_error": number(self.checked_error),
                "checked_physical": self.checked_error is None or math.isfinite(self.checked_error),
                "confirmed_error": number(self.confirmed_error),
                "score": number(self.score), "earns_penalty": self.earns_penalty, "explains": self.explains,
                "applicable": self.applicable, "pointed_at_by_compare": self.pointed_at,
                "screened_point": self.screened_point, "confirmed_parameters": self.confirmed_point,
                "projected_factors": self.projected_factors,
                "evidence": "; ".join(self.evidence + ([self.judgement] if self.judgement else [])),
                "specimens": self.comparison.specimens if self.comparison is not None else [],
                "rows": self.comparison.rows if self.comparison is not None else []}   # per quantity, confirmed


@dataclass
class Diagnosis:
    verdict: str
    baseline: Comparison | None
    reference: Comparison | None          # the best base version (as given or re-fitted)
    reference_name: str
    missing_effect: str | None
    ranking: list
    dem_runs: int
    budget: int
    complete: bool = True
    stopped: str | None = None
    explanation: list = field(default_factory=list)
    best_partial: list = field(default_factory=list)
    n_quantities: int = 0
    k_base: int = 0
    base_refit_point: dict | None = None
    warnings: list = field(default_factory=list)
    interrupted: bool = False             # stopped by Ctrl-C or SIGTERM
    left_undone: list = field(default_factory=list)   # the plan's phases not finished
    plan: dict = field(default_factory=dict)          # new DEM runs per phase at most, as said
    cached_runs: int = 0                  # runs read from the run store, not run again
    base_projection: dict | None = None   # scaled screen: the base re-tuned alone (factors, scales), projected

    @property
    def baseline_error(self) -> float | None:
        return self.baseline.error if self.baseline else None

    @property
    def reference_error(self) -> float | None:
        return self.reference.error if self.reference else None

    @property
    def baseline_score(self) -> float | None:
        return penalised(self.reference.error, self.k_base, self.n_quantities) if self.reference else None

    def to_json(self) -> dict:
        return {"verdict": self.verdict, "complete": self.complete, "stopped": self.stopped,
                "interrupted": self.interrupted, "left_undone": self.left_undone, "plan": self.plan,
                "runs_from_store": self.cached_runs,
                "measure": "rms relative error; penalised score n ln(e^2) + k ln n",
                "missing_effect": self.missing_effect, "best_partial_candidates": self.best_partial,
                "baseline_error": self.baseline_error, "reference": self.reference_name,
                "reference_error": self.reference_error, "baseline_score": self.baseline_score,
                "base_refit_point": self.base_refit_point, "base_projection": self.base_projection,
                "ranking": [c.to_json() for c in self.ranking], "dem_runs": self.dem_runs,
                "budget": self.budget, "explanation": self.explanation, "warnings": self.warnings,
                "baseline_findings": self.baseline.findings if self.baseline else [],
                "baseline_candidates": self.baseline.candidates if self.baseline else [],
                "baseline_specimens": self.baseline.specimens if self.baseline else []}


class Diagnoser:
    def __init__(self, lab: Laboratory, measurements: Measurements, project: Project, factors: dict,
                 effects=None, budget: int = 400, confirm: int = 2, confirm_by: str = "refit",
                 pairs: bool = True, progress: bool = True, log=print, confirm_from: dict | None = None,
                 refit_iterations: int = 1, hold_factors: tuple = ()):
        if confirm_by not in CONFIRM_BY:
            raise ValueError(f"confirm_by = {confirm_by!r}; choose one of {', '.join(CONFIRM_BY)}")
        self.lab, self.measurements, self.project, self.factors = lab, measurements, project, dict(factors)
        self.effects = list(effects or EFFECTS)
        for name in self.effects:
            get(name)                                    # an unknown name: one sentence, no run
        self.confirm_by, self.pairs = confirm_by, pairs
        missing = [n for n in ("bond_tensile_strength", "contact_modulus") if n not in project.free]
        if confirm_by == "scaled" and missing:           # known before any run
            raise ValueError(f"confirm_by 'scaled' needs {' and '.join(missing)} free in the project "
                             "(they are the scales it fits in closed form)")
        # confirm_by "scaled": a start point per candidate ("a + b" -> free values), e.g. from an
        # exploration, instead of the screen's optimum; Gauss-Newton iterations of each re-fit
        self.confirm_from = {k: dict(v) for k, v in (confirm_from or {}).items()}
        self.refit_iterations = int(refit_iterations)
        self.budget, self.confirm, self.progress, self.log = int(budget), int(confirm), progress, log
        self.dem_runs = self.cached_runs = 0      # new runs; runs read from the run store
        self.planned: dict = {}                 # the plan's runs per phase, once said
        self.doing: str | None = None           # the batch being run (a stop says where)
        self.checked, self.check_steps = CHECKED, CHECK_STEPS
        # the screen projects after the closed-form scales when the confirmation re-fits that way,
        # with the base's dimensionless factors free (kn/ks too when a Poisson's ratio is measured)
        # but those in ``hold_factors`` (e.g. "friction_angle", "bond_strength_ratio")
        self.scaled_screen = confirm_by == "scaled"
        self.screen_project = with_free_stiffness_ratio(project, measurements) if self.scaled_screen else project
        self.screen_factors = Factors(self.screen_project, tuple(hold_factors))
        self.keys = [m.key for m in measurements]
        self.meas = np.array([m.value for m in measurements])
        self.seed = project.specimen.seed
        self.warnings = []
        if any(c[0] == "brazilian" for c in measurements.conditions()):
            warning = disc_resolution(project.specimen)[1]
            if warning:
                self.warnings.append(warning)
                log(f"warning: {warning}")

    # -- DEM evaluation, always within the budget ---------------------------------------------
    def _calibrator(self, project: Project) -> Calibrator:
        return Calibrator(self.lab, project, self.measurements, progress=self.progress, log=lambda s: None)

    def _rel(self, project: Project, points: list, desc: str) -> list[np.ndarray]:
        """Relative residual per point (one packing, the screen seed); NaN where a run failed."""
        cal = self._calibrator(project)
        self.doing = desc
        try:
            out, _ = cal.evaluate([(p, self.seed) for p in points], desc, self.budget - self.dem_runs)
        finally:
            self.dem_runs += cal.dem_runs
            self.cached_runs += cal.cached_runs
        return [(np.array([r[k] for k in self.keys], dtype=float) - self.meas) / np.abs(self.meas) for r in out]

    def model_comparison(self, project: Project, factors: dict, desc: str) -> Comparison:
        cal = self._calibrator(project)
        self.doing = desc
        try:
            mean, std, _ = cal.seed_statistics(factors, desc, self.budget - self.dem_runs)
        finally:
            self.dem_runs += cal.dem_runs
            self.cached_runs += cal.cached_runs
        comp = compare(self.measurements, mean, std)
        comp.specimens = _specimens(cal.points)
        return comp

    # -- coordinates: each free parameter's range mapped to [0, 1] ----------------------------
    @staticmethod
    def _box(project: Project, names) -> tuple[np.ndarray, np.ndarray]:
        lo = np.array([float(project.free[n][0]) for n in names])
        hi = np.array([float(project.free[n][1]) for n in names])
        return lo, hi

    def _jacobian(self, project: Project, point: dict, names: list, r0: np.ndarray, desc: str) -> np.ndarray:
        """d(relative residual) / d(normalised parameter), forward differences into the box."""
        lo, hi = self._box(project, names)
        pts, signs = [], []
        for n, a, b in zip(names, lo, hi):
            h = STEP * (b - a)
            sign = 1.0 if point[n] + h <= b else -1.0
            pts.append({**point, n: point[n] + sign * h})
            signs.append(sign)
        rs = self._rel(project, pts, desc)
        J = np.column_stack([(r - r0) / (s * STEP) for r, s in zip(rs, signs)]) if rs else np.zeros((len(r0), 0))
        return np.nan_to_num(J, nan=0.0)      # a failed step run: that parameter is not moved

    @staticmethod
    def _step(r0, J, u0, trust=TRUST):
        """Bounded least-squares step du: min |r0 + J du|, u0 + du in [0, 1], |du| <= trust."""
        ok = np.isfinite(r0)
        if not J.size:
            return np.zeros(len(u0))
        lb = np.maximum(-u0, -trust)
        ub = np.minimum(1 - u0, trust)
        lb, ub = np.minimum(lb, 0.0), np.maximum(ub, 0.0)
        ub = np.where(ub - lb < 1e-12, lb + 1e-12, ub)
        return lsq_linear(J[ok], -r0[ok], bounds=(lb, ub)).x

    def _u(self, project, point, names):
        lo, hi = self._box(project, names)
        return np.clip((np.array([point[n] for n in names]) - lo) / (hi - lo), 0.0, 1.0)

    def _at(self, project, point, names, u):
        lo, hi = self._box(project, names)
        return {**point, **{n: float(a + v * (b - a)) for n, a, b, v in zip(names, lo, hi, u)}}

    def gauss_newton(self, project: Project, point: dict, names: list, r0: np.ndarray, J: np.ndarray,
                     desc: str) -> tuple[dict, np.ndarray]:
        """One bounded Gauss-Newton step (halved once if it does not help); the better point."""
        u0 = self._u(project, point, names)
        best, rbest = point, r0
        for trust in (TRUST, TRUST / 2):
            du = self._step(r0, J, u0, trust)
            if np.max(np.abs(du), initial=0.0) < 1e-3:
                break
            new = self._at(project, point, names, u0 + du)
            r = self._rel(project, [new], desc)[0]
            if _rms(r) < _rms(rbest):
                return new, r
        return best, rbest

    # -- the screen -----------------------------------------------------------------------------
    def _levels_ran(self, rs: list, fin: np.ndarray) -> tuple[list, list]:
        """The screen levels whose runs gave every quantity the base gave (``fin``) and a physical
        reading: ([0, those levels...], one flag per level of LEVELS)."""
        ran = [bool(np.all(np.isfinite(r[fin]))) and self._physical(r) for r in rs]
        return [0.0] + [t for t, k in zip(LEVELS, ran) if k], ran

    def _physical(self, r: np.ndarray) -> bool:
        """False when a run gave a Poisson's ratio above 0.5: no elastic solid has one; the
        lateral gauge saw the specimen dilate (bonds across gaps at 1.6 gave 1.48 on the
        granite).  Such a level is dropped from the screen like a failed run."""
        return not_physical(self.measurements, r, expected=np.zeros(len(r), dtype=bool)) is None

    def applicable(self, name: str) -> tuple[bool, str]:
        e = get(name)
        if e.needs_joint_dip and not any(m.joint_dip is not None for m in self.measurements):
            return False, "no joint orientation (joint_dip_deg) in the measurements"
        if e.model and e.model != self.project.model and name != "joint_set":
            return False, f"needs the {e.model} model"
        if set(e.free) & set(self.project.free):
            return False, "its parameter is already calibrated"
        return True, ""

    def screen(self, base_point: dict, r_base: np.ndarray, J: np.ndarray, pointed: set) -> list[Candidate]:
        names = list(self.project.free)
        u0 = self._u(self.project, base_point, names)
        cands = self._state["cands"]          # filled as it goes: a budget stop keeps what ran
        n, k_base = len(self.measurements), len(names)
        if self.scaled_screen:
            self.screen_base_factors(base_point)
        for name in sorted(self.effects, key=lambda e: e not in pointed):    # compare's candidates first
            e = get(name)
            ok, why = self.applicable(name)
            c = Candidate((name,), list(e.free), applicable=ok, pointed_at=name in pointed)
            if name in pointed:
                c.evidence.append("compare's symptoms point at it")
            cands.append(c)
            if not ok:
                c.evidence.append(f"not applicable: {why}")
                continue
            proj = e.apply(self.project)
            pts = [{**base_point, **e.value_at(t)} for t in LEVELS]
            if self.scaled_screen:             # the runs themselves: the projection rescales them
                level_runs = self._runs(proj, pts, f"screen: {name}")
                rs = [relative_residuals(self.measurements, runs) for runs in level_runs]
            else:
                rs = self._rel(proj, pts, f"screen: {name}")
            levels, ran = self._levels_ran(rs, np.isfinite(r_base))
            if len(levels) == 1:
                c.evidence.append(f"not screened: its runs at {_fmt(e.value_at(LEVELS[0]))} failed")
                continue
            g = np.array([np.zeros_like(r_base)] + [r - r_base for r, k in zip(rs, ran) if k])
            c.response = {"levels": levels, "shift": g}
            if self.scaled_screen:
                base_runs = self._state["screen_base_runs"]
                c.response["runs"] = LevelResponse(levels, [base_runs] + [q for q, k in zip(level_runs, ran) if k])
                best = self.project_scaled(base_point, [c.response["runs"]], [e])
                c.projected_factors = best["factors"]
            else:
                best = self.project_residual(r_base, J, u0, [(levels, g)])
                best["point"] = {**self._at(self.project, base_point, names, u0 + best["du"]),
                                 **e.value_at(best["theta"][0])}
            c.screened_error = best["error"]
            c.score = penalised(best["error"], k_base + len(c.parameters), n)
            c.screened_point = best["point"]
            c.curves, c.thetas = [(levels, g)], list(best["theta"])
            top = np.nan_to_num(g[-1])
            moved = sorted(zip(self.keys, top), key=lambda t: -abs(t[1]))[:3]
            c.evidence.append(f"screen: at {_fmt(e.value_at(levels[-1]))} it moves "
                              + ", ".join(f"{k} {100 * v:+.1f} %" for k, v in moved)
                              + f"; projected rms error with the base re-tuned {100 * best['error']:.1f} %"
                              + (f" (bond strengths x{best['strength_factor']:.3g}, contact modulus "
                                 f"x{best['modulus_factor']:.3g} in closed form; the base's factors "
                                 f"{factor_words(best['factors']) or 'none free'})" if self.scaled_screen else ""))
            if best["theta"][0] == 0.0:
                c.evidence.append("the screen's optimum leaves it off: it does not lower the error")
            self.log(f"screened {name}: projected rms error {100 * best['error']:.1f} % ({_fmt(c.screened_point)})")
            failed = [t for t, k in zip(LEVELS, ran) if not k]
            if failed:
                c.evidence.append("the runs at " + ", ".join(_fmt(e.value_at(t)) for t in failed)
                                  + f" failed (or gave a Poisson's ratio above {POISSON_MAX:g}), so it was screened only up to {_fmt(e.value_at(levels[-1]))}")
        return cands

    def pair_candidates(self, singles: list[Candidate], base_point, r_base, J) -> list[Candidate]:
        names = list(self.project.free)
        u0 = self._u(self.project, base_point, names)
        pool = [c for c in singles if c.response is not None]
        out = []
        for a, b in itertools.combinations(pool, 2):
            ea, eb = get(a.effects[0]), get(b.effects[0])
            if ea.model and eb.model and ea.model != eb.model:
                continue
            if self.scaled_screen:         # log-ratios added, then the closed-form scales and factors
                best = self.project_scaled(base_point, [a.response["runs"], b.response["runs"]], [ea, eb])
            else:
                best = self.project_residual(r_base, J, u0, [(a.response["levels"], a.response["shift"]),
                                                             (b.response["levels"], b.response["shift"])])
                best["point"] = {**self._at(self.project, base_point, names, u0 + best["du"]),
                                 **ea.value_at(best["theta"][0]), **eb.value_at(best["theta"][1])}
            c = Candidate((ea.name, eb.name), a.parameters + b.parameters,
                          pointed_at=a.pointed_at and b.pointed_at)
            c.screened_error = best["error"]
            c.screened_point = best["point"]
            c.projected_factors = best.get("factors")
            c.curves, c.thetas = [(a.response["levels"], a.response["shift"]),
                                  (b.response["levels"], b.response["shift"])], list(best["theta"])
            c.evidence.append("pair projected from the two single screens (responses added"
                              + (" in log space, then the scales in closed form" if self.scaled_screen else "")
                              + f", no new run): rms error {100 * best['error']:.1f} % at "
                              + _fmt({**ea.value_at(best["theta"][0]), **eb.value_at(best["theta"][1])})
                              + (f", the base's factors {factor_words(best['factors'])}"
                                 if best.get("factors") else ""))
            out.append(c)
            self.log(f"pair {c.effect}: projected rms error {100 * best['error']:.1f} % ({_fmt(c.screened_point)})")
        return out

    @staticmethod
    def project_residual(r0, J, u0, effects, trust: float = 1.0) -> dict:
        """min over theta (one per effect, in [0, top level that ran]) and the base change du of
        |r0 + J du + sum g_i(theta_i)|, each g_i the PCHIP through its screen levels.  Quantities
        the base could not simulate (NaN) are left out."""
        ok = np.isfinite(r0)
        curves = [_curve(levels, np.asarray(shift)[:, ok]) for levels, shift in effects]
        grids = [np.linspace(0, levels[-1], 13 if len(effects) == 1 else 9) for levels, _ in effects]
        best = None
        for thetas in itertools.product(*grids) if grids else [()]:
            shift = sum((f(th) for f, th in zip(curves, thetas)), np.zeros(int(ok.sum())))
            r = r0[ok] + shift
            du = Diagnoser._step(r, J[ok], u0, trust=trust) if J.size else np.zeros(len(u0))
            res = r + (J[ok] @ du if J.size else 0.0)
            err = float(np.sqrt(np.mean(res ** 2)))
            if best is None or err < best["error"]:
                full = np.full(ok.shape, np.nan)
                full[ok] = res
                best = {"error": err, "theta": [float(t) for t in thetas], "residual": full, "du": du}
        return best

    def screen_base_factors(self, base_point: dict):
        """The scaled screen's base on one packing and one-sided finite differences of its free
        dimensionless factors (one point per factor, ``scaled_refit.STEP`` of its range towards
        the inside): the slopes every projection uses to re-tune the base's factors along with
        its scales.  A factor whose run is not physical is held.  Then the base re-tuned alone,
        projected the same way (``base_projection``): what every candidate is ranked against."""
        s = self._state
        base = self._with_factor_defaults(base_point)
        s["screen_base"] = base
        s["screen_base_runs"] = self._runs(self.project, [base_point], "screen: the base on one packing")[0]
        f = self.screen_factors
        u0 = f.coords(base)
        signs = f.centre_signs(u0)
        pts = []
        for j, sign in enumerate(signs):
            du = np.zeros(len(u0))
            du[j] = sign * FACTOR_STEP
            pts.append(f.point(base, u0 + du, base["bond_tensile_strength"], base["contact_modulus"]))
        runs = self._runs(self.screen_project, pts, "screen: the base's factors") if pts else []
        r0 = relative_residuals(self.measurements, s["screen_base_runs"])
        why = []
        for q in runs:                 # a run that is not physical, or that moved nothing measured: held
            r = relative_residuals(self.measurements, q)
            bad = not_physical(self.measurements, r)
            why.append(f"held, not physical ({bad})" if bad else
                       "held, no measured quantity changed" if unchanged(r, r0) else None)
        held = [w is not None for w in why]
        s["factor_response"] = FactorResponse(f.names, [sg * FACTOR_STEP for sg in signs], s["screen_base_runs"],
                                              runs, held)
        s["factor_bounds"] = f.trust_bounds(u0, TRUST, held)
        s["factor_notes"] = {n: w for n, w in zip(f.names, why) if w}
        if f.names:
            self.log("screened the base's factors (one run each, a tenth of the range towards its centre): "
                     + ", ".join(f"{n} {'at ' + factor_words({n: f.values(q_pt)[n]})} {w or 'free'}"
                                 for n, w, q_pt in zip(f.names, why, pts)))
        best = self.project_scaled(base_point, [], [])
        s["base_projection"] = best
        self.log(f"the base re-tuned alone, projected: rms error {100 * best['error']:.1f} % "
                 f"({factor_words(best['factors']) or 'no factor free'})")

    def _with_factor_defaults(self, point: dict) -> dict:
        """``point`` with every free factor of the screen given (kn/ks freed: its fixed value)."""
        out = {k: float(v) for k, v in point.items()}
        for n in self.screen_project.free:
            if n not in out:
                out[n] = float(self.project.fixed.get(n, MATERIAL[n].default))
        return out

    def project_scaled(self, base_point: dict, responses: list, effects: list, together=None) -> dict:
        """The scaled screen's projection (confirm_by 'scaled'): the effects' screened runs at
        each theta (pairs: changes added in log space, and their interaction when run
        ``together``), then the bond-strength and contact-modulus scales and a bounded linear
        change of the base's dimensionless factors (scaled_refit.scaled_projection), instead of
        a linear re-tune around a base whose strengths may be many times too low.  Adds the
        screened point (with those factors) and the factors in field units (``factors``)."""
        s = self._state
        best = scaled_projection(self.measurements, responses, scale_bounds(self.project, base_point),
                                 together=together, factors=s.get("factor_response"),
                                 factor_bounds=s.get("factor_bounds"))
        base = self._with_factor_defaults(base_point)
        point = {**base, **{k: v for e, t in zip(effects, best["theta"]) for k, v in e.value_at(t).items()}}
        f = self.screen_factors
        u = f.coords(base) + np.asarray(best["du"] or np.zeros(len(f.names)))
        best["point"] = f.point(point, u, base["bond_tensile_strength"] * best["strength_factor"],
                                base["contact_modulus"] * best["modulus_factor"])
        best["factors"] = f.values(best["point"])
        return best

    # -- the check: rank only after a cheap re-fit -----------------------------------------------
    def to_check(self, singles: list[Candidate]) -> list[Candidate]:
        """The best ``checked`` singles by projected score whose optimum switches them on."""
        on = [c for c in singles if c.response is not None and self._on(c)]
        return sorted(on, key=lambda c: c.score)[: self.checked]

    def pair_to_check(self, singles: list[Candidate], pairs: list[Candidate]) -> list[Candidate]:
        """The pair of the two best checked singles (the pairs' projections add two optimistic
        ones: 1.5 % projected gave 25.9 % run on the default path), else the best projected."""
        done = sorted([c for c in singles if c.checked_error is not None], key=Candidate.rank_key)
        on = [c for c in pairs if self._on(c)]
        pick = None
        if len(done) >= 2:
            a, b = done[:2]
            pick = next((c for c in pairs if set(c.effects) == {a.effects[0], b.effects[0]}), None)
        if pick is None:
            picked = sorted(on, key=lambda c: c.score)[:1]
            if self.scaled_screen:
                for c in picked:
                    self.screen_diagonal(c, singles)
            return picked
        if not self._on(pick):
            # the pair's projection switched one effect off: start it where the two were checked
            self._from_singles(pick, a, b)
            pick.evidence.append("its projection left one effect off: checked from the two singles' checked points")
        if self.scaled_screen:
            self.screen_diagonal(pick, singles)
        return [pick]

    def _from_singles(self, pair: Candidate, a: Candidate, b: Candidate):
        """Start ``pair`` where its two singles were checked: the better one's (``a``) base
        point, each effect at its own checked value."""
        names = set(self.project.free)
        pair.screened_point = {**a.screened_point,
                               **{k: v for k, v in b.screened_point.items() if k not in names}}
        pair.thetas = [(a if e == a.effects[0] else b).thetas[0] for e in pair.effects]

    def _checked_singles_of(self, pair: Candidate) -> tuple[Candidate, Candidate] | None:
        """The pair's two singles, both checked, the better first; None if one is not."""
        by = {c.effects[0]: c for c in self._state["cands"] if len(c.effects) == 1 and c.checked_error is not None}
        if not all(e in by for e in pair.effects):
            return None
        return tuple(sorted((by[e] for e in pair.effects), key=lambda c: c.checked_error))

    def screen_diagonal(self, c: Candidate, singles: list[Candidate]):
        """The scaled screen of a pair with its own runs: the two effects run together along the
        diagonal of their single screens (at level t each effect is t of the way from 'off' to
        the top level its own screen ran), three levels.  Two effects need not multiply: on the
        granite, range 1.3 with clumps 1.23 projected 29 % from the added singles and ran
        150 %.  The pair is projected again over both levels with the singles' changes added
        and the interaction these runs measure (scaled_refit.interaction), after the
        closed-form scales."""
        base_point, base_runs = self._state["screen_base"], self._state["screen_base_runs"]
        by = {x.effects[0]: x for x in singles if x.response is not None}
        if not all(e in by for e in c.effects):
            return
        effects, tops = [get(e) for e in c.effects], [by[e].response["levels"][-1] for e in c.effects]

        def at(t):
            return {**base_point, **{k: v for e, top in zip(effects, tops) for k, v in e.value_at(t * top).items()}}
        runs = self._runs(self._project_with(c), [at(t) for t in LEVELS], f"screen: the pair {c.effect} together")
        rs = [relative_residuals(self.measurements, q) for q in runs]
        levels, ran = self._levels_ran(rs, np.isfinite(relative_residuals(self.measurements, base_runs)))
        if len(levels) == 1:
            c.evidence.append(f"its runs together at {_fmt(at(LEVELS[0]))} failed: the added projection stands")
            return
        together = LevelResponse(levels, [base_runs] + [q for q, k in zip(runs, ran) if k])
        best = self.project_scaled(base_point, [by[e].response["runs"] for e in c.effects], effects, together)
        c.response = {"levels": levels, "together": together}
        c.screened_error = best["error"]
        c.screened_point = best["point"]
        c.projected_factors = best["factors"]
        c.thetas = list(best["theta"])
        c.score = penalised(best["error"], len(self.project.free) + len(c.parameters), len(self.measurements))
        c.evidence.append(f"run together along the diagonal of its single screens (up to "
                          f"{_fmt({k: v for e, top in zip(effects, tops) for k, v in e.value_at(top).items()})}, "
                          f"{len(levels) - 1} level(s) ran): projected with their interaction, rms error "
                          f"{100 * best['error']:.1f} % "
                          f"({_fmt(c.screened_point)}; the base's factors {factor_words(best['factors'])})")
        self.log(f"pair {c.effect} screened together: projected rms error {100 * best['error']:.1f} % "
                 f"({_fmt(c.screened_point)})")

    def check(self, c: Candidate | None, base_point: dict, r_base: np.ndarray, J: np.ndarray,
              steps: int = CHECK_STEPS) -> tuple[dict, np.ndarray]:
        """Run the screen's optimum of ``c`` (None: the base re-tuned, no effect) on the screen
        packing, then ``steps`` trust-region steps on a surrogate that passes through the last
        run: residual = r_k + J_k (u - u_k) + sum g_i(theta_i) - g_i(theta_i,k), the base
        Jacobian J_k corrected after every run by Broyden's rank-one update (no new Jacobian
        runs), the effects' responses the screen's curves.  The linear projection from a base
        far from its optimum is 8-40x too optimistic (docs/diagnosis.md); this is the real
        error one packing gives, after the projection's own steps.  Returns the best point and
        its residual; for a candidate, sets checked_error and moves screened_point there.
        With the scaled screen the check is scaled too (``check_scaled``)."""
        if self.scaled_screen:
            return self.check_scaled(c, base_point, r_base)
        names = list(self.project.free)
        proj = self._project_with(c) if c is not None else self.project
        effects = [get(e) for e in c.effects] if c is not None else []
        curves = [(lv, np.asarray(sh)) for lv, sh in (c.curves or [])] if c is not None else []
        fns = [_curve(lv, sh) for lv, sh in curves]
        g = (lambda th: sum((f(t) for f, t in zip(fns, th)), np.zeros(len(r_base))))
        u = self._u(self.project, base_point, names)      # a candidate's: its screened point
        theta = list(c.thetas) if c is not None else []
        point = c.screened_point if c is not None else base_point
        label = c.effect if c is not None else "the base"
        r = self._rel(proj, [point], f"check {label}: the screen's optimum")[0] if c is not None else r_base
        first = _rms(r)
        Jk, trust = np.array(J, dtype=float), TRUST
        best = (point, r)
        for _ in range(steps):
            if not np.isfinite(_rms(r)):
                break
            fit = self.project_residual(r - g(theta), Jk, u, curves, trust=trust)
            du, th_new = np.asarray(fit["du"]), fit["theta"]
            if max(np.max(np.abs(du), initial=0.0), *(abs(a - b) for a, b in zip(th_new, theta)), 0.0) < 1e-3:
                break
            new = self._at(self.project, point, names, u + du)
            for e, t in zip(effects, th_new):
                new.update(e.value_at(t))
            r_new = self._rel(proj, [new], f"check {label}: step")[0]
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

    def check_scaled(self, c: Candidate | None, base_point: dict, r_base: np.ndarray) -> tuple[dict, np.ndarray]:
        """The check of the scaled screen: run the screened optimum of ``c`` (None: the base) on
        the screen packing, then the closed-form scales from its own runs, run if they promise
        a better fit - the first two steps of the scaled re-fit (ScaledRefit with no
        Gauss-Newton iteration), so that the confirmation starts where the check ended, from the
        store.  A start that is not physical (scaled_refit.not_physical) gets no scales and an
        infinite checked error; a pair's is checked again from its two singles' checked points
        (on the granite the pair's point read nu 2.28).  Returns the better point and its
        residual, like ``check``."""
        proj = self.screen_project
        for name in (c.effects if c is not None else ()):
            proj = get(name).apply(proj)
        label = c.effect if c is not None else "the base"
        projected = self._state.get("base_projection")
        start = self._with_factor_defaults(c.screened_point if c is not None else
                                           (projected["point"] if projected else base_point))

        def checked(start):
            refit = ScaledRefit(proj, self.measurements,
                                lambda pts, desc: self._runs(proj, pts, f"check {label}: {desc}"),
                                log=lambda line: self.log(f"check {label}: {line}"), iterations=0)
            start = self._with_factor_defaults(start)
            result = refit.run({k: start[k] for k in proj.free})
            moved = result.error < result.start_error
            return result, ({**start, **result.point} if moved else start)
        result, point = checked(start)
        if c is not None:
            where = "at the scaled screen's optimum"
            singles = self._checked_singles_of(c) if len(c.effects) == 2 else None
            if not result.start_physical and singles:
                # its own point is not physical: start again where its two singles were checked
                c.evidence.append(f"its run at the scaled screen's optimum is not physical "
                                  f"({result.start_not_physical}): checked from the "
                                  f"two singles' checked points instead")
                self._from_singles(c, *singles)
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

    # -- confirmation -----------------------------------------------------------------------------
    def _project_with(self, c: Candidate) -> Project:
        proj = self.project
        for name in c.effects:
            proj = get(name).apply(proj)
        return proj

    def refit(self, c: Candidate) -> dict:
        """A Gauss-Newton step on every parameter (base and effect) from the screen's optimum."""
        proj = self._project_with(c)
        names = list(proj.free)
        start = dict(c.screened_point)
        r0 = self._rel(proj, [start], f"refit {c.effect}: start")[0]
        J = self._jacobian(proj, start, names, r0, f"refit {c.effect}: Jacobian")
        point, r = self.gauss_newton(proj, start, names, r0, J, f"refit {c.effect}: step")
        c.evidence.append(f"re-fitted on one packing: rms error {100 * _rms(r0):.1f} % at the screen's "
                          f"optimum, {100 * _rms(r):.1f} % after a Gauss-Newton step on "
                          f"{len(names)} parameters")
        return point

    def confirm_candidate(self, c: Candidate):
        proj = self._project_with(c)
        if self.confirm_by == "recalibration":
            cal = self._calibrator(replace(proj, budget=max(0, self.budget - self.dem_runs)))
            cal.log = self.log
            try:
                result = cal.run()
            except RuntimeError as exc:        # BudgetExhausted included: the calibration says why
                self.dem_runs += cal.dem_runs
                c.evidence.append(f"not confirmed: {exc}")
                if isinstance(exc, BudgetExhausted):
                    raise
                return
            self.dem_runs += cal.dem_runs
            c.calibration, point = result, {k: result.parameters[k] for k in proj.free}
            how = "recalibrated with the effect"
        elif self.confirm_by == "refit":
            point, how = self.refit(c), "re-fitted"
        elif self.confirm_by == "scaled":
            proj = with_free_stiffness_ratio(proj, self.measurements)
            point = self.scaled_refit(c.effect, proj, self._scaled_start(c, proj), c.evidence)
            self.scaled_base()                    # the base re-fitted as hard, once
            how = "re-fitted by the scaled method"
        else:
            point, how = c.screened_point, "at the screen's optimum"
        comp = self.model_comparison(proj, point, f"confirm {c.effect}")
        c.comparison, c.confirmed_error, c.confirmed_point = comp, comp.error, point
        c.evidence.append(f"confirmed {how} on {self.project.validation_seeds} validation packings "
                          f"({_fmt(point)}): rms error {100 * comp.error:.1f} %, "
                          f"{len(comp.failing)} of {len(comp.rows)} quantities fail")
        if self.confirm_by != "recalibration":
            self.switched_off(c)

    # -- the scaled re-fit (confirm_by "scaled") ---------------------------------------------
    def _runs(self, project: Project, points: list, desc: str) -> list[dict]:
        """The runs ({condition: RunResult}) of every point on the screen's packing, in the budget."""
        cal = self._calibrator(project)
        self.doing = desc
        try:
            cal.evaluate([(p, self.seed) for p in points], desc, self.budget - self.dem_runs)
        finally:
            self.dem_runs += cal.dem_runs
            self.cached_runs += cal.cached_runs
        return [next(q["runs"] for q in cal.points if q["factors"] == p and q["seed"] == self.seed) for p in points]

    def _scaled_start(self, c: Candidate, project: Project) -> dict:
        """Where a candidate's scaled re-fit starts: the point given for it (``confirm_from``),
        else the screen's optimum; kn/ks at its fixed value when the re-fit frees it."""
        given = self.confirm_from.get(c.effect)
        start = {**(self.factors if given else {}), **(given or c.screened_point or self.factors)}
        for name in project.free:
            if name not in start:         # kn/ks freed by the re-fit starts where it was fixed
                if name not in MATERIAL:
                    raise ValueError(f"the scaled re-fit of {c.effect or 'the base'} has no start value for {name}")
                start[name] = float(self.project.fixed.get(name, MATERIAL[name].default))
        return {k: float(v) for k, v in start.items() if k in project.free}

    def scaled_refit(self, label: str, project: Project, start: dict, evidence: list | None = None) -> dict:
        """The runs-per-answer re-fit of ``project`` from ``start`` (``scaled_refit.py``); the
        best point run.  Its steps go to the log and, with the rms errors, to ``evidence``."""
        refit = ScaledRefit(project, self.measurements, lambda pts, desc: self._runs(project, pts, f"{label}: {desc}"),
                            log=lambda line: self.log(f"{label}: {line}"), iterations=self.refit_iterations)
        result = refit.run(start)
        if evidence is not None:
            evidence.append(f"re-fitted by the scaled method on one packing (scales in closed form, Gauss-Newton "
                            f"on {', '.join(refit.shape)}): rms error {100 * result.start_error:.1f} % at the start, "
                            f"{100 * result.error:.1f} % after {result.runs_used} points")
        return result.point

    def scaled_base(self):
        """The base re-fitted by the same scaled method (kn/ks freed too), from the best base
        point so far, confirmed on the validation packings; the reference if it fits better.
        Run once, with the first scaled confirmation: a candidate is judged against a base
        fitted as hard as it was."""
        s = self._state
        if s.get("scaled_base_done"):
            return
        s["scaled_base_done"] = True
        proj = with_free_stiffness_ratio(self.project, self.measurements)
        start = self._scaled_start(Candidate((), [], screened_point=s["base_refit"] or self.factors), proj)
        point = self.scaled_refit("base", proj, start)
        comp = self.model_comparison(proj, point, "confirm the base re-fitted by the scaled method")
        self.log(f"base re-fitted by the scaled method, on the validation packings: rms error {100 * comp.error:.1f} %")
        if comp.error < s["reference"].error:
            s["reference"], s["reference_name"], s["base_refit"] = comp, "base re-fitted by the scaled method", point

    def switched_off(self, c: Candidate):
        """The control: the confirmed point's base parameters with the effect(s) switched off, on
        the same validation packings.  If the base fits as well there, the re-tuned base, not the
        effect, lowered the error; it becomes the reference every candidate is judged against."""
        s = self._state
        effect_params = {k for e in c.effects for k in get(e).free}
        point = {k: v for k, v in c.confirmed_point.items() if k not in effect_params}
        comp = self.model_comparison(self.project, point, f"control: {c.effect} switched off")
        c.evidence.append(f"control, the same base parameters with {c.effect} switched off: rms error "
                          f"{100 * comp.error:.1f} %, {len(comp.failing)} of {len(comp.rows)} quantities fail")
        if comp.error < s["reference"].error:
            s["reference"], s["reference_name"] = comp, f"base at the re-fitted point of {c.effect}"
            s["base_refit"] = point
            self.log(f"the base at {c.effect}'s re-fitted point, effect off: rms error {100 * comp.error:.1f} % "
                     "(the new reference)")

    def confirm_only(self, effects: tuple) -> Diagnosis:
        """Confirm one candidate without a screen: the baseline, then the candidate re-fitted from
        its ``confirm_from`` start (with the base re-fitted as hard, and the switched-off control),
        judged and given a verdict like any confirmed candidate.  For a candidate an exploration
        found (e.g. ``workflows/granite_explore.py``) where the screen around a poor base cannot."""
        c = Candidate(tuple(effects), [k for e in effects for k in get(e).free])
        if c.effect not in self.confirm_from:
            raise ValueError(f"confirm_only needs a start point for {c.effect} (confirm_from)")
        self._state = {"baseline": None, "reference": None, "reference_name": "base as given",
                       "cands": [c], "base_refit": None}
        complete, stopped = True, None
        try:
            s = self._state
            s["baseline"] = s["reference"] = self.model_comparison(self.project, self.factors, "baseline")
            self.log(f"baseline: rms error {100 * s['baseline'].error:.1f} %")
            c.screened_point = dict(self.confirm_from[c.effect])
            c.evidence.append(f"start given ({_fmt(c.screened_point)}), not screened")
            self.log(f"confirming {c.effect} from the given start")
            self.confirm_candidate(c)
            self._judge(c)
        except BudgetExhausted as exc:
            complete, stopped = False, f"stopped by the budget of {self.budget} new DEM runs: {exc}"
            self.log(f"diagnosis incomplete: {stopped}")
        return self._verdict(complete, stopped)

    # -- the budget plan ------------------------------------------------------------------------
    def plan(self) -> dict:
        """New DEM runs per phase at most (a point = every test once; the validation seeds for
        every comparison).  What does not fit the budget is shrunk, in this order: fewer
        candidates confirmed (down to one), fewer quasi-Newton steps in the check, fewer
        candidates checked; the plan
        is said before the screen."""
        tests, v = len(self.measurements.conditions()), self.project.validation_seeds
        k = len(self.project.free)
        screened = [e for e in self.effects if self.applicable(e)[0]]
        m = max([len(get(e).free) for e in screened], default=1)

        def phases():
            return {"baseline": v * tests if self._state["baseline"] is None else 0, "base re-fit (Jacobian, step)": (1 + k + 2) * tests,
                    "screen": (len(LEVELS) * len(screened) + self._factor_points()) * tests,
                    "check": self._check_points() * tests if self.confirm else 0,
                    "re-tuned base on the validation packings": 2 * v * tests if self.confirm else 0,
                    "confirmations": self.confirm * self._confirmation_runs(m) + self._scaled_base_runs()}
        shrunk = []
        while sum(phases().values()) > self.budget - self.dem_runs:
            if self.confirm > 1:          # the check ranks by real runs: one confirmation suffices
                self.confirm -= 1
            elif self.check_steps > 1:
                self.check_steps -= 1
            elif self.checked > 1:
                self.checked -= 1
            else:
                break
            shrunk.append(f"{self.checked} checked with {self.check_steps} step(s), {self.confirm} confirmed")
        plan = phases()
        self.log(f"diagnosis plan ({self.budget} new DEM runs, {tests} tests per point, {v} validation packings): "
                 + ", ".join(f"{p} {r}" for p, r in plan.items()) + f"; {sum(plan.values())} at most"
                 + (f"; shrunk to fit: {shrunk[-1]}" if shrunk else ""))
        self.planned = plan
        return plan

    def _check_points(self) -> int:
        """Points the check runs at most: the base's steps, then per checked candidate its screened
        optimum and its steps (scaled: the closed-form scales, one point)."""
        if self.scaled_screen:                 # the pair is screened together first
            return 2 + self.checked * 2 + int(self.pairs) * (len(LEVELS) + 2)
        return self.check_steps + (self.checked + int(self.pairs)) * (1 + self.check_steps)

    def _factor_points(self) -> int:
        """The scaled screen's finite differences of the base's factors: one point per factor."""
        return len(self.screen_factors.names) if self.scaled_screen else 0

    def confirmation_cost(self, c: Candidate) -> int:
        """New DEM runs one confirmation needs at most (the plan's rule)."""
        return self._confirmation_runs(len(c.parameters)) + self._scaled_base_runs()

    def _confirmation_runs(self, effect_parameters: int) -> int:
        """At most: the re-fit of a candidate with that many effect parameters, its comparison on
        the validation packings and the switched-off control.  A point is every test once."""
        tests, v = len(self.measurements.conditions()), self.project.validation_seeds
        if self.confirm_by == "refit":           # start, Jacobian, step (and one retry)
            refit = 1 + len(self.project.free) + effect_parameters + 2
        elif self.confirm_by == "scaled":
            refit = self._scaled_points(effect_parameters)
        else:                                    # screened_optimum; recalibration has its own budget
            refit = 0
        return refit * tests + 2 * v * tests

    def _scaled_points(self, effect_parameters: int) -> int:
        """Points a scaled re-fit runs at most (scaled_refit.ScaledRefit.run): the start, the
        closed-form scales, then per iteration one point per dimensionless factor and up to three
        trust-region steps.  The factors: the free parameters but the two scales (kn/ks freed
        when nu is measured), plus the effect's."""
        factors = len(with_free_stiffness_ratio(self.project, self.measurements).free) - 2 + effect_parameters
        return 2 + self.refit_iterations * (factors + 3)

    def _scaled_base_runs(self) -> int:
        """The base's scaled re-fit and its comparison, paid once with the first scaled confirmation."""
        if self.confirm_by != "scaled" or self._state.get("scaled_base_done"):
            return 0
        tests, v = len(self.measurements.conditions()), self.project.validation_seeds
        return self._scaled_points(0) * tests + v * tests

    # -- the diagnosis --------------------------------------------------------------------------
    def run(self, base: Comparison | None = None) -> Diagnosis:
        self._state = {"baseline": base, "reference": base, "reference_name": "base as given",
                       "cands": [], "base_refit": None}
        complete, stopped, interrupted = True, None, False
        try:
            self._run()
        except BudgetExhausted as exc:
            complete, stopped = False, f"stopped by the budget of {self.budget} new DEM runs: {exc}"
            self.log(f"diagnosis incomplete: {stopped}")
        except KeyboardInterrupt as exc:     # Ctrl-C or SIGTERM (lab.cluster.BatchInterrupted)
            complete, interrupted = False, True
            stopped = (f"interrupted during '{self.doing}', after {self.dem_runs} new DEM runs before that batch"
                       + (f" ({exc})" if str(exc) else "") + "; every finished run is in the run store, "
                       "and the same command resumes from it")
            self.log(f"diagnosis incomplete: {stopped}")
        diag = self._verdict(complete, stopped)
        diag.plan, diag.cached_runs = dict(self.planned), self.cached_runs
        projected = self._state.get("base_projection")
        if projected is not None:
            diag.base_projection = {"projected_error": projected["error"], "factors": projected["factors"],
                                    "held": self._state.get("factor_notes", {}), "point": projected["point"]}
        if not complete:
            diag.interrupted, diag.left_undone = interrupted, left_undone(self.planned, self.doing)
        self.log(f"verdict: {diag.verdict}; {diag.explanation[0]} ({diag.dem_runs} new DEM runs)")
        return diag

    def _run(self):
        s = self._state
        n = len(self.measurements)
        self.plan()
        if s["baseline"] is None:
            s["baseline"] = s["reference"] = self.model_comparison(self.project, self.factors, "baseline")
        base = s["baseline"]
        self.log(f"baseline: rms error {100 * base.error:.1f} %, {len(base.failing)} of {n} quantities fail; "
                 + "; ".join(base.findings))
        if not base.failing:
            s["cands"] = [Candidate((e,), list(get(e).free), evidence=["not screened: the base model fits"])
                          for e in self.effects]
            return
        pointed = {c["effect"] for c in base.candidates}
        names = list(self.project.free)
        point = {k: float(v) for k, v in self.factors.items()}
        r_given = self._rel(self.project, [point], "screen: the base on one packing")[0]
        J = self._jacobian(self.project, point, names, r_given, "screen: the base's Jacobian")
        refit, r_base = self.gauss_newton(self.project, point, names, r_given, J, "re-fit the base")
        moved = refit is not point
        if moved:
            s["base_refit"] = refit
            self.log(f"base re-fitted on one packing: rms error {100 * _rms(r_given):.1f} % -> "
                     f"{100 * _rms(r_base):.1f} % ({_fmt(refit)})")
        self.screen(refit, r_base, J, pointed)
        singles = [c for c in s["cands"] if c.screened_error is not None]
        pairs = self.pair_candidates(singles, refit, r_base, J) if self.pairs else []
        s["cands"] += pairs
        k_base = len(names)
        for c in s["cands"]:
            if c.screened_error is not None:
                c.score = penalised(c.screened_error, k_base + len(c.parameters), n)
        if self.confirm > 0 and self.check_steps > 0:
            # rank only after a cheap re-fit: the base, the best singles and the best pair are run
            # at their screened optimum and moved by quasi-Newton steps (one packing)
            refit2, r2 = self.check(None, refit, r_base, J, self.check_steps)
            if refit2 is not refit:
                how = ("its projection (the factors, then the closed-form scales from its runs)" if self.scaled_screen
                       else f"{self.check_steps} quasi-Newton step(s)")
                self.log(f"base re-tuned by {how}: rms error "
                         f"{100 * _rms(r_base):.1f} % -> {100 * _rms(r2):.1f} % on one packing ({_fmt(refit2)})")
                refit, r_base, moved, s["base_refit"] = refit2, r2, True, refit2
            for group in (lambda: self.to_check(singles), lambda: self.pair_to_check(singles, pairs)):
                for c in group():           # the pair is chosen once the singles have been checked
                    self.check(c, c.screened_point, r_base, J, self.check_steps)
                    c.score = penalised(c.checked_error, k_base + len(c.parameters), n)
                    self.log(f"checked {c.effect}: projected {100 * c.screened_error:.1f} %, "
                             f"{100 * c.checked_error:.1f} % run and re-tuned on one packing")
        if moved and self.confirm > 0:
            comp = self.model_comparison(self.project, refit, "confirm the re-fitted base")
            self.log(f"re-fitted base on the validation packings: rms error {100 * comp.error:.1f} %")
            if comp.error < s["reference"].error:
                s["reference"], s["reference_name"] = comp, "base re-fitted"
        # the screen's projection may say that the base, re-tuned further, fits better than any
        # effect (its optimum leaves the effect off): that base point is confirmed too
        off = [c for c in singles if c.screened_point and not self._on(c)]
        if off and self.confirm > 0:
            c = min(off, key=lambda c: c.screened_error)
            if c.screened_error < s["reference"].error:
                point = {k: v for k, v in c.screened_point.items() if k in self.screen_project.free}
                comp = self.model_comparison(self.screen_project, point, "confirm the base re-tuned by the screen")
                self.log(f"base re-tuned as the screen projects it: rms error {100 * comp.error:.1f} % "
                         "on the validation packings")
                if comp.error < s["reference"].error:
                    s["reference"], s["reference_name"], s["base_refit"] = comp, "base re-tuned by the screen", point
        ref_err = s["reference"].error
        if self.pair_first(singles, pairs):
            self.confirm_pairs(singles, pairs, ref_err, why="the checked pair outranks every checked single")
            if not any(c.explains for c in pairs):
                self.confirm_singles(singles, ref_err)
        else:
            self.confirm_singles(singles, ref_err)
            if self.confirm > 0 and not any(c.explains and not c.comparison.failing for c in singles) and pairs:
                self.confirm_pairs(singles, pairs, ref_err, why="no single effect fits every quantity")

    def pair_first(self, singles: list[Candidate], pairs: list[Candidate]) -> bool:
        """Whether the best checked pair, its extra parameters paid (the penalised score of its
        checked error), ranks above every checked single: it is then confirmed first."""
        checked_pairs = [c for c in pairs if c.checked_error is not None and self._on(c)]
        checked_singles = [c for c in singles if c.checked_error is not None]
        if self.confirm <= 0 or not checked_pairs or not checked_singles:
            return False
        return min(c.score for c in checked_pairs) < min(c.score for c in checked_singles)

    def confirm_singles(self, singles: list[Candidate], ref_err: float):
        """Confirm the ``confirm`` best singles that rank below the base and switch their effect on."""
        for c in sorted(singles, key=Candidate.rank_key)[: self.confirm]:
            if c.ranked_error < ref_err and c.response is not None and self._on(c):
                self.log(f"confirming {c.effect} ({'checked' if c.checked_error is not None else 'projected'} "
                         f"rms error {100 * c.ranked_error:.1f} %)")
                self.confirm_candidate(c)
                self._judge(c)

    def confirm_pairs(self, singles: list[Candidate], pairs: list[Candidate], ref_err: float, why: str):
        """Confirm the best pair (checked ones before those only projected; at most two tried),
        unless a confirmed single did better on the check or the budget cannot pay for it."""
        tried = 0
        best_single = min((c.checked_error for c in singles
                           if c.confirmed_error is not None and c.checked_error is not None), default=math.inf)
        checked_pairs = [c for c in pairs if c.checked_error is not None]
        for c in sorted(checked_pairs or pairs, key=Candidate.rank_key):     # run before projected only
            if tried >= 2 or (c.confirmed_error is not None and self._on(c, c.confirmed_point)):
                break                        # a pair that stayed a pair after its re-fit
            if c.checked_error is not None and c.checked_error >= best_single:
                continue                     # run on one packing, it does no better than a single
            if c.ranked_error < ref_err and self._on(c) and self.confirmation_cost(c) > self.budget - self.dem_runs:
                c.evidence.append(f"not confirmed: a confirmation needs up to {self.confirmation_cost(c)} new DEM "
                                  f"runs, {self.budget - self.dem_runs} left in the budget")
                self.log(f"the pair {c.effect} is not confirmed: {c.evidence[-1]}")
                break
            if c.ranked_error < ref_err and self._on(c):
                self.log(f"{why}: confirming the pair {c.effect} "
                         f"({'checked' if c.checked_error is not None else 'projected'} rms error "
                         f"{100 * c.ranked_error:.1f} %)")
                self.confirm_candidate(c)
                self._judge(c)
                tried += 1
                if self._on(c, c.confirmed_point):
                    break

    @staticmethod
    def _on(c: Candidate, point: dict | None = None) -> bool:
        """Whether ``point`` (default: the screen's optimum) switches every effect of the
        candidate on, i.e. moves one of its parameters more than ``ON`` of its range from 'off';
        nearer, it is the base model (or the other effect of a pair) again, re-tuned."""
        point = c.screened_point if point is None else point
        if not point:
            return False
        return all(any(abs(point[k] - get(e).value_at(0)[k]) > ON * (get(e).free[k][1] - get(e).free[k][0])
                       for k in get(e).free if k in point) for e in c.effects)

    def _judge(self, c: Candidate):
        """Earns its penalty / explains, in the one measure, against the best base version."""
        s = self._state
        n, k = len(self.measurements), len(self.project.free)
        ref = s["reference"]
        if c.confirmed_error is None:
            return
        c.score = penalised(c.confirmed_error, k + len(c.parameters), n)
        need = required_error(ref.error, len(c.parameters), n)
        off = [e for e in c.effects if not self._on(Candidate((e,), []), c.confirmed_point)]
        if off:
            c.earns_penalty = c.explains = False
            c.judgement = f"its re-fit switched {', '.join(off)} off: it is not this candidate that fits"
            return
        c.earns_penalty = c.confirmed_error < need
        fits = c.comparison is not None and not c.comparison.failing
        c.explains = bool(c.earns_penalty and (fits or c.confirmed_error <= EXPLAINS * ref.error))
        c.judgement = (
            f"rms error {100 * ref.error:.1f} % ({s['reference_name']}) -> {100 * c.confirmed_error:.1f} %; "
            f"{len(c.parameters)} more parameter(s) needed it below {100 * need:.1f} %: "
            + ("earns its penalty" if c.earns_penalty else "does not earn its penalty")
            + ("" if not c.earns_penalty else
               (", and explains the misfit" + (" (every |z| ≤ 2)" if fits else " (error at least halved)"))
               if c.explains else ", but explains only part of the misfit (error not halved, quantities still fail)"))

    def _verdict(self, complete: bool, stopped: str | None) -> Diagnosis:
        s = self._state
        n, k = len(self.measurements), len(self.project.free)
        cands = s["cands"]
        for c in cands:                      # every one against the final reference
            if c.confirmed_error is not None:
                self._judge(c)
        ranking = sorted(cands, key=lambda c: (c.confirmed_error is None, c.checked_error is None, c.score is None,
                                               c.score if c.score is not None else 0.0))
        confirmed = [c for c in ranking if c.confirmed_error is not None]
        base, ref = s["baseline"], s["reference"]
        missing, partial, words = None, [], []
        if base is None:
            verdict = "undecided"
            words.append("no verdict: the budget stopped the diagnosis before the baseline was run")
        elif not base.failing:
            verdict = "base_fits"
            words.append("the base fits: every measurement is matched within its uncertainty (|z| ≤ 2); "
                         "no effect is needed")
        elif any(c.explains for c in confirmed):
            verdict = "effect_missing"
            # one that fits every quantity within its uncertainty beats one that leaves some failing;
            # among those alike, the penalised score decides
            best = min((c for c in confirmed if c.explains),
                       key=lambda c: (bool(c.comparison is not None and c.comparison.failing), c.score))
            missing = best.effect
            words.append(f"missing: {best.effect}. Confirmed on the validation packings, the rms error falls "
                         f"from {100 * ref.error:.1f} % ({s['reference_name']}) to {100 * best.confirmed_error:.1f} %, "
                         f"below the {100 * required_error(ref.error, len(best.parameters), n):.1f} % that its "
                         f"{len(best.parameters)} extra parameter(s) require"
                         + (", and every quantity is matched within its uncertainty"
                            if not best.comparison.failing else
                            f"; {len(best.comparison.failing)} quantities still fail"))
        elif ref is not None and not ref.failing:
            verdict = "base_fits"
            words.append(f"the base fits once re-tuned ({s['reference_name']}: rms error {100 * ref.error:.1f} %, "
                         "every measurement within its uncertainty); no effect earns its place")
        elif confirmed:
            verdict = "unexplained"
            partial = [c.effect for c in sorted(confirmed, key=lambda c: c.confirmed_error)]
            words.append(f"the base does not fit ({100 * ref.error:.1f} %, {len(ref.failing)} of {n} quantities "
                         "fail) and nothing in the catalogue explains it. Best partial candidates: "
                         + "; ".join(f"{c.effect} {100 * c.confirmed_error:.1f} % "
                                     f"({'earns' if c.earns_penalty else 'does not earn'} its penalty: needs "
                                     f"< {100 * required_error(ref.error, len(c.parameters), n):.1f} %)"
                                     for c in sorted(confirmed, key=lambda c: c.confirmed_error)))
        else:
            verdict = "undecided" if (not complete or self.confirm == 0) else "unexplained"
            screened = sorted([c for c in cands if c.screened_error is not None], key=Candidate.rank_key)
            if verdict == "unexplained":
                words.append("the base does not fit and no candidate projects below the base's error: nothing in "
                             "the catalogue explains it")
            else:
                words.append("no verdict: no candidate was confirmed by DEM runs"
                             + (f" ({stopped})" if stopped else " (screen only)"))
            if screened:
                partial = [c.effect for c in screened[:3]]
                words.append("the screen's best: " + ", ".join(
                    f"{c.effect} ({100 * c.ranked_error:.1f} % "
                    f"{'checked on one packing' if c.checked_error is not None else 'projected'})"
                    for c in screened[:3]))
        if not complete:
            words.append(f"incomplete: {stopped}")
        for c in ranking:
            words.append(f"{c.effect}: " + "; ".join(c.evidence + ([c.judgement] if c.judgement else [])))
        return Diagnosis(verdict, base, ref, s["reference_name"], missing, ranking, self.dem_runs, self.budget,
                         complete, stopped, words, partial, n, k, s["base_refit"], self.warnings)


def phase_of(desc: str | None) -> str | None:
    """The plan's phase (a key of ``Diagnoser.plan``) a batch named ``desc`` belongs to."""
    if desc is None:
        return None
    if desc == "baseline":
        return "baseline"
    if desc.startswith(("screen: the base", "re-fit the base")):
        return "base re-fit (Jacobian, step)"
    if desc.startswith("screen:"):
        return "screen"
    if desc.startswith("check "):
        return "check"
    if desc in ("confirm the re-fitted base", "confirm the base re-tuned by the screen"):
        return "re-tuned base on the validation packings"
    return "confirmations"


def left_undone(plan: dict, doing: str | None) -> list[str]:
    """The phases of ``plan`` not finished when the batch ``doing`` stopped: its own phase and
    every later one that had runs planned (the whole plan if it stopped before any batch)."""
    phases = [p for p, runs in plan.items() if runs]
    here = phase_of(doing)
    if here is None:
        return phases
    if here not in plan:
        return [here]
    later = list(plan)[list(plan).index(here) + 1:]
    return [here] + [p for p in later if plan[p]]


def _curve(levels, shift):
    """An effect's screened response as a function of its level: linear through two levels,
    a monotone cubic (PCHIP) through more."""
    shift = np.nan_to_num(np.asarray(shift, dtype=float))
    if len(levels) == 2:
        return lambda th: shift[0] + (shift[1] - shift[0]) * th / levels[1]
    return PchipInterpolator(levels, shift, axis=0)


def _specimens(points: list) -> list[dict]:
    """Every specimen a comparison ran on: test, seed, spheres, porosity, bond coordination number."""
    out, seen = [], set()
    for p in points:
        for cond, run in p["runs"].items():
            if run is None or not getattr(run, "ok", False) or run.key in seen:
                continue
            seen.add(run.key)
            pr = run.properties
            out.append({"test": cond[0], "confining_pressure_MPa": cond[1] / 1e6, "seed": p["seed"],
                        "spheres": pr.get("n_particles"), "porosity": pr.get("porosity"),
                        "bond_coordination_number": bond_coordination_number(pr.get("n_bonds"),
                                                                             pr.get("n_particles"))})
    return out
