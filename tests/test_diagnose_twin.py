"""Twin diagnoses on real YADE, small enough for CI (150-sphere D x 2D cylinders, the
calibration's default specimen; unconfined tests: UCS peak, E, nu and direct tension).  The
twins differ from the model that diagnoses them (yadecal.diagnosis.twin): they are measured on
cylinders of H/D 2.5 (same sphere size), with thinner glued platens in direct tension, on
their own packings (seeds 101-103), with 2 % noise and the std column filled.  Each starts from the twin's own base parameters (``calibrate_base=False``;
the calibration itself is tested in test_calibrate.py); the diagnosis re-fits them.

- a hidden interaction range (bond_detection_factor 1.3) must be ranked first by the check
  (each candidate run at its screened optimum and re-tuned, one packing), found with ONE
  candidate confirmed by a re-fit, at least halve the error, and hold on two packings no step
  of the diagnosis ran on;
- the negative control (the base model itself, measured unlike the model) must not report
  a missing effect.

The rest (rolling resistance, heterogeneity, unbonded contacts, porosity, joints, the pair
interaction_range + rolling_resistance, bigger specimens) run as
``workflows/twin_diagnosis.py``, with their figures in docs/diagnosis.md; the verdict logic
itself (three verdicts, pairs, the budget) is tested without an engine in
test_effects_verdicts.py."""
import json

from yadecal.diagnosis.twin import UNCONFINED_QUANTITIES, twin_diagnosis

SMALL = dict(particles=150, calibrate_base=False, confirm=1, log=print, quantities=UNCONFINED_QUANTITIES,
             effects=["interaction_range", "rolling_resistance", "porosity"])


def test_hidden_interaction_range_is_found_confirmed_and_halves_the_error(lab, tmp_path):
    # At 150 spheres and 0.8 /s the linear projection alone ranked rolling resistance first
    # (projected 23.1 % against 32.1 %, session 4); the check runs each of the best projected
    # candidates and re-tunes it, so one confirmation is enough.
    diag, _, _ = twin_diagnosis(lab, "interaction_range", tmp_path, **SMALL)
    assert diag.complete
    checked = {c.effect: c.checked_error for c in diag.ranking if c.checked_error is not None}
    assert checked.get("interaction_range") == min(checked.values()), checked
    assert diag.baseline_error > 0.10                 # the base model cannot fit it
    assert diag.verdict == "effect_missing", diag.explanation
    assert diag.missing_effect == "interaction_range", diag.explanation
    top = diag.ranking[0]
    assert top.effect == "interaction_range" and top.earns_penalty
    assert top.confirmed_error <= 0.5 * diag.baseline_error
    # and it holds on two packings no step of the diagnosis ran on, beside the reference there
    assert diag.unseen_packings == [4, 5] and top.holds_unseen is True, top.evidence
    assert top.unseen_error < top.unseen_reference_error
    data = json.loads((tmp_path / "diagnosis.json").read_text())
    assert data["verdict"] == "effect_missing" and data["complete"] is True and data["dem_runs"] > 0
    # the bond coordination number of every specimen, next to its porosity
    spec = data["ranking"][0]["specimens"]
    assert spec and all(s["porosity"] and s["bond_coordination_number"] for s in spec)
    base_z = [s["bond_coordination_number"] for s in data["baseline_specimens"]]
    assert min(s["bond_coordination_number"] for s in spec) > max(base_z)   # bonds across gaps
    assert "data:image/png;base64" in (tmp_path / "report.html").read_text()


def test_negative_control_reports_no_missing_effect(lab, tmp_path):
    diag, _, _ = twin_diagnosis(lab, None, tmp_path, **SMALL)
    assert diag.missing_effect is None, diag.explanation
    assert diag.verdict in ("base_fits", "unexplained"), diag.explanation
    assert json.loads((tmp_path / "diagnosis.json").read_text())["missing_effect"] is None
