"""The linear screen's check from a point one scale away from its optimum, on the analytic
stand-in of ``test_effects_verdicts`` (no engine): the closed-form scale step and the Jacobian
carried to where it puts the point (``linear_screen.scale_step``, ``rescaled_jacobian``).

The case is the one the 500-sphere range twin met: an effect (bonds across gaps) switched on at
the bond strengths the effect-free base needed, so that its first run is 2-3x too strong; a
bounded linear step from there went back to the effect switched off."""
import numpy as np
import pytest

import test_effects_verdicts as standin
from yadecal.diagnosis import linear_screen
from yadecal.diagnosis.effects import apply_effects, get
from yadecal.diagnosis.linear_screen import rescaled_jacobian, scale_step
from yadecal.diagnosis.results import Candidate
from yadecal.diagnosis.scaled_refit import relative_residuals, rms
from yadecal.diagnosis.screen import LEVELS

TRUTH = {"bond_tensile_strength": 14e6, "contact_modulus": 16e9, "bond_detection_factor": 1.4}


def _setup(tmp_path):
    meas = standin.twin(tmp_path, TRUTH, ("interaction_range",))
    d = standin.StandIn(None, meas, standin.base_project(150), standin.BASE, effects=["interaction_range"],
                        budget=2000, log=lambda s: None)
    d._state = {}
    return meas, d


def test_the_scale_step_puts_a_point_that_is_one_scale_off_at_its_scales(tmp_path):
    meas, d = _setup(tmp_path)
    proj = apply_effects(d.project, ("interaction_range",))
    start = {"bond_tensile_strength": 35e6, "contact_modulus": 30e9, "bond_detection_factor": 1.4}
    runs = d._runs(proj, [start], "start")[0]
    point, predicted, (fs, fm) = scale_step(meas, d.project, start, runs)
    assert fs == pytest.approx(14 / 35, rel=0.03) and fm == pytest.approx(16 / 30, rel=0.03)
    assert rms(predicted) < 0.03 < rms(relative_residuals(meas, runs))
    assert point["bond_detection_factor"] == 1.4                 # the effect is not a scale
    ran = d._rel(proj, [point], "scaled")[0]
    assert np.allclose(ran, predicted, atol=1e-9)                 # the stand-in is a scale model
    # inside the box only: scales that lie beyond it stop at its end (bond strength >= 10 MPa)
    strong = {**start, "bond_detection_factor": 1.6}
    step = scale_step(meas, d.project, strong, d._runs(proj, [strong], "strong")[0])
    assert step is not None and step[0]["bond_tensile_strength"] >= 10e6 * (1 - 1e-9)


def test_the_carried_jacobian_is_exact_for_a_power_law():
    # y_i = m_i (1 + r_i) = a_i p^e_i: the relative residual's slope per unit of range is e y / p / m
    e = np.array([1.0, 0.5])
    m = np.array([2.0, 4.0])
    rng = 30.0

    def r(p):
        return np.array([p ** e[0], 2 * p ** e[1]]) / m - 1

    def J(p):
        return (e * (1 + r(p)) / p * rng)[:, None]

    carried = rescaled_jacobian(J(5.0), ["bond_tensile_strength"], r(5.0), {"bond_tensile_strength": 5.0},
                                r(20.0), {"bond_tensile_strength": 20.0})
    assert np.allclose(carried, J(20.0))


def test_a_check_one_scale_off_reaches_the_fit_that_bounded_linear_steps_miss(tmp_path, monkeypatch):
    meas, d = _setup(tmp_path)
    effect = get("interaction_range")

    def checked(with_scales: bool) -> tuple[float, float]:
        if not with_scales:
            monkeypatch.setattr(linear_screen, "scale_step", lambda *a: None)
        start = {**standin.BASE, "bond_tensile_strength": 38e6, "contact_modulus": 36e9,
                 **effect.value_at(LEVELS[0])}
        c = Candidate(("interaction_range",), ["bond_detection_factor"], screened_error=0.1,
                      screened_point=start, thetas=[LEVELS[0]])
        d.screener.check(c, start, None, None, steps=2)      # its own Jacobian, not the base's
        monkeypatch.undo()
        return c.checked_error, c.screened_point["bond_detection_factor"]

    without, _ = checked(False)               # bounded Gauss-Newton tries from there: 53 %
    with_scales, range_with = checked(True)    # the scale step first: 1.8 %
    assert with_scales < 0.05 < 0.5 * without
    assert range_with > 1.1                    # the effect stays on


def test_the_scales_may_leave_the_box_drawn_for_the_base(tmp_path):
    """The box of a calibrated base excludes what an effect needs: the 500-sphere range twin's
    truth (40 MPa) lay below its box (74-297 MPa), so a check bounded to it reached 35.7 %."""
    from yadecal.diagnosis.linear_screen import boxed_around
    meas = standin.twin(tmp_path, TRUTH, ("interaction_range",))           # 14 MPa
    project = standin.base_project(150, free={"bond_tensile_strength": (20e6, 40e6),
                                              "contact_modulus": (10e9, 40e9)})
    d = standin.StandIn(None, meas, project, standin.BASE, effects=["interaction_range"], budget=2000,
                        log=lambda s: None)
    d._state = {}
    start = {"bond_tensile_strength": 30e6, "contact_modulus": 16e9, "bond_detection_factor": 1.4}
    c = Candidate(("interaction_range",), ["bond_detection_factor"], screened_error=0.1,
                  screened_point=start, curves=None, thetas=[2 / 3])
    d.screener.check(c, start, None, None, steps=2)
    assert c.checked_error < 0.02, c.evidence
    assert c.screened_point["bond_tensile_strength"] == pytest.approx(14e6, rel=0.05)
    # the box moves only where the points leave it
    boxed = boxed_around(project, [start, {**start, "bond_tensile_strength": 14e6}])
    assert boxed.free["bond_tensile_strength"] == (7e6, 40e6)
    assert boxed.free["contact_modulus"] == project.free["contact_modulus"]
    assert boxed_around(project, [{"bond_tensile_strength": 5e6}]).free["bond_tensile_strength"] == (2.5e6, 10e6)
