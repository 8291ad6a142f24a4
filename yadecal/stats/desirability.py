"""Derringer-Suich desirability and multi-response optimisation over response surfaces.

Each response gets a :class:`Goal` that maps a predicted value to an individual
desirability d in [0, 1]:

- ``maximize``: 0 below L, ((y - L)/(U - L))^s between, 1 above U
- ``minimize``: 1 below L, ((U - y)/(U - L))^t between, 0 above U
- ``target``:   0 outside [L, U], ((y - L)/(T - L))^s below T, ((U - y)/(U - T))^t above T
- ``in_range``: 1 inside [L, U], 0 outside

The overall desirability is the importance-weighted geometric mean
D = (prod d_i^r_i)^(1 / sum r_i), importance r_i in 1 ... 5 (Design-Expert's "+" to
"+++++").  Limits L, U default, as in Design-Expert, to the observed minimum and
maximum of each response; a calibration normally sets them explicitly around the
laboratory value, since D depends on them directly.

>>> g = Goal.target_is_best(10.0, low=8.0, high=14.0)
>>> [float(v) for v in g.desirability([8.0, 9.0, 10.0, 12.0, 15.0])]
[0.0, 0.5, 1.0, 0.5, 0.0]
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Mapping

import numpy as np
from scipy.optimize import minimize
from scipy.stats import qmc

from yadecal.stats.problem import Problem, as_problem

GOALS = ("maximize", "minimize", "target", "in_range")


@dataclass(frozen=True)
class Goal:
    """What a response should do.  ``low``/``high`` are the limits L, U (None: observed
    min/max, filled in by :func:`optimize`); ``s``/``t`` the weights (shape exponents)
    below/above the target; ``importance`` r from 1 to 5."""

    kind: str
    target: float | None = None
    low: float | None = None
    high: float | None = None
    s: float = 1.0
    t: float = 1.0
    importance: float = 3.0

    def __post_init__(self):
        if self.kind not in GOALS:
            raise ValueError(f"unknown goal {self.kind!r}; choose one of {list(GOALS)}")
        if self.kind == "target" and self.target is None:
            raise ValueError("a target goal needs a target value")
        if not 1 <= self.importance <= 5:
            raise ValueError(f"importance must lie in 1 ... 5, got {self.importance}")
        if self.s <= 0 or self.t <= 0:
            raise ValueError(f"weights s, t must be positive, got s={self.s}, t={self.t}")
        if self.low is not None and self.high is not None:
            if not self.high > self.low:
                raise ValueError(f"limit high ({self.high}) must exceed low ({self.low})")
            if self.kind == "target" and not self.low <= self.target <= self.high:
                raise ValueError(f"target {self.target} lies outside the limits [{self.low}, {self.high}]; "
                                 f"widen the limits")

    # -- constructors in the field's words ---------------------------------------
    @classmethod
    def maximize(cls, low=None, high=None, weight=1.0, importance=3.0) -> "Goal":
        return cls("maximize", low=low, high=high, s=weight, importance=importance)

    @classmethod
    def minimize(cls, low=None, high=None, weight=1.0, importance=3.0) -> "Goal":
        return cls("minimize", low=low, high=high, t=weight, importance=importance)

    @classmethod
    def target_is_best(cls, target, low=None, high=None, s=1.0, t=1.0, importance=3.0) -> "Goal":
        return cls("target", target=target, low=low, high=high, s=s, t=t, importance=importance)

    @classmethod
    def in_range(cls, low, high, importance=3.0) -> "Goal":
        return cls("in_range", low=low, high=high, importance=importance)

    def with_limits(self, low, high) -> "Goal":
        """This goal with missing limits filled in (given limits are kept)."""
        return replace(self, low=self.low if self.low is not None else float(low),
                       high=self.high if self.high is not None else float(high))

    def desirability(self, y) -> np.ndarray:
        """Individual desirability d(y) in [0, 1]."""
        if self.low is None or self.high is None:
            raise ValueError("goal limits are not set; call with_limits(low, high) first")
        y = np.asarray(y, dtype=float)
        L, U = self.low, self.high
        if self.kind == "maximize":
            return np.clip((y - L) / (U - L), 0.0, 1.0) ** self.s
        if self.kind == "minimize":
            return np.clip((U - y) / (U - L), 0.0, 1.0) ** self.t
        if self.kind == "in_range":
            return ((y >= L) & (y <= U)).astype(float)
        T = self.target
        below = np.clip((y - L) / (T - L), 0.0, 1.0) ** self.s if T > L else (y >= L).astype(float)
        above = np.clip((U - y) / (U - T), 0.0, 1.0) ** self.t if U > T else (y <= U).astype(float)
        return np.where(y <= T, below, above)


def overall_desirability(d: Mapping[str, np.ndarray] | np.ndarray, importance=None) -> np.ndarray:
    """D = (prod d_i^r_i)^(1/sum r_i); 0 wherever any d_i is 0.  ``d`` is (m, n) or a
    mapping response -> (n,) array; ``importance`` one r_i per response (default equal)."""
    arr = np.atleast_2d(np.asarray(list(d.values()) if isinstance(d, Mapping) else d, dtype=float))
    r = np.ones(len(arr)) if importance is None else np.asarray(importance, dtype=float)
    with np.errstate(divide="ignore"):
        logd = np.log(arr)
    out = np.exp(np.sum(r[:, None] * logd, axis=0) / r.sum())
    return np.where(np.any(arr <= 0, axis=0), 0.0, out)


# -- optimisation ------------------------------------------------------------------

@dataclass
class OptimizationResult:
    """Ranked distinct solutions of a desirability optimisation.

    ``best`` and every entry of ``solutions``:
    ``{"factors": {name: value}, "desirability": D, "predicted": {response: value},
    "individual": {response: d}}``; ``goals`` are the goals with their limits filled in.
    """

    problem: Problem
    goals: dict
    solutions: list

    @property
    def best(self) -> dict:
        return self.solutions[0]

    def to_dict(self) -> dict:
        return {"best": self.best, "solutions": self.solutions,
                "goals": {r: {"kind": g.kind, "target": g.target, "low": g.low, "high": g.high,
                              "s": g.s, "t": g.t, "importance": g.importance}
                          for r, g in self.goals.items()}}


def resolve_goals(surfaces: Mapping, goals: Mapping[str, Goal]) -> dict[str, Goal]:
    """Fill missing limits with each response's observed min/max (Design-Expert's default)."""
    missing = [r for r in goals if r not in surfaces]
    if missing:
        raise KeyError(f"goal(s) for {missing} have no fitted surface; surfaces: {list(surfaces)}")
    out = {}
    for r, g in goals.items():
        y = np.asarray(surfaces[r].y, dtype=float)
        out[r] = g.with_limits(y.min(), y.max())  # validates: target within the limits
    return out


def desirability_function(surfaces: Mapping, goals: Mapping[str, Goal], problem: Problem):
    """A vectorised function of coded factors (n, k) -> (D, predicted, individual)."""
    names = list(goals)
    importance = [goals[r].importance for r in names]

    def evaluate(coded):
        actual = problem.to_actual(np.atleast_2d(coded))
        pred = {r: surfaces[r].predict(actual) for r in names}
        ind = {r: goals[r].desirability(pred[r]) for r in names}
        return overall_desirability(ind, importance), pred, ind
    return evaluate


def optimize(surfaces: Mapping, goals: Mapping[str, Goal], problem=None, n_starts: int = 30,
             seed: int | None = 0, n_solutions: int = 10, distinct_tol: float = 0.02) -> OptimizationResult:
    """Maximise the overall desirability within the problem bounds.

    Multi-start bounded Nelder-Mead in coded units (D has kinks at targets and flat zero
    regions, so a derivative-free search is used): starts are the best of a seeded Sobol
    sample plus the design points, each polished to convergence.  End points closer than
    ``distinct_tol`` (coded units, Chebyshev distance) are merged; up to ``n_solutions``
    distinct solutions are returned, best first.  ``problem`` defaults to the surfaces'
    problem (factor bounds of the design).
    """
    if not goals:
        raise ValueError("give at least one goal")
    first = next(iter(surfaces.values()))
    problem = as_problem(problem) if problem is not None else first.problem
    goals = resolve_goals(surfaces, goals)
    evaluate = desirability_function(surfaces, goals, problem)
    k = problem.k

    sobol = qmc.Sobol(k, seed=seed).random(max(256, 8 * n_starts)) * 2 - 1
    design_pts = np.clip(problem.to_coded(first.problem.to_actual(first.x_coded)), -1, 1)
    candidates = np.vstack([sobol, design_pts])
    d0 = evaluate(candidates)[0]
    starts = candidates[np.argsort(-d0, kind="stable")[:n_starts]]

    def neg_d(x):
        return -float(evaluate(x)[0][0])

    ends = []
    for x0 in starts:
        res = minimize(neg_d, x0, method="Nelder-Mead", bounds=[(-1, 1)] * k,
                       options={"xatol": 1e-9, "fatol": 1e-13, "maxiter": 4000 * k, "adaptive": k > 3})
        ends.append((-res.fun, np.clip(res.x, -1, 1)))
    ends.sort(key=lambda e: -e[0])

    kept: list[np.ndarray] = []
    solutions = []
    for D, x in ends:
        if any(np.max(np.abs(x - y)) < distinct_tol for y in kept):
            continue
        kept.append(x)
        _, pred, ind = evaluate(x)
        solutions.append({"factors": problem.as_records(problem.to_actual(x))[0], "desirability": float(D),
                          "predicted": {r: float(v[0]) for r, v in pred.items()},
                          "individual": {r: float(v[0]) for r, v in ind.items()}})
        if len(solutions) == n_solutions:
            break
    return OptimizationResult(problem, dict(goals), solutions)


__all__ = ["GOALS", "Goal", "overall_desirability", "optimize", "OptimizationResult",
           "resolve_goals", "desirability_function"]
