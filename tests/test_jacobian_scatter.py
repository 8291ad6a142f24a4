"""``workflows/jacobian_scatter.py``: what several packings' finite-difference Jacobians agree on
(its pure part), and its refusals before any DEM run."""
import numpy as np
import pytest

from _workflows import load_workflow


@pytest.fixture(scope="module")
def scatter():
    return load_workflow("jacobian_scatter")


def test_packings_that_agree_give_one_step_and_packings_that_disagree_say_so(scatter):
    rng = np.random.default_rng(3)
    J = rng.normal(size=(7, 3))
    r0 = J @ np.array([-0.1, 0.05, 0.2])          # a point the mean Jacobian's step can mend
    u0 = np.full(3, 0.5)
    same = scatter.agreement([r0, r0], [J, J], u0)
    assert [c["cosine"] for c in same["columns"]] == pytest.approx([1, 1, 1])
    assert same["step_cosines"] == pytest.approx([1, 1])
    assert same["step_mean"] == pytest.approx([0.1, -0.05, -0.2], abs=1e-6)
    assert same["packing_spread"] == 0
    # the second packing sees the first parameter backwards: its column's cosine is -1 and its
    # step leaves the mean Jacobian's direction
    J2 = J.copy()
    J2[:, 0] *= -1
    other = scatter.agreement([r0, r0 + 0.1], [J, J2], u0)
    assert other["columns"][0]["cosine"] == pytest.approx(-1)
    assert other["columns"][1]["cosine"] == pytest.approx(1)
    assert other["step_cosines"][0] < 0.99 and other["step_cosines"][1] < 0.99
    assert other["packing_spread"] == pytest.approx(0.1)
    # the check holds that parameter (the rule of gauss_newton.agreed_jacobian) and steps the others
    assert same["held"] == [] and same["step_held"] == pytest.approx(same["step_mean"])
    assert other["held"] == [0] and other["step_held"][0] == 0.0 and abs(other["step_held"][2]) > 0.05


def test_the_steps_start_from_the_residual_they_are_given(scatter):
    # as the check does: from the scaled point's predicted residual, not the packings' own
    J = np.eye(3)
    r = np.array([0.3, 0.3, 0.3])
    out = scatter.agreement([r, r], [J, J], np.full(3, 0.5), r_from=np.array([0.1, 0.0, -0.1]))
    assert out["step_mean"] == pytest.approx([-0.1, 0, 0.1], abs=1e-6)
    assert out["packing_spread"] == 0


def test_a_quantity_one_packing_could_not_simulate_is_left_out(scatter):
    J = np.eye(3)
    r = np.array([0.1, np.nan, -0.2])
    out = scatter.agreement([r, np.array([0.1, 0.3, -0.2])], [J, J], np.full(3, 0.5))
    assert np.isfinite(out["step_cosines"]).all()
    assert out["steps"][0] == pytest.approx([-0.1, 0, 0.2], abs=1e-6)


@pytest.mark.parametrize("args", [["--seeds", "1"], ["--seeds", "1,1"], ["--seeds", "one,two"]])
def test_too_few_packings_are_refused_before_any_file_is_read(scatter, args, tmp_path):
    with pytest.raises(SystemExit) as stop:
        scatter.main(["--calibration", str(tmp_path / "none.json"), "--measurements", str(tmp_path / "none.csv"),
                      "--store", str(tmp_path / "s"), *args])
    assert "--seeds" in str(stop.value) and "at least two different packings" in str(stop.value)


def test_a_step_outside_the_range_is_refused(scatter, tmp_path):
    with pytest.raises(SystemExit) as stop:
        scatter.main(["--calibration", "c.json", "--measurements", "m.csv", "--step", "0.8"])
    assert "--step 0.8" in str(stop.value)


def test_a_file_that_is_not_a_calibration_is_named(scatter, tmp_path):
    meas = tmp_path / "m.csv"
    meas.write_text("test,confining_pressure_MPa,property,value,std,unit\nucs,0,peak_stress,100,5,MPa\n")
    cal = tmp_path / "calibration.json"
    cal.write_text("{}")
    with pytest.raises(SystemExit) as stop:
        scatter.main(["--calibration", str(cal), "--measurements", str(meas), "--store", str(tmp_path / "s")])
    assert str(cal) in str(stop.value) and "not a yadecal calibration" in str(stop.value)
