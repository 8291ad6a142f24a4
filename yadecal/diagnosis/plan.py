"""The budget plan of a diagnosis: the new DEM runs each phase needs at most, said before the
first run and shrunk to fit the budget; and, when a diagnosis stops, the phases left undone.

A point is every test once on one packing; a comparison runs every test on each validation
packing; the hold-out runs the reference and the explaining candidates on packings no other
phase runs on.  What does not fit the budget is shrunk, in this order: fewer candidates confirmed
(down to one: the check ranks by real runs), no pair checked, no hold-out, fewer steps in each
check, fewer candidates checked.  The hold-out goes before the check's second step: a
hold-out cannot mend a wrong ranking, and the check's tries can (at 500 spheres one try left a
hidden interaction range unexplained, session 9, and two found it, session 10).
"""
from __future__ import annotations

from dataclasses import dataclass

from yadecal.diagnosis.scaled_refit import with_free_stiffness_ratio
from yadecal.diagnosis.screen import LEVELS, Screen


@dataclass(frozen=True)
class Costs:
    """The counts the phases' runs are made of, and the runs of one confirmation."""
    tests: int                  # tests per point
    validation_seeds: int
    base_parameters: int        # the base's free parameters
    confirm_by: str
    refit_iterations: int       # Gauss-Newton iterations of a scaled re-fit
    scaled_base_factors: int    # the base's dimensionless factors in a scaled re-fit (kn/ks freed when nu is measured)
    unseen_packings: int = 0    # packings of the hold-out, which no other phase runs on

    @classmethod
    def of(cls, measurements, project, confirm_by: str, refit_iterations: int, unseen_packings: int = 0) -> Costs:
        return cls(len(measurements.conditions()), project.validation_seeds, len(project.free), confirm_by,
                   refit_iterations, len(with_free_stiffness_ratio(project, measurements).free) - 2,
                   unseen_packings)

    def hold_out(self, confirm: int) -> int:
        """At most: the reference and up to ``confirm`` explaining candidates, each on every
        unseen packing."""
        return (1 + confirm) * self.unseen_packings * self.tests if confirm and self.unseen_packings else 0

    def confirmation(self, effect_parameters: int, refitted: bool = False) -> int:
        """At most: the re-fit of a candidate with that many effect parameters, its comparison on
        the validation packings and the switched-off control.  A point is every test once.  A
        candidate the check already re-fitted (``refitted``) needs only the two comparisons."""
        tests, v = self.tests, self.validation_seeds
        if refitted and self.confirm_by == "refit":
            refit = 0
        elif self.confirm_by == "refit":           # start, Jacobian, step (and one retry)
            refit = 1 + self.base_parameters + effect_parameters + 2
        elif self.confirm_by == "scaled":
            refit = self.scaled_points(effect_parameters)
        else:                                    # screened_optimum; recalibration has its own budget
            refit = 0
        return refit * tests + 2 * v * tests

    def scaled_points(self, effect_parameters: int) -> int:
        """Points a scaled re-fit runs at most (scaled_refit.ScaledRefit.run): the start, the
        closed-form scales, then per iteration one point per dimensionless factor and up to three
        trust-region steps.  The factors: the free parameters but the two scales (kn/ks freed
        when nu is measured), plus the effect's."""
        factors = self.scaled_base_factors + effect_parameters
        return 2 + self.refit_iterations * (factors + 3)

    def scaled_base(self) -> int:
        """The base's scaled re-fit and its comparison (confirm_by "scaled" only), paid once."""
        if self.confirm_by != "scaled":
            return 0
        return self.scaled_points(0) * self.tests + self.validation_seeds * self.tests


@dataclass
class Effort:
    """What the diagnosis spends its runs on, the part a budget may shrink."""
    confirm: int                # candidates confirmed
    checked: int                # single candidates checked before ranking
    check_steps: int            # steps (tries) per check
    check_pair: bool = True     # the best pair is checked too
    hold_out: bool = True       # the hold-out on the unseen packings is run

    def shrink(self) -> bool:
        """One less, in the plan's order; False when nothing is left to shrink."""
        if self.confirm > 1:
            self.confirm -= 1
        elif self.check_pair:
            self.check_pair = False
        elif self.hold_out:
            self.hold_out = False
        elif self.check_steps > 1:
            self.check_steps -= 1
        elif self.checked > 1:
            self.checked -= 1
        else:
            return False
        return True

    def __str__(self) -> str:
        return (f"{self.checked} checked with {self.check_steps} step(s)"
                + ("" if self.check_pair else ", no pair checked") + f", {self.confirm} confirmed"
                + ("" if self.hold_out else ", no hold-out"))


@dataclass
class BudgetPlan:
    """The phases of one diagnosis and what they cost, for a given ``Effort``."""
    costs: Costs
    screen: Screen              # what its check and the base's factors cost
    pairs: bool
    screened: int               # effects that are screened (applicable)
    largest_effect: int         # parameters of the largest screened effect
    baseline_to_run: bool
    scaled_base_runs: int       # the base's scaled re-fit, while not yet paid
    check_effect_points: int    # a checked single's own part at most (Screen.effect_points)

    def phases(self, effort: Effort) -> dict:
        """New DEM runs per phase at most."""
        tests, v = self.costs.tests, self.costs.validation_seeds
        return {"baseline": v * tests if self.baseline_to_run else 0,
                # the start, one difference per parameter on each check packing (the start on the
                # others is a baseline run), the step and one retry
                "base re-fit (Jacobian, step)": (1 + len(self.screen.check_seeds()) * self.costs.base_parameters
                                                 + 2) * tests,
                "screen": (len(LEVELS) * self.screened + self.screen.factor_points()) * tests,
                "check": (self.screen.check_points(min(effort.checked, self.screened), effort.check_steps,
                                                   self.pairs and effort.check_pair, self.costs.base_parameters,
                                                   self.check_effect_points) * tests
                          if effort.confirm else 0),
                "re-tuned base on the validation packings": 2 * v * tests if effort.confirm else 0,
                "confirmations": effort.confirm * self.costs.confirmation(self.largest_effect, self.screen.refits)
                                 + self.scaled_base_runs,
                "unseen packings": self.costs.hold_out(effort.confirm) if effort.hold_out else 0}

    def fit(self, effort: Effort, left: int) -> tuple[dict, list[str]]:
        """The phases once ``effort`` is shrunk (in place) to fit ``left`` runs, and each shrink said."""
        shrunk = []
        while sum(self.phases(effort).values()) > left and effort.shrink():
            shrunk.append(str(effort))
        return self.phases(effort), shrunk


def phase_of(desc: str | None) -> str | None:
    """The plan's phase (a key of ``BudgetPlan.phases``) a batch named ``desc`` belongs to."""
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
    if desc.startswith("unseen packings"):
        return "unseen packings"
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
