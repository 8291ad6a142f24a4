"""Which physical effect is missing?  Re-fit the base, screen every candidate around the
re-fitted base, check the best on the first validation packings, confirm them on all of them, judge
with one measure of fit (results.py: the rms relative error and its penalised score), explain
in words.  The parts live in their own modules: the screen (screen.py, linear_screen.py,
scaled_screen.py), the budget plan (plan.py), the re-fit steps (gauss_newton.py), the
results (results.py); this module runs them in order, top to bottom (``Diagnoser.run``).

1. Baseline: the given base model over the validation seeds -> residuals (compare.py).  If
   every |z| <= 2 the verdict is ``base_fits`` and no run is spent.  The budget plan
   (``plan``) is said before the first run and shrinks confirmations, then check steps, then
   checked candidates to fit.
2. Re-fit the base: finite differences of the base parameters (10 % of each range, one
   packing) give the Jacobian; a bounded Gauss-Newton step (a trust region in the range-
   normalised box) is run and kept if it lowers the error.  The candidates are screened
   around this re-fitted base, not around a base that may sit far from its own optimum.
3. Screen (one packing): each effect at three levels, projected with the base re-tuned; pairs
   projected from their single screens (no new run).  ``confirm_by="scaled"`` picks the
   scaled screen (closed-form scales and the base's factors, scaled_screen.py), every other
   way the linear one (PCHIP curves and a linear re-tune, linear_screen.py).
3b. Check, then rank: the projection only orders what to run (from a base far from its
   optimum it is 8-40x too optimistic).  The base, the best ``CHECKED`` singles and the pair
   of the two best checked singles are run at their screened optimum and re-tuned there by
   the screen's check, on the first ``rank_packings`` validation packings (their runs averaged;
   the scaled screen: one packing).  Candidates are ranked by the penalised score of
   this checked error, and a checked pair that outranks every checked single is confirmed
   first.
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
4b. Hold-out (``unseen_packings``, default the project's): the candidate that explains the misfit and the reference
   it was judged against are run on packings no step ran on (the next seeds after the
   validation ones).  There too it must earn its penalty and explain the misfit; else the next
   explaining candidate is tried.  A match fitted on a few small packings can be theirs, not
   the rock's (granite, session 12: 21.6 % on packings 1-2, 29.8 % on 3-4).
5. Verdict, one of three:
   - ``base_fits``: every measurement within its uncertainty, as given or once re-tuned (and
     no candidate explains more);
   - ``effect_missing``: a confirmed candidate (one effect or a pair) earns its penalty and
     explains the misfit (halves the error, ``EXPLAINS``, or leaves every |z| <= 2), on the
     validation packings and, unless ``unseen_packings`` is 0, on the hold-out's; of several,
     one that leaves every |z| <= 2 is named before one that leaves quantities failing, and the
     penalised score chooses among those alike;
   - ``unexplained``: the base does not fit and nothing in the catalogue explains it; the
     best partial candidates are listed (with those whose explanation did not hold on the
     unseen packings).
   ``undecided`` only when the budget (or ``confirm=0``) stopped the diagnosis before any
   confirmation; the diagnosis is then marked incomplete, never a traceback.
   An interrupt (Ctrl-C, SIGTERM) stops it the same way: the Diagnosis is marked incomplete
   and ``interrupted``, ``left_undone`` names the plan's phases not finished, and every
   finished run is in the run store (the same command resumes from it).
"""
from __future__ import annotations

import itertools
import math
from contextlib import contextmanager
from dataclasses import replace

import numpy as np

from yadecal.calibration.calibrate import BudgetExhausted, Calibrator
from yadecal.calibration.measurements import Measurements
from yadecal.calibration.project import Project
from yadecal.calibration.result import packings_words
from yadecal.diagnosis import CONFIRM_BY
from yadecal.diagnosis import gauss_newton
from yadecal.diagnosis.compare import Comparison, compare
from yadecal.diagnosis.effects import EFFECTS, apply_effects, get
from yadecal.diagnosis.linear_screen import LinearScreen, project_residual
from yadecal.diagnosis.plan import BudgetPlan, Costs, Effort, left_undone, phase_of
from yadecal.diagnosis.results import (VERDICTS, Candidate, Diagnosis, bic, not_ruled_out, penalised, required_error,
                                       specimens_of)
from yadecal.diagnosis.scaled_refit import ScaledRefit, with_free_stiffness_ratio
from yadecal.diagnosis.scaled_refit import fmt as _fmt, rms as _rms
from yadecal.diagnosis.scaled_screen import ScaledScreen
from yadecal.diagnosis.screen import LEVELS, start_from_singles
from yadecal.lab.laboratory import Laboratory
from yadecal.lab.parameters import MATERIAL
from yadecal.lab.specimen import disc_resolution

EXPLAINS = 0.5          # an explanation at least halves the error (or fits every quantity)
CHECKED = 3             # single candidates whose screened optimum is run and re-fitted before ranking
CHECK_STEPS = 2         # Gauss-Newton tries per checked candidate (one point = every test once)
# packings a check runs its points on (the first validation packings): one 300-sphere packing put
# grain shape's own truth at 18.7 % where three put it at 7.8 % (session 9)
RANK_PACKINGS = 2

# what callers import from here (workflows/, the CLI, report.py, twin.py, tests)
__all__ = ["Diagnoser", "Diagnosis", "Candidate", "VERDICTS", "penalised", "required_error", "bic",
           "left_undone", "phase_of"]


def holds_on_unseen(comp: Comparison, ref: Comparison, need: float) -> tuple[bool, str]:
    """Whether an explanation holds on the unseen packings, and why in words.  There it must
    earn its penalty (error below ``need``) and, with quantities still failing, halve the
    reference's error, as at the confirmation; and it must do so by more than one standard
    error of the difference (the two or three packings' own scatter, ``Comparison.error_se``):
    a pass by less than that is the packings' luck as much as the model's (the 150-sphere
    grain-shape twin passed by 0.01 points, session 13).  One unseen packing shows no
    scatter (``error_se`` None): then the margin is zero."""
    limit = need if not comp.failing else min(need, EXPLAINS * ref.error)
    if comp.error >= limit:
        return False, "the explanation does not hold"
    noise = math.hypot(comp.error_se or 0.0, (limit / ref.error if ref.error else 0.0) * (ref.error_se or 0.0))
    if limit - comp.error <= noise:
        return False, (f"the explanation does not hold: it passes by {100 * (limit - comp.error):.1f} points, "
                       f"within the packings' scatter ({100 * noise:.1f} points, one standard error)")
    return True, "the explanation holds"


class Diagnoser:
    """The diagnosis of one base model (``project`` at ``factors``) against ``measurements``:
    ``run()`` gives the Diagnosis; ``confirm_only`` confirms one given candidate.  ``budget``
    new DEM runs at most, ``confirm`` candidates confirmed by ``confirm_by``."""

    def __init__(self, lab: Laboratory, measurements: Measurements, project: Project, factors: dict,
                 effects=None, budget: int = 400, confirm: int = 2, confirm_by: str = "refit",
                 pairs: bool = True, progress: bool = True, log=print, confirm_from: dict | None = None,
                 refit_iterations: int = 1, hold_factors: tuple = (), rank_packings: int = RANK_PACKINGS,
                 unseen_packings: int | None = None, unseen_after: int = 0):
        if confirm_by not in CONFIRM_BY:
            raise ValueError(f"confirm_by = {confirm_by!r}; choose one of {', '.join(CONFIRM_BY)}")
        if int(rank_packings) != rank_packings or rank_packings < 1:
            raise ValueError(f"rank_packings = {rank_packings!r}: the packings a check runs on must be a whole "
                             "number, at least 1")
        # the hold-out's packings (4b): the project's setting unless given
        unseen_packings = project.unseen_packings if unseen_packings is None else unseen_packings
        if int(unseen_packings) != unseen_packings or unseen_packings < 0:
            raise ValueError(f"unseen_packings = {unseen_packings!r}: the hold-out's packings must be a whole "
                             "number, 0 (no hold-out) or more")
        self.unseen_packings = int(unseen_packings)
        self.base_held: list[str] = []      # base parameters two packings step opposite ways (base_jacobian)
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
        self.checked, self.check_steps, self.check_pair = CHECKED, CHECK_STEPS, True
        # the screen: scaled when the confirmation re-fits that way (its factors but those in
        # ``hold_factors`` free), else linear; the project it re-tunes the base in
        self.screener = ScaledScreen(self, hold_factors) if confirm_by == "scaled" else LinearScreen(self)
        self.screen_project = self.screener.project
        self.keys = [m.key for m in measurements]
        self.meas = np.array([m.value for m in measurements])
        self.seed = project.specimen.seed
        # the check's packings: the screen's and the next validation ones (never one not validated)
        self.rank_seeds = [self.seed + j for j in range(max(1, min(int(rank_packings), project.validation_seeds)))]
        # the hold-out's packings: the next ones after the validation packings and after
        # ``unseen_after`` (the last packing an earlier step, e.g. the base calibration, ran on)
        first = max(self.seed + project.validation_seeds, int(unseen_after) + 1)
        self.unseen_seeds = [first + j for j in range(self.unseen_packings)]
        self.holding_out = bool(self.unseen_seeds)     # False once the budget plan drops the hold-out
        self.warnings = []
        if any(c[0] == "brazilian" for c in measurements.conditions()):
            warning = disc_resolution(project.specimen)[1]
            if warning:
                self.warnings.append(warning)
                log(f"warning: {warning}")

    # -- the diagnosis, top to bottom --------------------------------------------------------
    def run(self, base: Comparison | None = None) -> Diagnosis:
        """The whole diagnosis (``base``: the baseline comparison if already run); a stop by the
        budget or an interrupt gives an incomplete Diagnosis, never a traceback."""
        self._state = {"baseline": base, "reference": base, "reference_name": "base as given",
                       "reference_at": (self.project, self.factors), "cands": [], "base_refit": None}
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
        # 1. baseline
        if s["baseline"] is None:
            s["baseline"] = s["reference"] = self.model_comparison(self.project, self.factors, "baseline")
            s["reference_at"] = (self.project, self.factors)
        base = s["baseline"]
        self.log(f"baseline: rms error {100 * base.error:.1f} %, {len(base.failing)} of {n} quantities fail; "
                 + "; ".join(base.findings))
        if not base.failing:
            s["cands"] = [Candidate((e,), list(get(e).free), evidence=["not screened: the base model fits"])
                          for e in self.effects]
            return
        pointed = {c["effect"] for c in base.candidates}
        # 2. re-fit the base (one packing; its Jacobian on the check's packings)
        names = list(self.project.free)
        point = {k: float(v) for k, v in self.factors.items()}
        r_given = self._rel(self.project, [point], "screen: the base on one packing")[0]
        J = self.base_jacobian(point, names, r_given)
        refit, r_base = self.gauss_newton(self.project, point, names, r_given, J, "re-fit the base",
                                          held=self.base_held)
        moved = refit is not point
        if moved:
            s["base_refit"] = refit
            self.log(f"base re-fitted on one packing: rms error {100 * _rms(r_given):.1f} % -> "
                     f"{100 * _rms(r_base):.1f} % ({_fmt(refit)})")
        # 3. screen the singles around the re-fitted base, project the pairs
        self.screen(refit, r_base, J, pointed)
        singles = [c for c in s["cands"] if c.screened_error is not None]
        pairs = self.pair_candidates(singles, refit, r_base, J) if self.pairs else []
        s["cands"] += pairs
        k_base = len(names)
        for c in s["cands"]:
            if c.screened_error is not None:
                c.score = penalised(c.screened_error, k_base + len(c.parameters), n)
        if self.confirm > 0 and self.check_steps > 0:
            # 3b. rank only after a cheap re-fit: the base, the best singles and the best pair are
            # run at their screened optimum and re-tuned by the screen's check (one packing)
            refit2, r2 = self.check(None, refit, r_base, J, self.check_steps)
            if refit2 is not refit:
                self.log(f"base re-tuned by {self.screener.check_words(self.check_steps)}: rms error "
                         f"{100 * _rms(r_base):.1f} % -> {100 * _rms(r2):.1f} % on one packing ({_fmt(refit2)})")
                refit, r_base, moved, s["base_refit"] = refit2, r2, True, refit2
            groups = [lambda: self.to_check(singles)]
            if self.check_pair:             # the pair is chosen once the singles have been checked
                groups.append(lambda: self.pair_to_check(singles, pairs))
            for group in groups:
                for c in group():
                    self.check(c, c.screened_point, r_base, J, self.check_steps)
                    c.score = penalised(c.checked_error, k_base + len(c.parameters), n)
                    self.log(f"checked {c.effect}: projected {100 * c.screened_error:.1f} %, "
                             f"{100 * c.checked_error:.1f} % run and re-tuned on {self.checked_on}")
        # 4. confirm the re-tuned base, then the best candidates (validation packings)
        if moved and self.confirm > 0:
            comp = self.model_comparison(self.project, refit, "confirm the re-fitted base")
            self.log(f"re-fitted base on the validation packings: rms error {100 * comp.error:.1f} %")
            if comp.error < s["reference"].error:
                self._new_reference(comp, "base re-fitted", self.project, refit)
        # the screen's projection may say that the base, re-tuned further, fits better than any
        # effect (its optimum leaves the effect off): that base point is confirmed too
        projected_off = s.get("projected_off", {})         # checked from a level, projected off
        off = [c for c in singles if c.screened_point and (c.effect in projected_off or not self._on(c))]
        if off and self.confirm > 0:
            c = min(off, key=lambda c: c.screened_error)
            if c.screened_error < s["reference"].error:
                projected = projected_off.get(c.effect, c.screened_point)
                point = {k: v for k, v in projected.items() if k in self.screen_project.free}
                comp = self.model_comparison(self.screen_project, point, "confirm the base re-tuned by the screen")
                self.log(f"base re-tuned as the screen projects it: rms error {100 * comp.error:.1f} % "
                         "on the validation packings")
                if comp.error < s["reference"].error:
                    self._new_reference(comp, "base re-tuned by the screen", self.screen_project, point)
                    s["base_refit"] = point
        ref_err = s["reference"].error
        if self.pair_first(singles, pairs):
            self.confirm_pairs(singles, pairs, ref_err, why="the checked pair outranks every checked single")
            if not any(c.explains for c in pairs):
                self.confirm_singles(singles, ref_err)
        else:
            self.confirm_singles(singles, ref_err)
            if self.confirm > 0 and not any(c.explains and not c.comparison.failing for c in singles) and pairs:
                self.confirm_pairs(singles, pairs, ref_err, why="no single effect fits every quantity")
        # 4b. the explanation on packings no step ran on
        self.hold_out()

    # -- the budget plan (plan.py) -----------------------------------------------------------
    @property
    def costs(self) -> Costs:
        """The counts the plan's phases and a confirmation's runs are made of (plan.Costs)."""
        return Costs.of(self.measurements, self.project, self.confirm_by, self.refit_iterations,
                        self.unseen_packings)

    def plan(self) -> dict:
        """New DEM runs per phase at most (a point = every test once; the validation seeds for
        every comparison), said before the screen; ``confirm``, ``check_steps`` and ``checked``
        shrunk to fit the budget (plan.py)."""
        costs = self.costs
        screened = [e for e in self.effects if self.applicable(e)[0]]
        pairs = self.pairs and any(self.identifiable(len(get(a).free) + len(get(b).free))
                                   for a, b in itertools.combinations(screened, 2))
        budget_plan = BudgetPlan(costs, self.screener, pairs, len(screened),
                                 max([len(get(e).free) for e in screened], default=1),
                                 self._state["baseline"] is None, self._scaled_base_runs(),
                                 max([self.screener.effect_points(get(e)) for e in screened], default=1))
        effort = Effort(self.confirm, self.checked, self.check_steps, self.check_pair, self.holding_out)
        plan, shrunk = budget_plan.fit(effort, self.budget - self.dem_runs)
        self.confirm, self.checked, self.check_steps = effort.confirm, effort.checked, effort.check_steps
        self.check_pair, self.holding_out = effort.check_pair, effort.hold_out
        self.log(f"diagnosis plan ({self.budget} new DEM runs, {costs.tests} tests per point, "
                 f"{costs.validation_seeds} validation packings): "
                 + ", ".join(f"{p} {r}" for p, r in plan.items()) + f"; {sum(plan.values())} at most"
                 + (f"; shrunk to fit: {shrunk[-1]}" if shrunk else ""))
        self.planned = plan
        return plan

    def confirmation_cost(self, c: Candidate) -> int:
        """New DEM runs one confirmation needs at most (the plan's rule)."""
        return self.costs.confirmation(len(c.parameters), self.refitted(c)) + self._scaled_base_runs()

    def refitted(self, c: Candidate) -> bool:
        """Whether the check already re-fitted ``c`` (the linear screen's check is a re-fit)."""
        return self.screener.refits and c.checked_error is not None

    def _scaled_base_runs(self) -> int:
        """The base's scaled re-fit and its comparison, paid once with the first scaled confirmation."""
        return 0 if self._state.get("scaled_base_done") else self.costs.scaled_base()

    # -- the screen (screen.py, linear_screen.py, scaled_screen.py) --------------------------
    def applicable(self, name: str) -> tuple[bool, str]:
        """Whether the effect ``name`` can be screened on these measurements and this model, and why not."""
        e = get(name)
        if e.needs_joint_dip and not any(m.joint_dip is not None for m in self.measurements):
            return False, "no joint orientation (joint_dip_deg) in the measurements"
        if e.model and e.model != self.project.model and name != "joint_set":
            return False, f"needs the {e.model} model"
        if set(e.free) & set(self.project.free):
            return False, "its parameter is already calibrated"
        if not self.identifiable(len(e.free)):
            return False, self.too_many(len(e.free))
        return True, ""

    def identifiable(self, effect_parameters: int) -> bool:
        """Whether the base's free parameters and that many more are no more than the measured
        quantities: beyond, a re-fit can match anything (session 3: four quantities cannot carry
        five parameters), and a candidate's lower error is no evidence."""
        return len(self.project.free) + effect_parameters <= len(self.measurements)

    def too_many(self, effect_parameters: int) -> str:
        return (f"its {effect_parameters} parameter(s) and the base's {len(self.project.free)} exceed the "
                f"{len(self.measurements)} measured quantities")

    def screen(self, base_point: dict, r_base: np.ndarray, J: np.ndarray, pointed: set) -> list[Candidate]:
        """Every effect screened around ``base_point`` (the screen's ``screen_singles``)."""
        return self.screener.screen_singles(base_point, r_base, J, pointed)

    def pair_candidates(self, singles: list[Candidate], base_point, r_base, J) -> list[Candidate]:
        """Every pair projected from its single screens (the screen's ``project_pairs``), but
        those with more parameters than the measurements can carry (``identifiable``)."""
        pairs = self.screener.project_pairs(singles, base_point, r_base, J)
        kept = [c for c in pairs if self.identifiable(len(c.parameters))]
        if len(kept) < len(pairs):
            self.log(f"{len(pairs) - len(kept)} pair(s) not ranked: their parameters and the base's "
                     f"{len(self.project.free)} exceed the {len(self.measurements)} measured quantities")
        return kept

    project_residual = staticmethod(project_residual)       # the linear projection (linear_screen.py)

    # -- the check: rank only after a cheap re-fit -------------------------------------------
    def to_check(self, singles: list[Candidate]) -> list[Candidate]:
        """The ``checked`` singles to run: the best by projected score whose optimum switches it
        on, then those compare's symptoms point at, in turns: one the projection left off (a
        linear projection of a response as nonlinear as bonds across gaps, UCS x7 at the top
        level, cannot rank what it switches off; those are ordered by, and checked from, the
        screen level their runs at closed-form scales predict best), then the next by projected
        score; then the rest by projected score."""
        screened = [c for c in singles if c.response is not None]
        on = sorted([c for c in screened if self._on(c)], key=lambda c: c.score)
        off = [c for c in screened if not self._on(c) and c.pointed_at]
        starts = {c.effect: self.screener.level_start(c) for c in off}   # from the run store
        n, k = len(self.measurements), len(self.project.free)
        off.sort(key=lambda c: (starts[c.effect] is None,
                                penalised(starts[c.effect][1], k + len(c.parameters), n) if starts[c.effect] else 0))
        pointed = [c for c in on[1:] if c.pointed_at]
        # the two predictions take turns: the projection's next favourite, and the next of those
        # it left off (a projected 5.3 % grain shape waited behind two left-off effects at 300
        # spheres, and was never checked)
        turns = [c for pair in itertools.zip_longest(off, pointed) for c in pair if c is not None]
        order = on[:1] + turns + [c for c in on[1:] if not c.pointed_at]
        picked = order[: self.checked]
        for c in picked:
            if c in off:
                self._state.setdefault("projected_off", {})[c.effect] = c.screened_point
                start = starts[c.effect]
                if start is None:
                    c.screened_point = {**c.screened_point, **get(c.effects[0]).value_at(LEVELS[0])}
                    c.thetas = [LEVELS[0]]
                    where = f"its first screen level ({_fmt(get(c.effects[0]).value_at(LEVELS[0]))})"
                else:
                    c.screened_point, c.thetas = dict(start[0]), [start[2]]
                    where = (f"its screen level {_fmt(get(c.effects[0]).value_at(start[2]))} at the scales "
                             f"its runs call for ({100 * start[1]:.1f} % predicted)")
                c.evidence.append(f"its projection left it off but compare points at it: checked from {where}")
        return picked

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
            for c in picked:
                self.screener.ready_pair(c, singles)
            return picked
        if not self._on(pick):
            # the pair's projection switched one effect off: start it where the two were checked
            start_from_singles(pick, a, b, self.project.free)
            pick.evidence.append("its projection left one effect off: checked from the two singles' checked points")
        self.screener.ready_pair(pick, singles)
        return [pick]

    def check(self, c: Candidate | None, base_point: dict, r_base: np.ndarray, J: np.ndarray,
              steps: int = CHECK_STEPS) -> tuple[dict, np.ndarray]:
        """Run the screen's optimum of ``c`` (None: the base re-tuned, no effect) on the screen
        packing and re-tune it there (the screen's ``check``); the best point and its residual."""
        return self.screener.check(c, base_point, r_base, J, steps)

    # -- confirmation ------------------------------------------------------------------------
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
        """Confirm the best checked pair (at most two tried), unless a confirmed single did better
        on the check or the budget cannot pay for it."""
        tried = 0
        best_single = min((c.checked_error for c in singles
                           if c.confirmed_error is not None and c.checked_error is not None), default=math.inf)
        # only a pair the check ran: a projection alone is 8-40x too optimistic, and confirming one
        # costs a full re-fit (the 500-sphere range twin: unbonded + heterogeneity, projected 14.1 %)
        checked_pairs = [c for c in pairs if c.checked_error is not None]
        if not checked_pairs:
            for c in sorted([c for c in pairs if self._on(c)], key=Candidate.rank_key)[:1]:
                c.evidence.append("not confirmed: never checked (a projection alone does not rank a pair)")
        for c in sorted(checked_pairs, key=Candidate.rank_key):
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

    def confirm_candidate(self, c: Candidate):
        proj = apply_effects(self.project, c.effects)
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
        elif self.confirm_by == "refit" and self.refitted(c):
            point, how = c.screened_point, "re-fitted by the check"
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
        alone = ", ".join(f"{100 * e:.1f} % on packing {k}" for k, e in sorted(comp.per_packing.items()))
        c.evidence.append(f"confirmed {how} on {self.project.validation_seeds} validation packings "
                          f"({_fmt(point)}): rms error {100 * comp.error:.1f} %"
                          + (f" ({alone} alone)" if len(comp.per_packing) > 1 else "")
                          + f", {len(comp.failing)} of {len(comp.rows)} quantities fail")
        if self.confirm_by != "recalibration":
            self.switched_off(c)

    def refit(self, c: Candidate) -> dict:
        """A Gauss-Newton step on every parameter (base and effect) from the screen's optimum."""
        proj = apply_effects(self.project, c.effects)
        names = list(proj.free)
        start = dict(c.screened_point)
        r0 = self._rel(proj, [start], f"refit {c.effect}: start")[0]
        J = self._jacobian(proj, start, names, r0, f"refit {c.effect}: Jacobian")
        point, r = self.gauss_newton(proj, start, names, r0, J, f"refit {c.effect}: step")
        c.evidence.append(f"re-fitted on one packing: rms error {100 * _rms(r0):.1f} % at the screen's "
                          f"optimum, {100 * _rms(r):.1f} % after a Gauss-Newton step on "
                          f"{len(names)} parameters")
        return point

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
            self._new_reference(comp, "base re-fitted by the scaled method", proj, point)
            s["base_refit"] = point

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
            self._new_reference(comp, f"base at the re-fitted point of {c.effect}", self.project, point)
            s["base_refit"] = point
            self.log(f"the base at {c.effect}'s re-fitted point, effect off: rms error {100 * comp.error:.1f} % "
                     "(the new reference)")

    def _new_reference(self, comp: Comparison, name: str, project: Project, point: dict):
        """The best base version so far: its comparison, its name, and where it runs (the hold-out
        runs it again on other packings)."""
        self._state.update(reference=comp, reference_name=name, reference_at=(project, point))

    def hold_out(self):
        """4b: the explaining candidates, in the verdict's order, on the unseen packings with the
        reference beside them, until one explains the misfit there too."""
        s = self._state
        if not self.unseen_seeds or not self.holding_out or self.confirm < 1:
            return
        for c in s["cands"]:
            self._judge(c)                   # against the final reference
        where = self.unseen_words
        for c in sorted((c for c in s["cands"] if c.confirmed_error is not None and c.explains),
                        key=self._verdict_key):
            if s.get("reference_unseen") is None:
                project, point = s["reference_at"]
                s["reference_unseen"] = self.model_comparison(project, point, f"unseen packings: {s['reference_name']}",
                                                              seeds=self.unseen_seeds)
            ref = s["reference_unseen"]
            comp = self.model_comparison(self._confirmed_project(c), c.confirmed_point,
                                         f"unseen packings: {c.effect}", seeds=self.unseen_seeds)
            need = required_error(ref.error, len(c.parameters), len(self.measurements))
            c.unseen_comparison, c.unseen_reference_error = comp, ref.error
            c.holds_unseen, words = holds_on_unseen(comp, ref, need)
            c.unseen_judgement = words
            c.evidence.append(f"on {where}, which no step before ran on: rms error {100 * comp.error:.1f} % "
                              f"({s['reference_name']} {100 * ref.error:.1f} %, needs < {100 * need:.1f} %), "
                              f"{len(comp.failing)} of {len(comp.rows)} quantities fail: {words}")
            self.log(f"{c.effect} on {where}: rms error {100 * comp.error:.1f} % against {100 * ref.error:.1f} % "
                     f"({s['reference_name']}): {words}")
            if c.holds_unseen:
                break

    def _confirmed_project(self, c: Candidate) -> Project:
        """The project a candidate's confirmed point belongs to (the scaled re-fit frees kn/ks)."""
        proj = apply_effects(self.project, c.effects)
        return with_free_stiffness_ratio(proj, self.measurements) if self.confirm_by == "scaled" else proj

    @staticmethod
    def _verdict_key(c: Candidate):
        """Of the explaining candidates: one that fits every quantity first, then the penalised score."""
        return bool(c.comparison is not None and c.comparison.failing), c.score

    def _no_hold_out_reason(self) -> str:
        if not self.unseen_seeds:
            return "no hold-out asked"
        if not self.holding_out:
            return "the budget plan dropped it to keep the check's steps; a larger --budget runs it"
        return "the budget stopped it first"

    @property
    def unseen_words(self) -> str:
        return packings_words(self.unseen_seeds)

    # -- judgement and verdict ---------------------------------------------------------------
    @staticmethod
    def _on(c: Candidate, point: dict | None = None) -> bool:
        """Whether ``point`` (default: the screen's optimum) switches every effect of the
        candidate on, i.e. moves one of its parameters more than its ``on_fraction`` (``ON``
        unless the catalogue says otherwise) of its range from 'off'; nearer, it is the base
        model (or the other effect of a pair) again, re-tuned."""
        point = c.screened_point if point is None else point
        if not point:
            return False
        return all(any(abs(point[k] - get(e).value_at(0)[k]) > get(e).on_fraction * (get(e).free[k][1] - get(e).free[k][0])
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
        missing, partial, words, alternatives = None, [], [], []
        if base is None:
            verdict = "undecided"
            words.append("no verdict: the budget stopped the diagnosis before the baseline was run")
        elif not base.failing:
            verdict = "base_fits"
            words.append("the base fits: every measurement is matched within its uncertainty (|z| ≤ 2); "
                         "no effect is needed")
        elif any(c.explains and c.holds_unseen is not False for c in confirmed):
            verdict = "effect_missing"
            # one that fits every quantity within its uncertainty beats one that leaves some failing;
            # among those alike, the penalised score decides (_verdict_key); one whose explanation
            # did not hold on the unseen packings is not named
            best = min((c for c in confirmed if c.explains and c.holds_unseen is not False), key=self._verdict_key)
            missing = best.effect
            words.append(f"missing: {best.effect}. Confirmed on the validation packings, the rms error falls "
                         f"from {100 * ref.error:.1f} % ({s['reference_name']}) to {100 * best.confirmed_error:.1f} %, "
                         f"below the {100 * required_error(ref.error, len(best.parameters), n):.1f} % that its "
                         f"{len(best.parameters)} extra parameter(s) require"
                         + (", and every quantity is matched within its uncertainty"
                            if not best.comparison.failing else
                            f"; {len(best.comparison.failing)} quantities still fail")
                         + (f". On {self.unseen_words}, which no step before ran on, it reads "
                            f"{100 * best.unseen_error:.1f} % against {100 * best.unseen_reference_error:.1f} % "
                            f"({s['reference_name']}): the explanation holds" if best.holds_unseen else
                            f". Not run on unseen packings ({self._no_hold_out_reason()})"))
            close, unchecked, spread = not_ruled_out(best, cands)
            alternatives = [c.effect for c in close + unchecked]
            if alternatives:
                # the spread is the reason only for those checked; one never checked is simply untested
                why = (f" — the named candidate checked {100 * best.checked_error:.1f} % on {self.checked_on} "
                       f"and {100 * best.confirmed_error:.1f} % on the validation packings, so the check does not "
                       f"resolve {100 * spread:.1f} points; these measurements do not tell them apart") if close else ""
                words.append(
                    "not ruled out: " + "; ".join(
                        [f"{c.effect} (checked {100 * c.checked_error:.1f} % on {self.checked_on})" for c in close]
                        + [f"{c.effect} (compare pointed at it; not run past its screen)" for c in unchecked]) + why)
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
                                     + (f"on the validation packings but {100 * c.unseen_error:.1f} % on "
                                        f"{self.unseen_words} against {100 * c.unseen_reference_error:.1f} % "
                                        f"({c.unseen_judgement})"
                                        if c.holds_unseen is False else
                                        f"({'earns' if c.earns_penalty else 'does not earn'} its penalty: needs "
                                        f"< {100 * required_error(ref.error, len(c.parameters), n):.1f} %)")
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
                    f"{'checked on ' + self.checked_on if c.checked_error is not None else 'projected'})"
                    for c in screened[:3]))
        if not complete:
            words.append(f"incomplete: {stopped}")
        for c in ranking:
            words.append(f"{c.effect}: " + "; ".join(c.evidence + ([c.judgement] if c.judgement else [])))
        diag = Diagnosis(verdict, base, ref, s["reference_name"], missing, ranking, self.dem_runs, self.budget,
                         complete, stopped, words, partial, n, k, s["base_refit"], self.warnings)
        diag.not_ruled_out = alternatives if verdict == "effect_missing" else []
        diag.checked_on = self.checked_on
        diag.unseen_packings = list(self.unseen_seeds)
        return diag

    # -- one candidate without a screen ------------------------------------------------------
    def confirm_only(self, effects: tuple) -> Diagnosis:
        """Confirm one candidate without a screen: the baseline, then the candidate re-fitted from
        its ``confirm_from`` start (with the base re-fitted as hard, and the switched-off control),
        judged and given a verdict like any confirmed candidate.  For a candidate an exploration
        found (e.g. ``workflows/granite_explore.py``) where the screen around a poor base cannot."""
        c = Candidate(tuple(effects), [k for e in effects for k in get(e).free])
        if c.effect not in self.confirm_from:
            raise ValueError(f"confirm_only needs a start point for {c.effect} (confirm_from)")
        self._state = {"baseline": None, "reference": None, "reference_name": "base as given",
                       "reference_at": (self.project, self.factors), "cands": [c], "base_refit": None}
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
            self.hold_out()
        except BudgetExhausted as exc:
            complete, stopped = False, f"stopped by the budget of {self.budget} new DEM runs: {exc}"
            self.log(f"diagnosis incomplete: {stopped}")
        return self._verdict(complete, stopped)

    # -- DEM evaluation, always within the budget --------------------------------------------
    def _calibrator(self, project: Project) -> Calibrator:
        return Calibrator(self.lab, project, self.measurements, progress=self.progress, log=lambda s: None)

    @contextmanager
    def _batch(self, project: Project, desc: str):
        """A Calibrator for the batch ``desc`` (a stop says where); its new runs and those read
        from the store are counted however the batch ends."""
        cal = self._calibrator(project)
        self.doing = desc
        try:
            yield cal
        finally:
            self.dem_runs += cal.dem_runs
            self.cached_runs += cal.cached_runs

    def _rel(self, project: Project, points: list, desc: str, seed: int | None = None) -> list[np.ndarray]:
        """Relative residual per point on one packing (default the screen's); NaN where a run failed."""
        seed = self.seed if seed is None else seed
        with self._batch(project, desc) as cal:
            out, _ = cal.evaluate([(p, seed) for p in points], desc, self.budget - self.dem_runs)
        return [(np.array([r[k] for k in self.keys], dtype=float) - self.meas) / np.abs(self.meas) for r in out]

    def model_comparison(self, project: Project, factors: dict, desc: str, seeds: list | None = None) -> Comparison:
        """``factors`` on the validation packings (or on ``seeds``, every test on each),
        compared with the measurements."""
        with self._batch(project, desc) as cal:
            plan = cal.plan_on(seeds) if seeds else None
            mean, std, _ = cal.seed_statistics(factors, desc, self.budget - self.dem_runs, plan=plan)
        comp = compare(self.measurements, mean, std, by_packing=cal.responses_by_packing(factors, seeds))
        comp.specimens = specimens_of(cal.points)
        return comp

    def _runs(self, project: Project, points: list, desc: str, seed: int | None = None) -> list[dict]:
        """The runs ({condition: RunResult}) of every point on one packing (default the screen's),
        in the budget."""
        seed = self.seed if seed is None else seed
        return self._runs_at(project, [(p, seed) for p in points], desc)

    def _runs_on_packings(self, project: Project, point: dict, desc: str, seeds: list) -> list[dict]:
        """The runs of one point on each of ``seeds``, in one batch (the engines share it), in the budget."""
        return self._runs_at(project, [(point, s) for s in seeds], desc)

    def _runs_at(self, project: Project, pairs: list, desc: str) -> list[dict]:
        """The runs of every (point, packing) pair, in one batch, in the budget."""
        with self._batch(project, desc) as cal:
            cal.evaluate(pairs, desc, self.budget - self.dem_runs)
        return [cal.runs_of(p, s) for p, s in pairs]

    @property
    def checked_on(self) -> str:
        """Where a check runs, in words: 'one packing' or 'packings 1–2'."""
        seeds = self.screener.check_seeds()
        return "one packing" if len(seeds) == 1 else f"packings {seeds[0]}–{seeds[-1]}"

    def _jacobian(self, project: Project, point: dict, names: list, r0: np.ndarray, desc: str,
                  seed: int | None = None) -> np.ndarray:
        """d(relative residual) / d(normalised parameter) on one packing, default the screen's
        (gauss_newton.jacobian)."""
        return gauss_newton.jacobian(lambda pr, pts, ds: self._rel(pr, pts, ds, seed), project, point, names, r0, desc)

    def base_jacobian(self, point: dict, names: list, r_screen: np.ndarray) -> np.ndarray:
        """The base's Jacobian at ``point``: the same differences on each of the check's packings
        (the screen's first, whose residual is ``r_screen``), their mean, and the parameters that
        two packings' Jacobians would step opposite ways from ``r_screen`` kept in ``base_held``
        (``gauss_newton.agreed_jacobian``); the re-fit's step and the screen's projections leave
        those where they are (session 18; until then one packing's differences: at the 500-sphere
        range twin's base its friction column stepped the friction -0.01 of its range and the
        other packing's +0.19, session 16).  Said in the log; one packing holds nothing."""
        seeds = self.screener.check_seeds()
        r_on = [r_screen] + [self._rel(self.project, [point], "screen: the base on the check's packings", seed=s)[0]
                             for s in seeds[1:]]
        Js = [self._jacobian(self.project, point, names, r, "screen: the base's Jacobian", seed=s)
              for s, r in zip(seeds, r_on)]
        J, held, least = gauss_newton.agreed_jacobian(Js, r_screen, gauss_newton.coordinates(self.project, point, names))
        self.base_held = [names[j] for j in held]
        if len(Js) > 1:
            self.log(f"the base's Jacobian on {self.checked_on} (the packings' columns' cosines "
                     + ", ".join(f"{n} {c:+.2f}" for n, c in zip(names, least)) + ")"
                     + (f": {', '.join(self.base_held)} held (its packings step it opposite ways)" if held else ""))
        return J

    def gauss_newton(self, project: Project, point: dict, names: list, r0: np.ndarray, J: np.ndarray,
                     desc: str, held=()) -> tuple[dict, np.ndarray]:
        """One bounded Gauss-Newton step on one packing (gauss_newton.gauss_newton), the parameters
        ``held`` (names) not moved; the better point."""
        return gauss_newton.gauss_newton(self._rel, project, point, names, r0, J, desc,
                                         held=[names.index(n) for n in held if n in names])
