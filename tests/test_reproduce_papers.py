"""The reproduction workflow: runs end to end, writes the report, and its findings hold."""
import pytest

from yadecal.stats import reproduction as rp

from _reference import REFERENCE


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    return rp.run(tmp_path_factory.mktemp("repro"), REFERENCE, n_mc=150, n_starts=8, plots=False)


def rows(result, section):
    return {r.quantity: r for r in result["sections"][section]}


def test_printed_precision_helpers():
    assert rp.half_unit("0.2617") == pytest.approx(5e-5)
    assert rp.half_unit("1.31e4") == pytest.approx(50)
    assert rp.agrees(13143.8, "1.31e4") and not rp.agrees(0.9451, "0.9463")
    assert rp.agrees(1e-5, "<1e-4") and not rp.agrees(5.18e-4, "<5e-4")


def test_report_is_written(result):
    text = result["report"].read_text()
    assert "# Reproduction of the papers' statistics" in text and "## Why the mismatches" in text


def test_table5_y1_y2_fully_reproduced(result):
    anova = rows(result, "ANOVA, adequate precision, CV (Table 5, Sec. 4.2)")
    y12 = [r for q, r in anova.items() if not q.startswith("y3")]
    assert all(r.status == "match" for r in y12)
    # the y3 square terms cannot be reproduced from 3-decimal data; no SS type gives them
    assert anova["y3 F(C^2)"].status == "DIFFERS" and "no SS type" in anova["y3 F(C^2)"].note
    assert anova["y3 F(C)"].status == "match"


def test_equations_are_rounded_full_model(result):
    eq = result["equations"]
    assert all(f["h1_matches"] == f["n_printed"] and f["omitted_print_zero"] for f in eq.values())
    assert eq["y1"]["h2_matches"] < eq["y1"]["n_printed"]      # not a reduced refit


def test_desirability_findings(result):
    des = result["desirability"]
    lo, hi = des["U2_range"]
    assert 24.8 < lo < hi < 25.1                        # printed D needs U(y2) ~ 25 GPa
    assert des["pred_at_printed"]["y2"] == pytest.approx(21.77, abs=0.005)
    assert des["D_importance_1_at_printed"] == pytest.approx(des["D_importance_5_at_printed"])


def test_y3_rounding_explains_printed_values(result):
    mc = result["y3"]["mc"]
    assert all(v["p2.5"] <= v["printed"] <= v["p97.5"] for v in mc.values())


def test_l25_mismatch_classification(result):
    l25 = result["l25"]
    assert l25["c"]["cells"] == {}
    assert "swapped" in l25["nu"]["cells"]["mu"]
    assert "wrong levels" in l25["TS"]["cells"]["Phi_b"]
    assert "-30 exactly" in l25["UCS"]["cells"]["mu"]
    assert all(f["single_run_edit"]["best"] < 6 for f in l25.values() if f["cells"])
