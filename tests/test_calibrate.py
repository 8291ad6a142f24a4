"""The calibration loop end to end on real YADE, on a twin experiment small enough for CI:
measurements made by the DEM at known micro-parameters; the loop must recover them, write
calibration.json and the report, and re-run from the store with zero new DEM runs."""
import json

import pytest
import yaml
from click.testing import CliRunner

from yadecal.cli.main import main
from yadecal.diagnosis.twin import make_twin, base_project

TRUTH = {"bond_tensile_strength": 23e6, "bond_shear_strength": 23e6, "contact_modulus": 26e9,
         "stiffness_ratio": 2.0, "friction_angle": 30.0}
QUANTITIES = [("ucs", 0.0, None, "peak_stress"), ("ucs", 0.0, None, "youngs_modulus")]


@pytest.fixture(scope="module")
def twin(lab, tmp_path_factory):
    d = tmp_path_factory.mktemp("twin")
    project = base_project(150)
    # measured on packings the calibration never uses; std = their seed scatter
    path = make_twin(lab, project, TRUTH, d / "measurements.csv", quantities=QUANTITIES, noise=0.0,
                     seeds=(101, 102, 103))
    proj = {"free": {"bond_tensile_strength": [10e6, 40e6], "contact_modulus": [10e9, 40e9]},
            "fixed": {"stiffness_ratio": 2.0, "friction_angle": 30.0},
            "tied": {"bond_shear_strength": {"to": "bond_tensile_strength", "factor": 1.0}},
            "specimen": {"n_particles": 150}, "design": {"kind": "central_composite", "centre_points": 3},
            "tolerance": 0.03, "max_iterations": 2, "budget": 80}
    (d / "project.yaml").write_text(yaml.safe_dump(proj))
    return d, path


def calibrate(lab, d, path, out, *extra):
    r = CliRunner().invoke(main, ["calibrate", "--measurements", str(path), "--project", str(d / "project.yaml"),
                                  "--store", str(lab.store.root), "--out", str(out), "--quiet", *extra],
                           catch_exceptions=False)
    assert r.exit_code == 0, r.output
    return json.loads((out / "calibration.json").read_text()), r.output


def test_twin_calibration_recovers_parameters_and_reruns_from_the_store(lab, twin, tmp_path):
    d, path = twin
    cal, out = calibrate(lab, d, path, tmp_path / "a")
    assert set(cal) >= {"parameters", "comparison", "error", "dem_runs", "cached_runs", "iterations"}
    assert cal["dem_runs"] > 0
    for row in cal["comparison"]:
        assert set(row) >= {"test", "confining_pressure_MPa", "joint_dip_deg", "property", "measured",
                            "simulated", "simulated_std", "relative_error"}
    # 150 spheres scatter far more than the 3 % tolerance: the match is within the measurements'
    # uncertainty, the calibration says it is not resolved, and the parameters are near the truth
    assert all(abs(row["z"]) <= 2 for row in cal["comparison"]), out
    assert cal["resolved"] is False and not cal["converged"] and "resolution too coarse" in out
    p, ci = cal["parameters"], cal["parameter_intervals"]
    for k in ("bond_tensile_strength", "contact_modulus"):   # the truth inside the 95 % interval
        assert ci[k]["low"] < TRUTH[k] < ci[k]["high"], (k, p[k], ci[k])
    html = (tmp_path / "a" / "report.html").read_text()
    assert "Measured vs simulated" in html and "data:image/png;base64" in html
    again, _ = calibrate(lab, d, path, tmp_path / "b")
    assert again["dem_runs"] == 0 and again["cached_runs"] > 0
    assert again["parameters"] == pytest.approx(cal["parameters"])


def test_budget_stops_the_loop_with_a_reason(lab, twin, tmp_path):
    d, path = twin
    r = CliRunner().invoke(main, ["calibrate", "--measurements", str(path), "--project", str(d / "project.yaml"),
                                  "--store", str(tmp_path / "fresh"), "--budget", "3", "--out",
                                  str(tmp_path / "c"), "--quiet"])
    assert r.exit_code == 1 and "budget exhausted" in r.output and "Traceback" not in r.output
    cal = json.loads((tmp_path / "c" / "calibration.json").read_text())     # the best validated point so far
    assert cal["incomplete"] and cal["left_undone"] and cal["dem_runs"] == 3 and cal["parameters"]


def ucs_file(tmp_path, rows):
    path = tmp_path / "ucs.csv"
    path.write_text("test,confining_pressure_MPa,property,value,unit,std\n" + "".join(f"ucs,0,{r}\n" for r in rows))
    return path


@pytest.mark.parametrize("rows", [["peak_stress,60,MPa,3"], ["peak_stress,60,MPa,3", "youngs_modulus,15,GPa,0.5"]])
def test_one_or_two_measured_properties_calibrate_with_a_plan(lab, tmp_path, rows):
    """Issue 17 item 7: a file with only a UCS peak (or peak and E) calibrates: one or two
    free parameters, both scales, found in closed form from the pilot and validation rounds."""
    path = ucs_file(tmp_path, rows)
    r = CliRunner().invoke(main, ["calibrate", "--measurements", str(path), "--particles", "150", "--budget", "7",
                                  "--tolerance", "0.3", "--workers", "1", "--store", str(lab.store.root),
                                  "--out", str(tmp_path / "o"), "--quiet"], catch_exceptions=False)
    assert r.output.startswith("budget plan, 7 DEM runs: pilot 1"), r.output
    cal = json.loads((tmp_path / "o" / "calibration.json").read_text())
    assert cal["method"] == "scaled" and cal["dem_runs"] <= 6
    assert set(cal["project"]["free"]) == ({"bond_tensile_strength"} if len(rows) == 1 else
                                           {"bond_tensile_strength", "contact_modulus"})
    for row in cal["comparison"]:
        assert row["seeds"] >= 3 and row["simulated_se"] is not None
        assert set(cal["resolution"][row["key"]]) >= {"sd", "se", "resolved", "seeds_needed"}
    assert r.exit_code == (0 if cal["complete"] else 1), r.output


def test_a_budget_below_one_validation_is_refused_before_any_dem_run(tmp_path):
    path = ucs_file(tmp_path, ["peak_stress,60,MPa,3"])
    for cmd in (["calibrate", "--budget", "2"], ["diagnose", "--budget", "5"]):
        r = CliRunner().invoke(main, [*cmd, "--measurements", str(path), "--particles", "150",
                                      "--store", str(tmp_path / "fresh"), "--out", str(tmp_path / "o")])
        assert r.exit_code == 2 and "Traceback" not in r.output, r.output
        assert "does not cover the pilot run" in r.output or "less than a pilot" in r.output
    assert not (tmp_path / "fresh" / "runs").exists()



def test_bad_measurements_fail_before_any_dem_run(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("test,confining_pressure_MPa,property,value,unit\nucs,0,peak_stress,-3,MPa\n")
    r = CliRunner().invoke(main, ["calibrate", "--measurements", str(bad), "--store", str(tmp_path / "s"),
                                  "--out", str(tmp_path / "o")])
    assert r.exit_code == 2 and f"{bad}:2: value" in r.output
    assert not (tmp_path / "s" / "runs").exists()


def test_project_file_errors_name_the_field(tmp_path):
    from yadecal.lab.parameters import ParameterError
    from yadecal.calibration.project import load_project
    p = tmp_path / "p.yaml"
    p.write_text("free: {bond_strenght: [1, 2]}\n")
    with pytest.raises(ParameterError, match="bond_strenght"):
        load_project(p)
    p.write_text("free: {bond_tensile_strength: [5e7, 1e7]}\n")
    with pytest.raises(ParameterError, match="must exceed low"):
        load_project(p)
    p.write_text("budgett: 3\n")
    with pytest.raises(ParameterError, match="budgett"):
        load_project(p)
