"""``workflows/factor_grid.py``: the full-factorial grid over a candidate's dimensionless factors
(pure parts, and its refusals before any DEM run)."""
from pathlib import Path

import pytest

from _workflows import load_workflow


@pytest.fixture(scope="module")
def grid():
    return load_workflow("factor_grid")


def test_every_combination_with_the_shear_bond_strength_from_its_ratio(grid):
    at = grid.parse_at("bond_tensile_strength=4e6,bond_shear_strength=50e6,friction_angle=23,clump_aspect=1.5")
    points = grid.grid_points(at, grid.parse_grid("stiffness_ratio=3,5; bond_strength_ratio=4,12"))
    assert len(points) == 4
    assert [(p["stiffness_ratio"], p["bond_shear_strength"]) for p in points] == \
        [(3, 16e6), (3, 48e6), (5, 16e6), (5, 48e6)]
    assert all(p["friction_angle"] == 23 and "bond_strength_ratio" not in p for p in points)
    assert grid.effects_of(points[0]) == ["grain_shape"]


@pytest.mark.parametrize("args, words", [
    (["--at", "bond_tensile_strength=4e6", "--grid", "kn_ks=1,2"], "'kn_ks' is not a micro-parameter"),
    (["--at", "friction_angle=20", "--grid", "bond_strength_ratio=4"], "needs bond_tensile_strength in --at"),
    (["--at", "bond_tensile_strength=4e6", "--grid", "friction_angle=20,30"], "--at must give contact_modulus"),
    (["--at", "bond_tensile_strength=4e6,contact_modulus=1e11", "--grid", "friction_angle=20", "--rescale", "-1"],
     "--rescale -1 must be 0 or more"),
    (["--at", "friction_angle=twenty", "--grid", "stiffness_ratio=2"], "--at: 'friction_angle=twenty'"),
    (["--at", "friction_angle=20", "--grid", "stiffness_ratio="], "gives no value"),
])
def test_bad_input_is_refused_in_one_sentence_before_any_run(grid, args, words, tmp_path):
    with pytest.raises(SystemExit) as stop:
        grid.main(args + ["--store", str(tmp_path / "store")])
    assert words in str(stop.value)
    assert not (tmp_path / "store").exists()


def test_unseen_packings_that_the_grid_uses_are_refused_before_any_run(grid, tmp_path):
    with pytest.raises(SystemExit) as stop:
        grid.main(["--at", "bond_tensile_strength=4e6,contact_modulus=1e11", "--grid", "friction_angle=20",
                   "--unseen", "2,3", "--store", str(tmp_path / "store")])
    assert "--unseen 2,3 overlaps the packings the grid and its confirmations run on (1, 2)" in str(stop.value)
    assert not list((tmp_path / "store").glob("runs/*"))


def test_several_packings_are_averaged_per_property_where_their_runs_succeeded(grid):
    from types import SimpleNamespace as Run
    ucs, tri = ("ucs", 0.0, None), ("triaxial_compression", 1e7, None)
    one = {ucs: Run(ok=True, properties={"peak_stress": 100e6, "confining_pressure": 0.0, "shape": "cylinder"}),
           tri: Run(ok=False, properties={})}
    two = {ucs: Run(ok=True, properties={"peak_stress": 140e6, "confining_pressure": 0.0}),
           tri: Run(ok=False, properties={})}
    mean = grid.mean_runs([one, two])
    assert mean[ucs].ok and mean[ucs].properties == {"peak_stress": 120e6, "confining_pressure": 0.0}
    assert not mean[tri].ok


def test_ucs_over_t_reads_the_ucs_even_beside_triaxial_peaks(grid, tmp_path):
    """The 7-quantity kind of data (UCS, E, nu, T, triaxial peaks): UCS/T is the UCS test's peak
    over the tension, as compare reports it, not a triaxial peak of the same property name."""
    from types import SimpleNamespace as Run
    from yadecal.calibration.measurements import load_measurements
    path = tmp_path / "m.csv"
    path.write_text("test,confining_pressure_MPa,property,value,unit\nucs,0,peak_stress,100,MPa\n"
                    "ucs,0,poissons_ratio,0.2,-\ndirect_tension,0,tensile_strength,10,MPa\n"
                    "triaxial_compression,5,peak_stress,150,MPa\n")
    meas = load_measurements(path)
    runs = {("ucs", 0.0, None): Run(ok=True, properties={"peak_stress": 80e6, "poissons_ratio": 0.25}),
            ("direct_tension", 0.0, None): Run(ok=True, properties={"tensile_strength": 8e6}),
            ("triaxial_compression", 5e6, None): Run(ok=True, properties={"peak_stress": 120e6})}
    d = grid.derived(meas, runs)
    assert d["ucs_over_t"] == pytest.approx(10.0) and d["poissons_ratio"] == 0.25 and d["gain"] is None


def test_a_calibration_that_cannot_be_read_is_named_before_any_run(grid, tmp_path):
    bad = tmp_path / "base_calibration.json"
    bad.write_text("{not json")
    with pytest.raises(SystemExit) as stop:
        grid.main(["--at", "friction_angle=20", "--grid", "stiffness_ratio=2", "--calibration", str(bad),
                   "--store", str(tmp_path / "store")])
    assert str(bad) in str(stop.value) and "cannot read the calibration" in str(stop.value)
    assert not (tmp_path / "store").exists()


def test_the_truth_check_runs_the_twin_s_truth_on_the_diagnosing_model(tmp_path, monkeypatch):
    """default_diagnose.py --truth-check: the base truth in --at, the hidden effect on the grid,
    the project of the diagnosis's own base calibration, its error read back."""
    import json
    dd = load_workflow("default_diagnose")
    seen = []

    def call(cmd):
        seen.append(cmd)
        out = Path(cmd[cmd.index("--out") + 1])
        out.mkdir(parents=True)
        (out / "grid.json").write_text(json.dumps({"confirmed": [{"error": 0.058, "failing": 0, "predicted": 0.023}]}))
        return 0
    monkeypatch.setattr(dd.subprocess, "call", call)
    monkeypatch.delenv("YADECAL_STORE", raising=False)
    out = dd.truth_check(tmp_path, {**dd.TRUTH, "bond_detection_factor": 1.3}, {})
    cmd = seen[0]
    assert cmd[cmd.index("--calibration") + 1] == str(tmp_path / "diagnosis" / "base_calibration.json")
    assert cmd[cmd.index("--grid") + 1] == "bond_detection_factor=1.3"
    assert "bond_tensile_strength=4e+07" in cmd[cmd.index("--at") + 1]
    assert out["error"] == 0.058 and out["hidden"] == {"bond_detection_factor": 1.3}
    shape = dd.truth_check(tmp_path / "gs", dict(dd.TRUTH), {"clump_aspect": 1.6})     # a specimen factor
    assert seen[1][seen[1].index("--grid") + 1] == "clump_aspect=1.6" and shape["error"] == 0.058


def test_a_truth_check_without_a_hidden_effect_is_refused_before_any_run(tmp_path, monkeypatch, capsys):
    dd = load_workflow("default_diagnose")
    monkeypatch.setattr("sys.argv", ["default_diagnose.py", "--effect", "none", "--truth-check",
                                     "--out", str(tmp_path / "out")])
    with pytest.raises(SystemExit):
        dd.main()
    assert "--truth-check needs a hidden effect" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()
