"""Twin experiments with a hidden effect, on real YADE, small enough for CI (150 spheres,
2 % noise, std column filled): the hidden effect must be ranked first and adding it must
lower the error substantially; data made by the base model itself must not report a missing
effect.

Every twin here starts from the twin's own base parameters (``calibrate_base=False``; the
calibration step itself is tested in test_calibrate.py), so all of them share one screen:
its runs are made once and then served by the store.  The best candidate is confirmed by
validation runs at the screen's optimum (``confirm_by="screened_optimum"``: 9 runs instead
of a recalibration design; the recalibrating confirmation is the workflow's default).  The other
effects need larger specimens (at 150 spheres an unconfined specimen with unbonded contacts
sheds spheres and its Poisson's ratio exceeds 0.5): ``workflows/twin_diagnosis.py``, with
their figures in docs/diagnosis.md."""
import json

from yadecal.diagnosis.twin import twin_diagnosis

SMALL = dict(particles=150, calibrate_base=False, confirm=1, confirm_by="screened_optimum", log=print)


def test_hidden_rolling_resistance_is_found_and_confirmed(lab, tmp_path):
    diag, _, _ = twin_diagnosis(lab, "rolling_resistance", tmp_path, **SMALL)
    assert diag.baseline_error > 0.10                 # the base model cannot fit it
    assert diag.missing_effect == "rolling_resistance", diag.explanation
    top = diag.ranking[0]
    assert top.effect == "rolling_resistance"
    assert top.confirmed_error < 0.5 * diag.baseline_error
    data = json.loads((tmp_path / "diagnosis.json").read_text())
    assert data["missing_effect"] == "rolling_resistance" and data["dem_runs"] > 0
    assert {"effect", "screened_error", "confirmed_error", "parameters", "evidence"} <= set(data["ranking"][0])
    assert "data:image/png;base64" in (tmp_path / "report.html").read_text()


def test_hidden_porosity_is_found_and_confirmed(lab, tmp_path):
    diag, _, _ = twin_diagnosis(lab, "porosity", tmp_path, **SMALL)
    assert diag.baseline_error > 0.10
    assert diag.missing_effect == "porosity", diag.explanation
    assert diag.ranking[0].confirmed_error < 0.5 * diag.baseline_error


def test_negative_control_reports_no_missing_effect(lab, tmp_path):
    diag, _, _ = twin_diagnosis(lab, None, tmp_path, **SMALL)
    assert diag.missing_effect is None, diag.explanation
    assert json.loads((tmp_path / "diagnosis.json").read_text())["missing_effect"] is None
