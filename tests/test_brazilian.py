"""The Brazilian test's failure load and its jaws (issue 15): the rules on made-up curves and
crack logs, and one small disc between ISRM curved jaws on YADE."""
import pytest

from yadecal.lab.scenes.curves import SPLIT_BINS, SPLIT_SPAN, first_drop_index, through_crack_iteration


def _rows(stresses, broken):
    return [{"axial_stress": s, "broken_bonds_tensile": b, "broken_bonds_shear": 0} for s, b in zip(stresses, broken)]


def test_first_drop_is_the_maximum_before_the_first_major_fall_once_bonds_break():
    # a seating wobble (no bond broken yet) is not a drop; the fall at index 5 is
    rows = _rows([0, 5, 2, 8, 10, 8.5, 12, 3], [0, 0, 0, 1, 6, 10, 12, 40])
    assert first_drop_index(rows, 0.10, n_bonds=100) == 4
    assert first_drop_index(rows, 0.20, n_bonds=100) == 6     # 8.5 is only 15 % below 10
    assert first_drop_index(rows[:7], 0.5, n_bonds=100) == 6  # never falls: the maximum


def test_a_jaw_narrower_than_the_disc_is_refused_before_any_run(tmp_path):
    from yadecal.lab.laboratory import Laboratory
    from yadecal.lab.parameters import ParameterError
    lab = Laboratory(tmp_path)
    with pytest.raises(ParameterError, match="jaw_radius_ratio = 0.8"):
        lab.request("brazilian", conditions={"jaw_radius_ratio": 0.8})
    assert lab.request("brazilian", conditions={"jaw_radius_ratio": 1.5}).conditions["jaw_radius_ratio"] == 1.5


def test_a_through_crack_needs_every_bin_of_the_loaded_diameter():
    d, centre = 1.0, (0.5, 0.5)
    width = SPLIT_SPAN * d / SPLIT_BINS
    ys = [centre[1] - 0.5 * SPLIT_SPAN * d + (k + 0.5) * width for k in range(SPLIT_BINS)]
    line = [(100 + k, 0.5 + 0.01 * (-1) ** k, y, "tensile") for k, y in enumerate(ys)]
    assert through_crack_iteration(line, centre, d) == 100 + SPLIT_BINS - 1
    # shear cracks, or cracks off the loaded diameter, do not complete it
    assert through_crack_iteration(line[:-1] + [(999, 0.5, ys[-1], "shear")], centre, d) is None
    assert through_crack_iteration(line[:-1] + [(999, 0.8, ys[-1], "tensile")], centre, d) is None
    # order by iteration, not by list position
    assert through_crack_iteration(list(reversed(line)), centre, d) == 100 + SPLIT_BINS - 1


# --- on YADE: a 170-sphere disc (6 spheres across), a few seconds each -------------------------

BONDS = {"bond_tensile_strength": 20e6, "bond_shear_strength": 200e6, "contact_modulus": 250e9,
         "stiffness_ratio": 2.0, "friction_angle": 30.0}


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    from yadecal.lab.laboratory import Laboratory
    return Laboratory(tmp_path_factory.mktemp("store"))


def _disc():
    from yadecal.lab.specimen import Specimen
    return Specimen(n_particles=500).like("disc", 0.06, 0.03)


def _curve(path):
    import csv
    return [{k: float(v) for k, v in r.items()} for r in csv.DictReader(open(path))]


@pytest.mark.parametrize("jaws", [0.0, 1.5])
def test_the_disc_reports_the_load_at_which_it_failed_at_its_centre(lab, jaws):
    import json
    from pathlib import Path
    from yadecal.lab.scenes.curves import brazilian_failure
    r = lab.run(lab.request("brazilian", material=BONDS, specimen=_disc(), conditions={"jaw_radius_ratio": jaws}))
    assert r.ok, r.message
    p = r.properties
    assert 0 < p["tensile_strength"] <= p["tensile_strength_peak"]
    assert p["strain_at_failure"] <= p["strain_at_peak"]
    assert p["brazilian_valid"] in (0.0, 1.0) and p["centre_zone_bonds"] > 0 and p["jaw_zone_bonds"] > 0
    # the same rule, applied again to the run's own crack log, finds the same load
    rows = _curve(r.curve)
    run_dir = Path(r.curve).parent
    spec = json.loads(Path(json.loads((run_dir / "run.json").read_text())["specimen"]).read_text())
    lo, hi = spec["box_min"], spec["box_max"]
    import csv
    cracks = [(int(c["iteration"]), float(c["x"]), float(c["y"]), c["mode"]) for c in csv.DictReader(open(run_dir / "cracks.csv"))]
    it, valid = brazilian_failure(cracks, {"centre": p["centre_zone_bonds"], "jaw": p["jaw_zone_bonds"]},
                                  (0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1])), hi[1] - lo[1])
    assert it is not None and float(valid) == p["brazilian_valid"]
    strain = next(float(c["axial_strain"]) for c in csv.DictReader(open(run_dir / "cracks.csv")) if int(c["iteration"]) == it)
    assert min(rows, key=lambda row: abs(row["axial_strain"] - strain))["axial_stress"] == pytest.approx(p["tensile_strength"])
    # the jaws start at the disc, without overlapping it: no load spike at the first step, and
    # the first load within a hundredth of a sphere radius of travel
    assert rows[0]["axial_stress"] < 0.05 * p["tensile_strength_peak"]
    first = next(row for row in rows if row["axial_stress"] > 0)
    assert first["axial_strain"] * (hi[1] - lo[1]) < 0.01 * p["mean_radius"]


def test_measurements_may_name_the_brazilian_peak_and_only_for_the_brazilian(tmp_path):
    """tensile_strength is the load at which the disc failed at its centre; the peak of the
    whole curve is tensile_strength_peak, a Brazilian property only, in stress units."""
    from yadecal.calibration.calibrate import simulated_value
    from yadecal.calibration.measurements import MeasurementError, load_measurements
    from yadecal.calibration.scaling import dimension
    from types import SimpleNamespace
    head = "test,confining_pressure_MPa,property,value,unit\n"
    ok = tmp_path / "ok.csv"
    ok.write_text(head + "brazilian,0,tensile_strength,6.65,MPa\nbrazilian,0,tensile_strength_peak,9.1,MPa\n")
    m = load_measurements(ok)
    assert [x.property for x in m] == ["tensile_strength", "tensile_strength_peak"]
    assert m.rows[1].value == pytest.approx(9.1e6) and m.conditions() == [("brazilian", 0.0, None)]
    run = SimpleNamespace(ok=True, properties={"tensile_strength": 6e6, "tensile_strength_peak": 9e6})
    assert simulated_value(m.rows[1], {("brazilian", 0.0, None): run}) == 9e6
    assert dimension("tensile_strength_peak") == (1, 0)          # scales with the bond strength
    bad = tmp_path / "bad.csv"
    bad.write_text(head + "direct_tension,0,tensile_strength_peak,9.1,MPa\n")
    with pytest.raises(MeasurementError, match="direct_tension test does not give tensile_strength_peak"):
        load_measurements(bad)
