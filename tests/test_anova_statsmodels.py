"""The response-surface ANOVA against an independent implementation: statsmodels'
``anova_lm`` on the same Box–Behnken data (paper 000), every response including y3
(Poisson's ratio, whose printed table cannot be reproduced from 3-decimal data — so the
code's own y3 numbers are checked here against statsmodels, not against themselves)."""
import numpy as np
import pandas as pd
import pytest
import statsmodels.formula.api as smf
from statsmodels.stats.anova import anova_lm

from yadecal.stats.reproduction import BBD_RESPONSES, load_bbd

from _reference import REFERENCE

# yadecal term name -> statsmodels formula term
TERMS = {"A": "A", "B": "B", "C": "C", "AB": "A:B", "AC": "A:C", "BC": "B:C",
         "A^2": "I(A ** 2)", "B^2": "I(B ** 2)", "C^2": "I(C ** 2)"}
FORMULA = "y ~ " + " + ".join(TERMS.values())


@pytest.fixture(scope="module")
def fits():
    data, problem, surfaces = load_bbd(REFERENCE)
    coded = pd.DataFrame(problem.to_coded(data[problem.names]), columns=list("ABC"))
    out = {}
    for y, col in BBD_RESPONSES.items():
        frame = coded.assign(y=data[col].to_numpy(dtype=float))
        out[y] = (surfaces[y], smf.ols(FORMULA, frame).fit())
    return out


@pytest.mark.parametrize("y", list(BBD_RESPONSES))
@pytest.mark.parametrize("typ", [1, 3])
def test_term_sums_of_squares_and_f_match_statsmodels(fits, y, typ):
    ours, ols = fits[y]
    table = ours.anova(typ)
    ref = anova_lm(ols, typ=typ)
    for name, sm_name in TERMS.items():
        assert table.loc[name, "ss"] == pytest.approx(ref.loc[sm_name, "sum_sq"], rel=1e-7, abs=1e-12)
        if ref.loc[sm_name, "sum_sq"] > 1e-12 * ols.centered_tss:
            assert table.loc[name, "f"] == pytest.approx(ref.loc[sm_name, "F"], rel=1e-6)
    assert table.loc["Residual", "ss"] == pytest.approx(ols.ssr, rel=1e-9)
    assert table.loc["Residual", "df"] == ols.df_resid


@pytest.mark.parametrize("y", list(BBD_RESPONSES))
def test_type2_matches_statsmodels_where_marginality_agrees(fits, y):
    """statsmodels decides containment by formula names (I(A ** 2) does not contain A), yadecal
    by factors (A^2 contains A): the two Type II definitions agree for terms no other term
    contains in either sense — the interactions and the squares."""
    ours, ols = fits[y]
    table, ref = ours.anova(2), anova_lm(ols, typ=2)
    for name in ("AB", "AC", "BC", "A^2", "B^2", "C^2"):
        assert table.loc[name, "ss"] == pytest.approx(ref.loc[TERMS[name], "sum_sq"], rel=1e-7, abs=1e-12)


def test_model_f_matches_statsmodels(fits):
    for ours, ols in fits.values():
        assert ours.model_f == pytest.approx(ols.fvalue, rel=1e-9)
        assert ours.residual_ss == pytest.approx(ols.ssr, rel=1e-9)
        assert np.isfinite(ours.model_f)

