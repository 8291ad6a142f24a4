"""Response surfaces: reproduced against paper 000 (Tables 4-5) and unit behaviour."""
import numpy as np
import pandas as pd
import pytest
import statsmodels.api as sm
import statsmodels.formula.api as smf

from _reference import BBD, BBD_PROBLEM, RESPONSES
from yadecal.stats.design import make_design
from yadecal.stats.problem import Problem
from yadecal.stats.rsm import ResponseSurface, model_terms, term_name


@pytest.fixture(scope="module")
def fits():
    return {y: ResponseSurface("quadratic").fit(BBD[BBD_PROBLEM.names], BBD[c], BBD_PROBLEM, y)
            for y, c in RESPONSES.items()}


def test_term_names_follow_design_expert():
    assert [term_name(t, list("ABC")) for t in model_terms(3, "quadratic")] == \
        ["A", "B", "C", "AB", "AC", "BC", "A^2", "B^2", "C^2"]
    cubic = [term_name(t, list("ABC")) for t in model_terms(3, "cubic")]
    assert cubic[9:] == ["ABC", "A^2B", "A^2C", "AB^2", "AC^2", "B^2C", "BC^2", "A^3", "B^3", "C^3"]
    assert len(model_terms(3, "2fi")) == 6 and len(model_terms(3, "linear")) == 3


def test_table5_model_f_and_fit_statistics(fits):
    # printed: model F 1480.09 / 1372.12 (2 decimals), adequate precision 113.49 / 131.69 / 163.63,
    # CV 1.23 / 1.38 / 0.42 %, R^2 0.9995 / 0.9994 / 0.9998
    assert fits["y1"].model_f == pytest.approx(1480.09, abs=0.005)
    assert fits["y2"].model_f == pytest.approx(1372.12, abs=0.005)
    # y3 prints 3553.51; the published 3-decimal data give 3557.89 (the paper analysed unrounded
    # Poisson's ratios, see workflows/reproduce_papers.py): assert what the correct method gives
    assert fits["y3"].model_f == pytest.approx(3557.89, abs=0.005)
    for y, ap in {"y1": 113.49, "y2": 131.69, "y3": 163.63}.items():
        assert fits[y].adequate_precision == pytest.approx(ap, abs=0.005)
    for y, cv in {"y1": 1.23, "y2": 1.38, "y3": 0.42}.items():
        assert fits[y].cv_percent == pytest.approx(cv, abs=0.005)
    for y, r2 in {"y1": 0.9995, "y2": 0.9994, "y3": 0.9998}.items():
        assert fits[y].r2 == pytest.approx(r2, abs=5e-5)
    assert fits["y1"].residual_ss == pytest.approx(16.62, abs=0.005)
    assert fits["y2"].residual_ss == pytest.approx(3.03, abs=0.005)


def test_table5_type3_term_f(fits):
    printed = {"y1": [13143.79, 0.39, 71.39, 1.81, 19.53, 14.29, 1.53, 31.01, 34.56],
               "y2": [0.75, 10415.66, 1663.26, 0.03, 0.00, 193.74, 0.02, 0.00, 75.09]}
    for y, values in printed.items():
        f = fits[y].anova(3)["f"].iloc[1:10].to_numpy()
        # A of y1 and B of y2 are printed as 1.31e4 / 1.04e4; compared here at 2 decimals
        assert f == pytest.approx(values, abs=0.0051)
    # y3: linear and interaction terms as printed; squares as the published data give them
    # (printed 0.01 / 1.27 / 1692.64 come from unrounded data)
    f3 = fits["y3"].anova(3)["f"]
    assert [f3[t] for t in ["A", "B", "C", "AB", "AC", "BC"]] == pytest.approx([0.5, 12.5, 30258, 0, 0, 1], abs=1e-6)
    assert [f3[t] for t in ["A^2", "B^2", "C^2"]] == pytest.approx([0.263158, 2.368421, 1726.578947], rel=1e-6)


def test_type1_differs_from_type3_only_for_correlated_square_terms(fits):
    a1, a3 = fits["y1"].anova(1), fits["y1"].anova(3)
    assert a1.loc["A^2", "f"] == pytest.approx(0.3649, abs=1e-4)   # sequential: not what the paper prints
    assert a3.loc["A^2", "f"] == pytest.approx(1.5334, abs=1e-4)
    assert np.allclose(a1.loc[["A", "B", "C", "AB", "AC", "BC", "C^2"], "ss"],
                       a3.loc[["A", "B", "C", "AB", "AC", "BC", "C^2"], "ss"])


def test_sums_of_squares_agree_with_statsmodels_anova_lm(fits):
    df = pd.DataFrame(fits["y1"].x_coded, columns=list("ABC"))
    df["y"] = fits["y1"].y
    m = smf.ols("y ~ A + B + C + A:B + A:C + B:C + I(A**2) + I(B**2) + I(C**2)", df).fit()
    for typ in (1, 3):
        ref = sm.stats.anova_lm(m, typ=typ)["sum_sq"]
        ours = fits["y1"].anova(typ)["ss"]
        assert ours["A^2"] == pytest.approx(ref["I(A ** 2)"])
        assert ours["AB"] == pytest.approx(ref["A:B"])
        assert ours["B^2"] == pytest.approx(ref["I(B ** 2)"])


def test_anova_rows_and_pure_error_not_testable_with_identical_replicates(fits):
    a = fits["y1"].anova()
    assert list(a.index[[0, -4, -3, -2, -1]]) == ["Model", "Residual", "Lack of Fit", "Pure Error", "Cor Total"]
    assert a.loc["Pure Error", "ss"] == 0 and a.loc["Pure Error", "df"] == 4
    assert a.loc["Lack of Fit", "df"] == 3 and np.isnan(a.loc["Lack of Fit", "f"])
    assert fits["y1"].lack_of_fit()["testable"] is False


def test_lack_of_fit_testable_with_different_packings():
    p = Problem.from_dict({"a": (0, 1), "b": (0, 1), "c": (0, 1)})
    d = make_design(p, "box_behnken", center_points=4)
    rng = np.random.default_rng(0)
    y = 1 + d.coded @ [1, 2, 3] + 2 * d.coded[:, 0] ** 2 + rng.normal(0, 0.1, d.n)
    lof = ResponseSurface("linear").fit(d.actual, y, p).lack_of_fit()
    assert lof["testable"] and lof["pure_error_df"] == 3 and lof["p"] < 0.05


def test_table4_fit_summary(fits):
    ms = fits["y1"].model_summary()
    assert list(ms["r2"].round(4)[:3]) == [0.9916, 0.9943, 0.9995]
    assert list(fits["y2"].model_summary()["r2"].round(4)[:3]) == [0.9776, 0.9933, 0.9994]
    assert list(ms["lof_ss"].round(2)[:3]) == [266.47, 181.86, 16.62]
    assert ms.loc["2fi", "seq_p"] == pytest.approx(0.2617, abs=5e-5)
    # the cubic is aliased on a Box-Behnken design: flagged, not an error
    assert ms.loc["cubic", "aliased"] and not ms.loc["quadratic", "aliased"]
    assert ms.loc["cubic", "r2"] == pytest.approx(1.0)
    # y3 linear R^2 printed 0.9463; the 3-decimal data give 0.9451 (unrounded data in the paper)
    assert fits["y3"].model_summary().loc["linear", "r2"] == pytest.approx(0.945142, abs=1e-6)


def test_cubic_on_bbd_drops_aliased_terms_without_crashing():
    res = ResponseSurface("cubic").fit(BBD[BBD_PROBLEM.names], BBD["ucs_MPa"], BBD_PROBLEM)
    names = [term_name(t, list("ABC")) for t in res.aliased_terms]
    assert len(res.terms) == 12 and len(names) == 7        # 13 distinct points: 13 parameters
    assert "A^3" in names and res.r2 == pytest.approx(1.0)


def test_actual_equation_matches_a_direct_fit_in_actual_units(fits):
    # Eq. 11 printed: -6.95 + 1.00A + 0.46B + 9.63C + 0.07AC + 0.15BC - 0.01B^2 - 4.42C^2
    c = fits["y1"].coefficients("actual")["estimate"]
    x = BBD[BBD_PROBLEM.names].to_numpy(float)
    X = np.column_stack([np.ones(17), x, x[:, 0] * x[:, 1], x[:, 0] * x[:, 2], x[:, 1] * x[:, 2], x ** 2])
    direct = np.linalg.lstsq(X, BBD["ucs_MPa"].to_numpy(), rcond=None)[0]
    assert c.to_numpy() == pytest.approx(direct, rel=1e-8, abs=1e-10)
    assert c["Intercept"] == pytest.approx(-6.95, abs=1e-9) and c["C^2"] == pytest.approx(-4.415)
    eq = fits["y2"].equation("actual", decimals=2, drop_zeros=True)
    assert eq == "y2 = 10.76 + 1.64B - 11.46C - 0.23BC + 2.78C^2"           # Eq. 12 exactly
    assert fits["y3"].equation("actual", decimals=2, drop_zeros=True) == "y3 = 0.04 + 0.14C - 0.02C^2"


def test_predict_and_confidence_interval(fits):
    r = fits["y1"]
    assert r.predict(BBD[BBD_PROBLEM.names]) == pytest.approx(r.fitted)
    yhat, lo, hi = r.predict([[100, 40, 2]], return_ci=True)
    assert yhat[0] == pytest.approx(129.12) and lo[0] < yhat[0] < hi[0]
    # CI half-width = t(0.975, 7) * SE(intercept) at the centre (coded 0)
    assert (hi[0] - lo[0]) / 2 == pytest.approx(2.364624 * r.coefficients()["std_err"]["Intercept"], rel=1e-5)


def test_backward_elimination_keeps_hierarchy(fits):
    res = ResponseSurface("quadratic", eliminate=True, alpha=0.1).fit(
        BBD[BBD_PROBLEM.names], BBD["ucs_MPa"], BBD_PROBLEM)
    kept = [term_name(t, list("ABC")) for t in res.terms]
    # AB (p 0.22) and A^2 (p 0.26) go; B (p 0.55) stays because BC and B^2 need it
    assert kept == ["A", "B", "C", "AC", "BC", "B^2", "C^2"]
    assert {term_name(t, list("ABC")) for t in res.eliminated_terms} == {"AB", "A^2"}


def test_to_dict_is_json_able(fits):
    import json
    d = fits["y1"].to_dict()
    for key in ("r2", "adj_r2", "pred_r2", "model_f", "model_p", "residual_ss", "adequate_precision",
                "cv_percent", "anova", "equation_actual"):
        assert key in d
    assert {"term", "ss", "df", "f", "p"} <= set(d["anova"][1])
    json.dumps(d, allow_nan=False)


def test_bad_input_is_rejected():
    with pytest.raises(ValueError, match="order"):
        ResponseSurface("quartic")
    with pytest.raises(ValueError, match="NaN"):
        ResponseSurface().fit(BBD[BBD_PROBLEM.names], BBD["ucs_MPa"].where(BBD.run != 3), BBD_PROBLEM)


def test_plots_are_written(fits, tmp_path):
    from yadecal.stats.desirability import Goal
    from yadecal.stats.rsm_plots import desirability_contour, predicted_vs_actual, response_contour
    paths = [predicted_vs_actual(fits["y1"], tmp_path / "pva.png"),
             response_contour(fits["y1"], tmp_path / "c.png", ("bond_strength_MPa", "stiffness_ratio")),
             desirability_contour({"y1": fits["y1"]}, {"y1": Goal.target_is_best(102.61)}, tmp_path / "d.png",
                                  ("bond_strength_MPa", "contact_modulus_GPa"))]
    assert all(p.exists() and p.stat().st_size > 1000 for p in paths)


def test_plots_are_drawn_in_field_units(tmp_path):
    """A surface over factors in Pa is drawn in MPa and GPa (no 1e10 offsets), its response
    in MPa; the figures belong to no pyplot window manager."""
    import numpy as np
    from matplotlib import pyplot
    from yadecal.stats.problem import Factor, Problem
    from yadecal.stats.rsm import ResponseSurface
    from yadecal.stats.rsm_plots import _factor_axis, _response_axis, field_unit, response_contour
    assert field_unit("Pa", [3e10]) == ("GPa", 1e9)
    assert field_unit("Pa", [2e7, 4e7]) == ("MPa", 1e6)
    assert field_unit("deg", [30]) == ("deg", 1.0) and field_unit("strain", [0.004]) == ("‰", 1e-3)
    problem = Problem((Factor("bond_tensile_strength", 10e6, 40e6, "Pa"), Factor("contact_modulus", 10e9, 40e9, "Pa")))
    rng = np.random.default_rng(0)
    X = np.column_stack([rng.uniform(10e6, 40e6, 12), rng.uniform(10e9, 40e9, 12)])
    y = 0.8 * X[:, 0] + 1e-4 * X[:, 1] + rng.normal(0, 1e5, 12)            # a UCS in Pa
    s = ResponseSurface("linear").fit(X, y, problem, response="ucs")
    assert _factor_axis(problem, 0) == ("bond_tensile_strength [MPa]", 1e6)
    assert _factor_axis(problem, 1) == ("contact_modulus [GPa]", 1e9)
    assert _response_axis(s, "Pa") == ("ucs [MPa]", 1e6)
    before = len(pyplot.get_fignums())
    path = response_contour(s, tmp_path / "c.png", ("bond_tensile_strength", "contact_modulus"), unit="Pa")
    assert path.stat().st_size > 1000 and len(pyplot.get_fignums()) == before
