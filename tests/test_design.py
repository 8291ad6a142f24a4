"""Designs in coded units: run counts, orthogonality, coded <-> actual, seeds, validation."""
import numpy as np
import pytest

from yadecal.stats.design import (DESIGN_KINDS, gf_orthogonal_array, is_orthogonal_array, make_design)
from yadecal.stats.problem import Problem

P3 = Problem.from_dict({"A": (50, 150, "MPa"), "B": (20, 60, "GPa"), "C": (1, 3)})


def test_box_behnken_k3_with_5_centre_points_has_17_runs():
    d = make_design(P3, "box_behnken", center_points=5)
    assert d.coded.shape == (17, 3)
    assert d.is_centre.sum() == 5
    assert set(np.unique(d.coded)) == {-1.0, 0.0, 1.0}
    # every edge midpoint of the cube: 12 non-centre runs, each with exactly one zero
    assert np.all((d.coded[~d.is_centre] == 0).sum(axis=1) == 1)


def test_coded_actual_round_trip():
    d = make_design(P3, "box_behnken", center_points=3)
    assert np.allclose(P3.to_coded(d.actual), d.coded)
    assert set(np.unique(d.actual[:, 0])) == {50.0, 100.0, 150.0}


@pytest.mark.parametrize("face, alpha", [("centred", 1.0), ("rotatable", 2 ** 0.5)])
def test_central_composite(face, alpha):
    p = Problem.from_dict({"x": (0, 1), "y": (0, 1)})
    d = make_design(p, "central_composite", face=face, center_points=5)
    assert d.n == 4 + 4 + 5 and d.is_centre.sum() == 5
    assert np.isclose(np.abs(d.coded).max(), alpha)


def test_factorials_and_screening():
    p4 = Problem.from_dict({c: (0, 1) for c in "abcd"})
    assert make_design(p4, "full_factorial").n == 16
    gen = make_design(Problem.from_dict({c: (0, 1) for c in "ab"}), "full_factorial", levels=[3, 2])
    assert gen.n == 6 and set(gen.coded[:, 0]) == {-1.0, 0.0, 1.0}
    ff = make_design(p4, "fractional_factorial", generator="a b c abc")
    assert ff.n == 8 and np.allclose(ff.coded[:, 3], ff.coded[:, :3].prod(axis=1))
    pb = make_design(Problem.from_dict({f"x{i}": (0, 1) for i in range(7)}), "plackett_burman")
    assert pb.n == 8 and np.allclose(pb.coded.T @ pb.coded, 8 * np.eye(7))


def test_latin_hypercube_is_seeded_and_stratified():
    a = make_design(P3, "latin_hypercube", samples=10, seed=3)
    b = make_design(P3, "latin_hypercube", samples=10, seed=3)
    assert np.array_equal(a.coded, b.coded)
    assert np.all(np.abs(a.coded) <= 1)
    for j in range(3):  # one point in each of the 10 strata of every factor
        assert sorted(np.floor((a.coded[:, j] + 1) / 2 * 10).astype(int)) == list(range(10))


def test_l25_from_gf5_is_orthogonal_strength_2_not_3():
    oa = gf_orthogonal_array(5)
    assert oa.shape == (25, 6)
    assert is_orthogonal_array(oa, strength=2)
    assert not is_orthogonal_array(oa, strength=3)
    broken = oa.copy()
    broken[0, 1], broken[1, 1] = broken[1, 1], broken[0, 1]
    assert not is_orthogonal_array(broken)


def test_orthogonal_array_designs():
    p6 = Problem.from_dict({f"f{i}": (0, 4) for i in range(6)})
    d = make_design(p6, "orthogonal_array", array="L25(5^6)")
    assert d.n == 25 and is_orthogonal_array(d.coded)
    g = make_design(p6, "orthogonal_array", levels=5,
                    level_values={"f0": [0, 1, 2, 3.5, 4]})
    assert set(np.round(g.actual[:, 0], 9)) == {0, 1, 2, 3.5, 4}
    assert is_orthogonal_array(g.coded)
    with pytest.raises(ValueError, match="prime"):
        make_design(p6, "orthogonal_array", levels=4)


def test_packing_seeds_differ_between_replicates():
    d = make_design(P3, "box_behnken", center_points=5).with_seeds(100)
    centre_seeds = d.seeds[d.is_centre]
    assert len(set(centre_seeds)) == 5                      # pure error becomes measurable
    assert set(d.seeds[~d.is_centre]) == {100}              # distinct points share one packing
    every = make_design(P3, "box_behnken", center_points=3).with_seeds(7, vary="all")
    assert len(set(every.seeds)) == every.n
    assert list(d.to_frame()["seed"]) == list(d.seeds)


def test_validation_errors_are_clear():
    with pytest.raises(ValueError, match="unknown design kind"):
        make_design(P3, "bbd")
    with pytest.raises(TypeError, match="unknown option"):
        make_design(P3, "box_behnken", centre=5)
    with pytest.raises(TypeError, match="samples"):
        make_design(P3, "latin_hypercube")
    with pytest.raises(ValueError, match="generator"):
        make_design(P3, "fractional_factorial", generator="a b")
    assert "orthogonal_array" in DESIGN_KINDS


def test_module_examples_run():
    import doctest

    import yadecal.stats.design
    import yadecal.stats.desirability
    import yadecal.stats.range_analysis
    import yadecal.stats.rsm
    for mod in (yadecal.stats.design, yadecal.stats.rsm, yadecal.stats.desirability, yadecal.stats.range_analysis):
        assert doctest.testmod(mod).failed == 0


# -- designs that fit a budget (issue 13) and one or two factors (issue 17 item 7) --------
from yadecal.stats.design import design_ladder, fitting_design, quadratic_terms  # noqa: E402
from yadecal.stats.rsm import ResponseSurface  # noqa: E402


@pytest.mark.parametrize("k, kind, n", [(1, "star", 3), (2, "face_centred", 9), (3, "small_composite", 11),
                                        (4, "small_composite", 17)])
def test_smallest_quadratic_design_estimates_every_quadratic_term(k, kind, n):
    p = Problem.from_dict({c: (0.0, 2.0) for c in "ABCD"[:k]})
    d = fitting_design(p, 100, centre_points=1, prefer="smallest_quadratic")
    assert d.kind == kind and d.n == n and d.n >= quadratic_terms(k) - (1 if k == 1 else 0)
    rng = np.random.default_rng(0)
    x = d.actual
    y = 1 + x.sum(axis=1) + (x ** 2).sum(axis=1) + 0.01 * rng.standard_normal(d.n)
    if d.n > quadratic_terms(k):
        fit = ResponseSurface("quadratic").fit(x, y, p)
        assert fit.r2 > 0.99


def test_a_design_that_does_not_fit_is_shrunk_not_refused():
    p = Problem.from_dict({c: (0.0, 1.0) for c in "ABC"})
    assert fitting_design(p, 100, centre_points=3, prefer="box_behnken").kind == "box_behnken"
    assert fitting_design(p, 12, centre_points=3).n == 12                      # small composite + 1 centre
    assert fitting_design(p, 8).kind == "star"
    small = fitting_design(p, 4)
    assert small.kind == "partial_star" and small.n == 4 and small.is_centre[0]
    with pytest.raises(ValueError):
        fitting_design(p, 0)


def test_box_behnken_for_fewer_than_three_factors_names_the_alternative():
    p = Problem.from_dict({"A": (0, 1), "B": (0, 1)})
    with pytest.raises(ValueError, match="central_composite"):
        make_design(p, "box_behnken")
    assert [n for n, _ in design_ladder(2)] == ["star", "face_centred"]
