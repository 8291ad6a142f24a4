"""LIGGGHTS granular laboratory: real LIGGGHTS runs (never skipped: a missing engine fails).

Sizes are small (500 grains) so that the whole file stays within a few minutes on two cores;
the packing is shared by the triaxial and oedometer tests through the run store.
"""
import json
import math
import shutil

import pytest
from click.testing import CliRunner

from yadecal.lab.engines.liggghts import LiggghtsEngine, box_plates, diagnose, plate_stl
from yadecal.lab.granular import GranularLab, GranularSpecimen, friction_envelope, mobilised_angle
from yadecal.lab.parameters import ParameterError

SPEC = GranularSpecimen(n_particles=500)
SAND = {"friction_angle": 26.57}                               # mu = 0.5, as PFC3D in Schöpfer et al.
ROLLING = dict(SAND, rolling_model="epsd2", rolling_strength=0.2)
# Cross-engine tolerance on the peak friction angle (same micro-parameters, cohesionless):
# the engines differ in contact law (linear vs Hertz) and, above all, in packing density
# (YADE's scenes/pack.py leaves porosity ~0.43 at 500 spheres, LIGGGHTS settles to ~0.37;
# docs/liggghts.md), so the check is loose and the porosities are printed with the angles.
CROSS_ENGINE_TOLERANCE_DEG = 8.0


@pytest.fixture(scope="module")
def glab(tmp_path_factory):
    assert shutil.which("liggghts"), "LIGGGHTS is not installed (apt-get install liggghts)"
    return GranularLab(tmp_path_factory.mktemp("lgstore"))


@pytest.fixture(scope="module")
def triax(glab):
    req = glab.request("triaxial_compression", material=SAND, specimen=SPEC,
                       conditions={"confining_pressure": 1e5})
    return glab, req, glab.run(req)


# ---------------------------------------------------------------------------------------------
def test_engine_version():
    assert LiggghtsEngine().version == "3.8.0"


def test_stl_plate(tmp_path):
    p = plate_stl(tmp_path / "p.stl", "x", 0.05, (0.0, 0.0), (0.1, 0.2), name="xhi")
    text = p.read_text()
    assert text.startswith("solid xhi") and text.count("facet normal") == 2
    assert "vertex 0.05 0.1 0.2" in text
    plates = box_plates(tmp_path, (0, 0, 0), (1, 1, 2), 0.1, 0.2)
    assert sorted(plates) == sorted(["bot", "top", "xhi", "xlo", "ylo", "yhi"])


def test_parameter_errors_name_the_parameter(glab):
    with pytest.raises(ParameterError, match="restitution"):
        glab.request("triaxial_compression", material={"restitution": 1.5})
    with pytest.raises(ParameterError, match="rolling_model"):
        glab.request("triaxial_compression", material={"rolling_model": "bogus"})
    with pytest.raises(ParameterError, match="bond_tensile_strength"):
        glab.request("triaxial_compression", material={"bond_tensile_strength": 1e6})
    with pytest.raises(ParameterError, match="ucs"):
        glab.request("ucs")


def test_packing_reports_solid_fraction(glab):
    res = glab.run(glab.request("pack", specimen=SPEC))
    assert res.ok, res.message
    p = res.properties
    assert p["n_particles"] == 500
    assert 0.55 < p["solid_fraction"] < 0.66, p          # frictionless settling: dense
    assert 0.5 < p["solid_fraction_bulk"] <= p["solid_fraction"] + 0.02


def test_triaxial_servo_and_friction_angle(triax):
    glab, req, res = triax
    assert res.ok, res.message
    p = res.properties
    # sigma3 (mean of the four lateral plates, 200-step averages, after 0.5 % axial strain)
    assert p["servo_deviation_lateral_mean_max"] < 0.005, p
    assert p["servo_deviation_mean"] < 0.005, p
    assert abs(p["confining_pressure"] / 1e5 - 1) < 0.005
    assert 22 < p["friction_angle_peak"] < 36, p
    assert p["friction_angle_critical"] < p["friction_angle_peak"] + 0.5
    s1, s3 = p["peak_stress"], p["confining_pressure"]
    assert p["friction_angle_peak"] == pytest.approx(float(mobilised_angle(s1, s3)), abs=1e-6)
    assert 0.3 < p["porosity"] < 0.45


def test_second_run_is_cached(triax):
    glab, req, res = triax
    again = glab.run(req)
    assert again.cached and again.key == res.key and again.properties == res.properties
    rec = glab.store.get(res.key)
    assert rec["engine"] == "liggghts 3.8.0" and rec["request"]["test"] == "triaxial_compression"


def test_rolling_resistance_raises_friction_angle(triax):
    glab, _, plain = triax
    rolled = glab.run(glab.request("triaxial_compression", material=ROLLING, specimen=SPEC))
    assert rolled.ok, rolled.message
    assert rolled.properties["friction_angle_peak"] > plain.properties["friction_angle_peak"] + 3


def test_oedometer_k0_plausible(glab):
    res = glab.run(glab.request("uniaxial_strain", material=SAND, specimen=SPEC))
    assert res.ok, res.message
    p = res.properties
    assert 1e6 < p["constrained_modulus"] < 1e9, p
    assert 0.15 < p["k0"] < 0.7, p
    assert p["axial_stress_final"] > 2e5


def test_mohr_coulomb_fit():
    s3 = [1e5, 2e5, 4e5]
    n = (1 + math.sin(math.radians(30))) / (1 - math.sin(math.radians(30)))
    fit = friction_envelope(s3, [n * s for s in s3])
    assert fit["friction_angle"] == pytest.approx(30, abs=1e-9)
    assert fit["cohesion"] == pytest.approx(0, abs=1e-6)


# --- failure detection ------------------------------------------------------------------------
def test_missing_stl_is_a_failure_without_error_line(glab, tmp_path):
    engine = glab.engine
    pack = glab.run(glab.request("pack", specimen=SPEC))
    cmd = (glab.store.run_dir(pack.key) / "command.txt").read_text().split()
    variables = {cmd[i + 1]: cmd[i + 2] for i, tok in enumerate(cmd) if tok == "-var"}
    variables["stl_xhi"] = str(tmp_path / "no_such_plate.stl")
    variables.update(restart=str(tmp_path / "r.restart"), dump=str(tmp_path / "d.dump"))
    out = engine.run_deck("pack.in", variables, tmp_path / "run", atoms_expected=500)
    assert not out.ok and "missing STL" in out.failure and "no_such_plate.stl" in out.failure
    assert out.returncode == 1
    # buffered stdout (no stdbuf) loses the ERROR line: still named as a missing STL
    reason, _ = diagnose(1, "Reading STL file\n", files=(str(tmp_path / "gone.stl"),))
    assert reason.startswith("missing STL file") and "no ERROR line" in reason
    reason, _ = diagnose(1, "LIGGGHTS (Version ...)\n")
    assert "without an ERROR line" in reason


def test_error_line_is_a_failure(glab, tmp_path):
    deck = tmp_path / "bad.in"
    deck.write_text("units si\natom_style granular\nfix x all no_such_style\n")
    out = glab.engine.run_deck(deck, {}, tmp_path / "run")
    assert not out.ok and out.failure.startswith("LIGGGHTS ERROR")


def test_atom_loss_is_a_failure(glab, tmp_path):
    """An absurd insertion velocity: grains fly out of the container and the box, LIGGGHTS
    drops them (thermo_modify lost ignore) and exits 0."""
    pack = glab.run(glab.request("pack", specimen=SPEC))
    cmd = (glab.store.run_dir(pack.key) / "command.txt").read_text().split()
    variables = {cmd[i + 1]: cmd[i + 2] for i, tok in enumerate(cmd) if tok == "-var"}
    variables.update(ins_vz=500.0, settle_max=1, restart=str(tmp_path / "r.restart"),
                     dump=str(tmp_path / "d.dump"))
    out = glab.engine.run_deck("pack.in", variables, tmp_path / "run", atoms_expected=500)
    assert out.returncode == 0
    assert not out.ok and out.failure.startswith("atom loss"), out.failure


def test_diagnose_segfault_and_timeout():
    reason, _ = diagnose(139, "Loop time of 1 on 1 procs for 10 steps with 5 atoms")
    assert "segmentation fault" in reason
    reason, _ = diagnose(-11, "")
    assert "segmentation fault" in reason
    reason, _ = diagnose(None, "", timed_out=True, wall_time_s=3)
    assert reason.startswith("timed out")


def test_failed_run_is_stored_with_reason(glab):
    req = glab.request("triaxial_compression", material=dict(SAND, friction_angle=20.0), specimen=SPEC)
    res = glab.run(req, timeout=2)          # killed by the timeout: a stored failure
    assert not res.ok and "timed out" in res.message
    rec = glab.store.get(res.key)
    assert rec["status"] == "failed" and "timed out" in rec["message"]
    # a timeout is the environment's failure: recorded, but the next call computes the run again
    assert (rec["failure_kind"], rec["reason"]) == ("environment", "timed_out")
    assert glab.store.reusable(res.key) is None


# --- the command line --------------------------------------------------------------------------
def test_cli_run_liggghts(triax, tmp_path):
    from yadecal.cli.lab import run_cmd
    glab, _, res = triax
    out = tmp_path / "out.json"
    r = CliRunner().invoke(run_cmd, ["triaxial_compression", "--engine", "liggghts", "--particles", "500",
                                     "--set", "confining_pressure=1e5", "--set", "friction_angle=26.57",
                                     "--store", str(glab.store.root), "--json", str(out)])
    assert r.exit_code == 0, r.output
    data = json.loads(out.read_text())
    assert data["cached"] and data["run_id"] == res.key
    assert "peak_stress" in data["properties"] and "friction_angle_peak" in data["properties"]


# --- cross-engine check -----------------------------------------------------------------------
def test_cross_engine_peak_friction_angle(triax, lab):
    """The same cohesionless micro-parameters in YADE (CohFrictMat without bonds) and LIGGGHTS:
    peak friction angles within CROSS_ENGINE_TOLERANCE_DEG; rolling resistance raises both."""
    from yadecal.lab.specimen import Specimen
    glab, _, lg = triax
    base = {"bond_tensile_strength": 0, "bond_shear_strength": 0, "unbonded_fraction": 1.0,
            "friction_angle": 26.57, "contact_modulus": 1e8}
    cond = {"confining_pressure": 1e5, "strain_rate": 0.5, "max_strain": 0.06}
    spec = Specimen(n_particles=500)
    y_plain = lab.run(lab.request("triaxial_compression", material=base, conditions=cond, specimen=spec))
    # YADE etaRoll bounds the moment by eta min(R) |Fn|, LIGGGHTS by mu_r R1R2/(R1+R2) |Fn|:
    # eta = 0.1 matches mu_r = 0.2 for equal spheres
    y_roll = lab.run(lab.request("triaxial_compression", specimen=spec, conditions=cond,
                                 material=dict(base, rolling_stiffness=1.0, rolling_strength=0.1)))
    lg_roll = glab.run(glab.request("triaxial_compression", material=ROLLING, specimen=SPEC))
    assert y_plain.ok and y_roll.ok and lg_roll.ok
    phi = {}
    for name, res in (("yade", y_plain), ("yade_rolling", y_roll)):
        p = res.properties
        phi[name] = float(mobilised_angle(p["peak_stress"], p["confining_pressure"]))
    phi["liggghts"] = lg.properties["friction_angle_peak"]
    phi["liggghts_rolling"] = lg_roll.properties["friction_angle_peak"]
    print("peak friction angles (deg):", {k: round(v, 1) for k, v in phi.items()},
          "porosity yade", y_plain.properties.get("porosity"), "liggghts", lg.properties["porosity"])
    assert abs(phi["yade"] - phi["liggghts"]) < CROSS_ENGINE_TOLERANCE_DEG
    assert phi["yade_rolling"] > phi["yade"] + 3
    assert phi["liggghts_rolling"] > phi["liggghts"] + 3


# --- use in calibration: a measured test run on LIGGGHTS (project `engines:`) ------------------
GRANULAR_PROJECT = {"engines": {"triaxial_compression": "liggghts"},
                    "free": {"friction_angle": [20, 45], "compaction_friction_deg": [0, 30]},
                    "liggghts": {"rolling_model": "off"},
                    "specimen": {"n_particles": 500}, "engine": {"workers": 1}}


def test_project_engines_validation():
    """Pure Python: the project file's engine selection is checked, errors name the field."""
    from yadecal.calibration.project import project_from_mapping
    p = project_from_mapping(GRANULAR_PROJECT)
    assert p.engine_of("triaxial_compression") == "liggghts" and p.engine_of("ucs") == "yade"
    assert project_from_mapping(p.to_dict()).engines == p.engines          # round trip
    # bare `off` in YAML is False: read as the choice "off"
    assert project_from_mapping(dict(GRANULAR_PROJECT, liggghts={"rolling_model": False})).liggghts == {
        "rolling_model": "off"}
    mat = p.granular_material({"friction_angle": 33.0, "compaction_friction_deg": 10.0})
    assert mat["friction_angle"] == 33.0 and mat["contact_modulus"] == 1e8   # granular default, not YADE's
    assert p.granular_specimen_for({"friction_angle": 33.0, "compaction_friction_deg": 10.0}, 4) == \
        GranularSpecimen(n_particles=500, seed=4, compaction_friction_deg=10.0)
    bad = [({"engines": {"ucs": "liggghts"}}, "engines: ucs: LIGGGHTS has no bonds"),
           ({"engines": {"triaxial_compression": "pfc"}}, "engines: triaxial_compression: engine 'pfc' unknown"),
           ({"engines": {"triaxial": "liggghts"}}, "engines: unknown test 'triaxial'"),
           ({"engines": "liggghts"}, "engines: must be a mapping"),
           ({"liggghts": {"rolling_model": "spring"}}, "liggghts: rolling_model = 'spring'"),
           ({"liggghts": {"youngs": 1e8}}, "liggghts: unknown micro-parameter 'youngs'"),
           ({"liggghts": {"max_strain": 5.0}}, "liggghts: max_strain"),
           ({"free": {"rolling_strength": [0.1, 3.0]}}, r"free: rolling_strength \(LIGGGHTS range\)"),
           ({"specimen": {"n_particles": 500, "psd": "power_law"}}, "specimen: LIGGGHTS tests need a plain prism"),
           ({"engines": {}, "liggghts": {"rolling_model": "epsd2"}}, "no test runs on LIGGGHTS")]
    for change, message in bad:
        with pytest.raises(ParameterError, match=message):
            project_from_mapping({**GRANULAR_PROJECT, **change})


def test_measurements_granular_friction_angle(tmp_path):
    from yadecal.calibration.measurements import MeasurementError, load_measurements
    f = tmp_path / "m.csv"
    f.write_text("test,confining_pressure_MPa,property,value,unit\n"
                 "triaxial_compression,0.1,friction_angle_peak,30,deg\n"
                 "triaxial_compression,0.1,porosity,0.37,-\n")
    m = load_measurements(f)
    assert [(r.key, r.value) for r in m] == [("triaxial_compression_p0.1_friction_angle_peak", 30.0),
                                             ("triaxial_compression_p0.1_porosity", 0.37)]
    assert m.conditions() == [("triaxial_compression", 1e5, None)]        # one run serves both
    f.write_text("test,confining_pressure_MPa,property,value,unit\n"
                 "triaxial_compression,0.1,friction_angle_peak,95,deg\n"
                 "ucs,0,porosity,0.37,-\n"
                 "triaxial_compression,0.1,porosity,1.4,-\n")
    with pytest.raises(MeasurementError) as err:
        load_measurements(f)
    text = str(err.value)
    assert "m.csv:2: value: friction angle 95.0 deg" in text
    assert "m.csv:3: property: a ucs test does not give porosity" in text
    assert "m.csv:4: value: porosity 1.4 outside (0, 1)" in text


def test_calibrator_runs_liggghts_test_from_the_project(triax, tmp_path):
    """A project with `engines: {triaxial_compression: liggghts}` through the Calibrator: the
    request is keyed as a direct GranularLab run (the fixture's run is served from the store),
    a higher grain friction gives a higher peak friction angle, a repeat runs nothing."""
    from yadecal.calibration.calibrate import Calibrator
    from yadecal.lab.laboratory import Laboratory
    from yadecal.calibration.measurements import load_measurements
    from yadecal.calibration.project import project_from_mapping
    glab, req, res = triax
    f = tmp_path / "m.csv"
    f.write_text("test,confining_pressure_MPa,property,value,unit\n"
                 "triaxial_compression,0.1,friction_angle_peak,30,deg\n"
                 "triaxial_compression,0.1,porosity,0.37,-\n")
    project = project_from_mapping(GRANULAR_PROJECT)
    cal = Calibrator(Laboratory(glab.store), project, load_measurements(f), progress=False)
    points = [({"friction_angle": SAND["friction_angle"], "compaction_friction_deg": 0.0}, 1),
              ({"friction_angle": 40.0, "compaction_friction_deg": 0.0}, 1)]
    assert cal.requests(*points[0])[("triaxial_compression", 1e5, None)].key("3.8.0") == res.key
    responses, failed = cal.evaluate(points, "two friction angles")
    assert not failed, failed
    assert (cal.dem_runs, cal.cached_runs) == (1, 1)
    phi = [r["triaxial_compression_p0.1_friction_angle_peak"] for r in responses]
    porosity = [r["triaxial_compression_p0.1_porosity"] for r in responses]
    print("Calibrator on LIGGGHTS: friction 26.57 / 40 deg -> peak", phi, "porosity", porosity)
    assert phi[0] == pytest.approx(res.properties["friction_angle_peak"])
    assert phi[1] > phi[0] + 2.0
    assert porosity[0] == pytest.approx(porosity[1], abs=1e-3)     # one shared packing
    cal.evaluate(points, "again")         # a repeat runs nothing and counts no run twice
    assert (cal.dem_runs, cal.cached_runs) == (1, 1)
