"""Derringer-Suich desirability: goal shapes, overall D, and the optimiser."""
import numpy as np
import pytest

from _reference import BBD, BBD_PROBLEM, RESPONSES
from yadecal.stats.desirability import Goal, optimize, overall_desirability
from yadecal.stats.design import make_design
from yadecal.stats.problem import Problem
from yadecal.stats.rsm import ResponseSurface


def test_goal_shapes_at_and_between_limits():
    mx = Goal.maximize(low=10, high=20, weight=2)
    assert list(mx.desirability([5, 10, 15, 20, 25])) == pytest.approx([0, 0, 0.25, 1, 1])
    mn = Goal.minimize(low=10, high=20)
    assert list(mn.desirability([5, 10, 15, 20, 25])) == pytest.approx([1, 1, 0.5, 0, 0])
    tg = Goal.target_is_best(12, low=10, high=20, s=1, t=1)
    assert list(tg.desirability([9, 10, 11, 12, 16, 20, 21])) == pytest.approx([0, 0, 0.5, 1, 0.5, 0, 0])
    tg2 = Goal.target_is_best(12, low=10, high=20, s=0.5, t=2)
    assert tg2.desirability(11) == pytest.approx(0.5 ** 0.5) and tg2.desirability(16) == pytest.approx(0.25)
    rg = Goal.in_range(10, 20)
    assert list(rg.desirability([9.9, 10, 20, 20.1])) == [0, 1, 1, 0]


def test_goal_validation():
    with pytest.raises(ValueError, match="outside the limits"):
        Goal.target_is_best(30, low=10, high=20)
    with pytest.raises(ValueError, match="importance"):
        Goal.maximize(importance=6)
    with pytest.raises(ValueError, match="unknown goal"):
        Goal("best")
    with pytest.raises(ValueError, match="limits are not set"):
        Goal.maximize().desirability(1.0)


def test_overall_desirability_is_weighted_geometric_mean():
    d = {"a": np.array([0.25, 0.0]), "b": np.array([1.0, 1.0])}
    assert overall_desirability(d) == pytest.approx([0.5, 0.0])
    # (0.25^1 * 1^3)^(1/4)
    assert overall_desirability(d, importance=[1, 3])[0] == pytest.approx(0.25 ** 0.25)


def test_optimize_finds_known_optimum_of_synthetic_quadratic():
    p = Problem.from_dict({"x1": (0, 10), "x2": (-5, 5)})
    d = make_design(p, "central_composite", face="centred", center_points=3)
    x = d.actual
    y = 50 - (x[:, 0] - 6.3) ** 2 - 2 * (x[:, 1] + 1.7) ** 2   # maximum 50 at (6.3, -1.7)
    fit = ResponseSurface("quadratic").fit(x, y, p, "y")
    res = optimize({"y": fit}, {"y": Goal.maximize(low=0, high=50)}, n_starts=8, seed=1)
    assert res.best["factors"]["x1"] == pytest.approx(6.3, abs=1e-3)
    assert res.best["factors"]["x2"] == pytest.approx(-1.7, abs=1e-3)
    assert res.best["desirability"] == pytest.approx(1.0, abs=1e-6)


def test_optimize_target_reaches_targets_and_reports_distinct_solutions():
    p = Problem.from_dict({"x1": (0, 1), "x2": (0, 1)})
    d = make_design(p, "full_factorial", levels=3)
    y = d.actual[:, 0] + d.actual[:, 1]            # a whole line x1 + x2 = 1 is on target
    fit = ResponseSurface("linear").fit(d.actual, y, p, "y")
    res = optimize({"y": fit}, {"y": Goal.target_is_best(1.0)}, n_starts=12, seed=0)
    assert len(res.solutions) > 1
    for s in res.solutions:
        assert s["desirability"] == pytest.approx(1.0, abs=1e-6)
        assert set(s) == {"factors", "desirability", "predicted", "individual"}
    pts = np.array([list(s["factors"].values()) for s in res.solutions])
    assert np.min([np.max(np.abs(a - b)) for i, a in enumerate(pts) for b in pts[i + 1:]]) >= 0.01


def test_bbdfo_optimum_with_design_expert_default_limits():
    """Paper 000 Sec. 4.3: targets 102.61 MPa, 20.78 GPa, 0.258, r = 5 each.  Printed optimum
    A 82.07, B 20.00, C 2.198, D 0.914.  A and B reproduce; C = 2.1949 because the exact y3
    target depends on unprinted digits of y3; D = 0.995 because D depends on the unstated
    limits L, U (observed min/max here, Design-Expert's default)."""
    surfaces = {y: ResponseSurface().fit(BBD[BBD_PROBLEM.names], BBD[c], BBD_PROBLEM, y) for y, c in RESPONSES.items()}
    goals = {"y1": Goal.target_is_best(102.61, importance=5), "y2": Goal.target_is_best(20.78, importance=5),
             "y3": Goal.target_is_best(0.258, importance=5)}
    res = optimize(surfaces, goals, n_starts=10, seed=0)
    f = res.best["factors"]
    assert f["bond_strength_MPa"] == pytest.approx(82.07, abs=0.005)
    assert f["contact_modulus_GPa"] == pytest.approx(20.00, abs=0.005)
    assert f["stiffness_ratio"] == pytest.approx(2.1949, abs=5e-4)
    assert res.best["predicted"]["y1"] == pytest.approx(102.61, abs=0.005)
    assert res.best["predicted"]["y3"] == pytest.approx(0.258, abs=5e-4)
    assert res.best["desirability"] == pytest.approx(0.995, abs=5e-4)
    assert res.goals["y2"].high == pytest.approx(87.48)   # limits filled from the observed range
