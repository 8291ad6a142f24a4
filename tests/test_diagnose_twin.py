"""Twin experiments with a hidden effect, on real YADE, small enough for CI: the hidden effect
must be ranked first and adding it must lower the error substantially; data made by the base
model itself must not report a missing effect.  (The other effects: workflows/twin_diagnosis.py.)"""
import json

import pytest

from yadecal.twin import twin_diagnosis


def test_hidden_rolling_resistance_is_found(lab, tmp_path):
    diag, base, _ = twin_diagnosis(lab, "rolling_resistance", tmp_path, particles=150, confirm=1, log=print)
    assert base.error > 0.10                          # the base model cannot fit it
    assert diag.missing_effect == "rolling_resistance", diag.explanation
    top = diag.ranking[0]
    assert top.effect == "rolling_resistance"
    assert top.confirmed_error < 0.5 * diag.baseline_error
    data = json.loads((tmp_path / "diagnosis.json").read_text())
    assert data["missing_effect"] == "rolling_resistance" and data["dem_runs"] > 0
    assert {"effect", "screened_error", "confirmed_error", "parameters", "evidence"} <= set(data["ranking"][0])
    assert "data:image/png;base64" in (tmp_path / "report.html").read_text()


def test_negative_control_reports_no_missing_effect(lab, tmp_path):
    diag, base, _ = twin_diagnosis(lab, None, tmp_path, particles=150, confirm=1, log=print)
    assert diag.missing_effect is None, diag.explanation
    assert json.loads((tmp_path / "diagnosis.json").read_text())["missing_effect"] is None
