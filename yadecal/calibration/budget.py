"""A DEM-run budget as a plan: how many runs each phase of a calibration (or diagnosis) may
spend, said before the first run, and the stops that end a command with one sentence.

>>> plan = calibration_plan(120, tests=3, design_points=7, validation_seeds=3, pilot=True)
>>> print(plan.describe())                                   # doctest: +SKIP

A phase that does not fit what is left is shrunk by its owner (a smaller design, fewer
seeds), never refused; the plan only says what is expected.
"""
from __future__ import annotations

from dataclasses import dataclass, field


class BudgetExhausted(RuntimeError):
    """The next batch of DEM runs does not fit what is left of the budget."""


class CalibrationStopped(RuntimeError):
    """A foreseeable stop (budget spent, no valid run, every seed failed) before any
    validated point: ``calibration`` holds what was computed, ``sentence`` says why."""

    def __init__(self, sentence: str, calibration=None):
        super().__init__(sentence)
        self.sentence, self.calibration = sentence, calibration


@dataclass
class Phase:
    name: str
    runs: int
    detail: str = ""


@dataclass
class BudgetPlan:
    budget: int
    phases: list = field(default_factory=list)

    def add(self, name: str, runs: int, detail: str = "") -> "BudgetPlan":
        self.phases.append(Phase(name, int(max(0, runs)), detail))
        return self

    @property
    def planned(self) -> int:
        return sum(p.runs for p in self.phases)

    @property
    def reserve(self) -> int:
        return self.budget - self.planned

    def runs_of(self, name: str) -> int:
        return sum(p.runs for p in self.phases if p.name == name)

    def describe(self) -> str:
        parts = [f"{p.name} {p.runs}" + (f" ({p.detail})" if p.detail else "") for p in self.phases]
        return (f"budget plan, {self.budget} DEM runs: " + "; ".join(parts)
                + f"; reserve {self.reserve}")

    def to_json(self) -> dict:
        return {"budget": self.budget, "phases": [{"name": p.name, "runs": p.runs, "detail": p.detail}
                                                  for p in self.phases], "reserve": self.reserve}


def calibration_plan(budget: int, tests: int, design_points: int, validation_seeds: int,
                     pilot: bool = False, rounds: int | None = None, probes: int = 0) -> BudgetPlan:
    """Pilot (one point), design, probes (the optimum on the design's packing, one point
    each, at most ``probes``), then validation rounds (``validation_seeds`` points each) for
    as long as the budget lasts (or ``rounds``).  ``tests``: DEM runs per point."""
    plan = BudgetPlan(int(budget))
    if pilot:
        plan.add("pilot", tests, f"1 point x {tests} tests")
    left = budget - plan.planned
    per_round = validation_seeds * tests
    design_runs = min(design_points * tests, max(0, left - per_round))
    plan.add("design", design_runs, f"{design_runs // max(tests, 1)} points x {tests} tests" if design_runs
             else "none: every free parameter is a scale, found in closed form")
    left = budget - plan.planned
    if probes:
        n = max(0, min(probes, (left - per_round) // max(tests, 1)))
        plan.add("probes", n * tests, f"up to {n} optimum(s) on the design's packing x {tests} tests, "
                 "until one is within tolerance")
        left = budget - plan.planned
    n = left // per_round if per_round else 0
    if rounds is not None:
        n = min(n, rounds)
    plan.add("validation", n * per_round, f"up to {n} round(s) of {validation_seeds} seeds x {tests} tests")
    return plan
