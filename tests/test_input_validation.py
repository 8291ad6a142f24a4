"""Every input is checked before the first DEM run (issue 17): each bad file, field or option
gives one sentence naming the file and line, the field or the option, a non-zero exit code
and no traceback.  No engine may start: the engines' entry points are replaced by a function
that fails the test, so nothing here needs YADE or LIGGGHTS."""
import pytest
from click.testing import CliRunner

from yadecal.calibration.project import load_project, project_from_mapping
from yadecal.calibration.settings import SETTINGS
from yadecal.cli.main import main
from yadecal.lab.parameters import ParameterError

MEASUREMENTS = ("test,confining_pressure_MPa,property,value,unit\n"
                "ucs,0,peak_stress,102.61,MPa\n"
                "ucs,0,youngs_modulus,20.78,GPa\n"
                "brazilian,0,tensile_strength,6.5,MPa\n")
PROJECT = "free:\n  bond_tensile_strength: [1.0e7, 5.0e7]\n  contact_modulus: [1.0e10, 5.0e10]\n"


@pytest.fixture(autouse=True)
def no_engine(monkeypatch):
    """Any attempt to start YADE or LIGGGHTS fails the test."""
    from yadecal.lab.engines.liggghts import LiggghtsEngine
    from yadecal.lab.engines.yade import YadeEngine

    def refuse(*args, **kwargs):
        raise AssertionError("an engine was started although the input was invalid")
    monkeypatch.setattr(YadeEngine, "run_script", refuse)
    monkeypatch.setattr(LiggghtsEngine, "run_deck", refuse)


@pytest.fixture
def files(tmp_path):
    m = tmp_path / "m.csv"
    m.write_text(MEASUREMENTS)
    p = tmp_path / "p.yaml"
    p.write_text(PROJECT)
    return m, p


def refused(args, *expected):
    """Run the command; it must fail as a usage error (exit 2) whose output holds every
    ``expected`` text, with no traceback."""
    r = CliRunner().invoke(main, [str(a) for a in args])
    assert r.exit_code == 2, r.output
    assert isinstance(r.exception, SystemExit), r.exception     # a sentence, not a traceback
    assert "Traceback" not in r.output
    for text in expected:
        assert text in r.output, r.output
    return r.output


def calibrate_args(tmp_path, m, *extra, out=None):
    return ["calibrate", "--measurements", m, "--store", tmp_path / "store",
            "--out", out or tmp_path / "out", "--quiet", *extra]


# ----------------------------------------------------------------------------------------
# Measurements: magnitudes, units, encodings (file:line: field)
# ----------------------------------------------------------------------------------------
@pytest.mark.parametrize("row, field, reason", [
    ("ucs,0,peak_stress,1e30,MPa", "value", "not a physically plausible magnitude"),
    ("triaxial_compression,5,peak_stress,0,MPa", "value", "must be positive"),
    ("uniaxial_strain,0,youngs_modulus,1e-30,GPa", "value", "not a physically plausible magnitude"),
    ("lab,,density,2.65,g/cm3", "unit", "density must be given in kg/m3"),
    ("lab,,density,2.65,kg/m3", "value", "not a plausible rock density"),
])
def test_implausible_measurements_are_refused_with_line_and_field(tmp_path, files, row, field, reason):
    m, _ = files
    m.write_text(MEASUREMENTS + row + "\n")
    refused(calibrate_args(tmp_path, m), f"{m}:5: {field}:", reason)
    assert not (tmp_path / "store" / "runs").exists()


def test_bom_file_is_read_and_binary_or_utf16_files_are_one_sentence(tmp_path, files):
    from yadecal.calibration.measurements import MeasurementError, load_measurements
    m, _ = files
    bom = tmp_path / "bom.csv"
    bom.write_bytes(b"\xef\xbb\xbf" + MEASUREMENTS.encode())
    assert [r.key for r in load_measurements(bom)] == [r.key for r in load_measurements(m)]
    utf16 = tmp_path / "utf16.csv"
    utf16.write_text(MEASUREMENTS, encoding="utf-16")          # with a byte-order mark: decoded
    assert len(load_measurements(utf16)) == 3
    no_bom = tmp_path / "utf16le.csv"
    no_bom.write_bytes(MEASUREMENTS.encode("utf-16-le"))
    binary = tmp_path / "binary.csv"
    binary.write_bytes(bytes(range(256)) * 4)
    for path, reason in ((no_bom, "NUL bytes"), (binary, "not UTF-8 text")):
        with pytest.raises(MeasurementError) as exc:
            load_measurements(path)
        assert len(exc.value.problems) == 1 and f"{path}:" in exc.value.problems[0] and reason in str(exc.value)
        refused(calibrate_args(tmp_path, path), str(path), reason)


# ----------------------------------------------------------------------------------------
# Project files: strict YAML, shapes, unknown keys at every level, with file:line
# ----------------------------------------------------------------------------------------
@pytest.mark.parametrize("text, line, field, reason", [
    ("free:\n  - bond_tensile_strength\n", 1, "free", "must be a mapping"),
    (PROJECT + "design: box_behnken\n", 4, "design", "must be a mapping"),
    (PROJECT + "engine: 7\n", 4, "engine", "must be a mapping"),
    (PROJECT + "design: {kind: box_behnken, centre_points: -3}\n", 4, "design: centre_points", "outside its valid range"),
    ("free:\n  bond_tensile_strength: [1.0e7, 5.0e7, 9.0e7]\n", 2, "free: bond_tensile_strength",
     "a range is [low, high]"),
    (PROJECT + "engine:\n  timout: 5\n", 5, "engine: timout", "unknown field 'timout'"),
    (PROJECT + "design:\n  centre_point: 2\n", 5, "design: centre_point", "unknown field 'centre_point'"),
    (PROJECT + "tied:\n  bond_shear_strength: {to: bond_tensile_strength, facto: 2}\n", 5,
     "tied: bond_shear_strength: facto", "unknown field"),
    (PROJECT + "specimen: {n_particle: 300}\n", 4, "specimen: n_particle", "unknown field"),
    (PROJECT + "budget: 30\nbudget: 40\n", 5, "budget", "duplicate key (first given at line 4)"),
    (PROJECT + "  contact_modulus: [1.0e10, 6.0e10]\n", 4, "free: contact_modulus", "duplicate key"),
    (PROJECT + "importance: {ucs_p0_peak_stress: 9}\n", 4, "importance: ucs_p0_peak_stress", "outside 1-5"),
    (PROJECT + "importance: {ucs_p0_peak_strength: 3}\n", 4, "importance: ucs_p0_peak_strength",
     "no measured quantity"),
    (PROJECT + "tolerance: .nan\n", 4, "tolerance", "not finite"),
    (PROJECT + "unseen_packings: 99\n", 4, "unseen_packings", "outside its valid range"),
    (PROJECT + "engine: {timeout: -1}\n", 4, "engine: timeout", "outside its valid range"),
    (PROJECT + "fixed: {rolling_strength: 0.3}\n", 4, "fixed: rolling_strength",
     "no effect on yade unless rolling_stiffness > 0"),
    (PROJECT + "design: {kind: [\n", 5, "", "not valid YAML"),
    (PROJECT + "engine: {workers: 2.5}\n", 4, "engine: workers", "valid integer"),
    (PROJECT + "specimen: 300\n", 4, "specimen", "must be a mapping"),
    ("free: {contact_modulus: 5.0e10}\n", 1, "free: contact_modulus", "must be a list"),
    ("free: {joint_friction_angle: [10, 30]}\n", 1, "free", "does not exist in the cohfrict model"),
])
def test_bad_project_files_name_file_line_and_field(tmp_path, files, text, line, field, reason):
    m, p = files
    p.write_text(text)
    out = refused(calibrate_args(tmp_path, m, "--project", p), f"{p}:{line}: {field}", reason)
    assert out.count(str(p)) == 1                                # one sentence
    assert not (tmp_path / "store" / "runs").exists()


def test_binary_project_file_is_one_sentence(tmp_path, files):
    m, p = files
    p.write_bytes(b"free: \xff\xfe\x00\x01")
    refused(calibrate_args(tmp_path, m, "--project", p), f"{p}:1:", "not UTF-8 text")


def test_project_python_api_is_checked_too():
    with pytest.raises(ParameterError, match="free: bond_tensile_strength: a range is"):
        project_from_mapping({"free": {"bond_tensile_strength": [1, 2, 3]}})
    with pytest.raises(ParameterError, match="rolling_strength has no effect"):
        project_from_mapping({"free": {"rolling_strength": [0.1, 0.5]}})
    # the same parameter with the moment law switched on is accepted
    assert project_from_mapping({"free": {"rolling_strength": [0.1, 0.5]},
                                 "fixed": {"rolling_stiffness": 1.0}}).free == {"rolling_strength": (0.1, 0.5)}
    # on LIGGGHTS, a rolling strength with rolling_model off has no effect either
    lg = {"engines": {"triaxial_compression": "liggghts"}, "free": {"friction_angle": [20, 40]},
          "specimen": {"n_particles": 300}}
    with pytest.raises(ParameterError, match="liggghts: rolling_strength has no effect on liggghts unless a rolling_model"):
        project_from_mapping({**lg, "liggghts": {"rolling_strength": 0.2}})
    assert project_from_mapping({**lg, "liggghts": {"rolling_strength": 0.2, "rolling_model": "epsd2"}}).liggghts


def test_one_home_for_the_project_defaults(tmp_path):
    """A file that gives nothing but the free ranges gets exactly the Project defaults, which
    are the SETTINGS defaults; a specimen section keeps the default specimen's other fields."""
    from yadecal.calibration.project import Project
    from yadecal.calibration.settings import DEFAULT_PARTICLES
    p = tmp_path / "p.yaml"
    p.write_text(PROJECT)
    from_file = load_project(p)
    direct = Project(free={"bond_tensile_strength": (1e7, 5e7), "contact_modulus": (1e10, 5e10)})
    for name, setting in SETTINGS.items():
        assert getattr(from_file, name) == getattr(direct, name) == setting.default, name
    assert from_file.specimen == direct.specimen and from_file.specimen.n_particles == DEFAULT_PARTICLES
    p.write_text(PROJECT + "specimen: {seed: 7}\n")
    assert load_project(p).specimen.n_particles == DEFAULT_PARTICLES and load_project(p).specimen.seed == 7
    assert project_from_mapping(from_file.to_dict()) == from_file      # round trip


# ----------------------------------------------------------------------------------------
# Command-line options: ranges, output folder, parameters without effect
# ----------------------------------------------------------------------------------------
@pytest.mark.parametrize("option, value, reason", [
    ("--budget", "0", "outside its valid range"),
    ("--workers", "0", "outside its valid range"),
    ("--tolerance", "nan", "not finite"),
    ("--tolerance", "0", "outside its valid range"),
    ("--particles", "0", "n_particles = 0 outside"),
    ("--unseen-packings", "-1", "outside its valid range"),
    ("--with", "rolling_resistence", "unknown effect 'rolling_resistence'"),
])
def test_calibrate_options_are_checked_before_the_pilot_run(tmp_path, files, option, value, reason):
    m, _ = files
    refused(calibrate_args(tmp_path, m, option, value), option, reason)
    assert not (tmp_path / "store" / "runs").exists()


def test_output_folder_must_be_creatable_and_writable(tmp_path, files):
    m, _ = files
    refused(calibrate_args(tmp_path, m, out="/etc/passwd/out"), "--out", "/etc/passwd is a file, not a folder")
    afile = tmp_path / "afile"
    afile.write_text("x")
    refused(["compare", "--measurements", m, "--calibration", afile, "--out", afile / "sub"], "--out",
            f"{afile} is a file")
    refused(["diagnose", "--measurements", m, "--out", afile, "--store", tmp_path / "store"], "--out", str(afile))
    # output files: their folder is probed before the run or the fit they would report
    refused(["run", "ucs", "--json", "/etc/passwd/run.json", "--store", tmp_path / "store"], "--json",
            "/etc/passwd is a file, not a folder")
    refused(["rsm", m, "--factors", "value", "--responses", "value", "--json", afile / "rsm.json"], "--json",
            f"{afile} is a file")
    refused(["dfn", m, "--plots", afile / "plots"], "--plots", f"{afile} is a file")


@pytest.mark.parametrize("args, option, reason", [
    (["run", "ucs", "--particles", "0"], "--particles", "n_particles = 0 outside"),
    (["run", "ucs", "--timeout", "-1"], "--timeout", "outside its valid range"),
    (["run", "ucs", "--set", "rolling_strength=0.1"], "--set",
     "rolling_strength has no effect on yade unless rolling_stiffness > 0"),
    (["run", "ucs", "--set", "twisting_strength=0.1"], "--set", "twisting_strength has no effect on yade"),
    (["run", "triaxial_compression", "--engine", "liggghts", "--set", "rolling_strength=0.1"], "--set",
     "rolling_strength has no effect on liggghts unless a rolling_model other than off is set"),
    (["run", "triaxial_compression", "--engine", "liggghts", "--set", "cohesion_energy_density=1000"], "--set",
     "cohesion_energy_density has no effect on liggghts"),
    (["diagnose", "--measurements", "M", "--budget", "0", "--out", "O"], "--budget", "outside its valid range"),
    (["diagnose", "--measurements", "M", "--confirm", "-1", "--out", "O"], "--confirm", "-1"),
    (["diagnose", "--measurements", "M", "--effects", "joints", "--out", "O"], "--effects", "unknown effect 'joints'"),
    (["diagnose", "--measurements", "M", "--workers", "0", "--out", "O"], "--workers", "outside its valid range"),
    (["diagnose", "--measurements", "M", "--unseen-packings", "-2", "--out", "O"], "--unseen-packings", "-2"),
])
def test_run_and_diagnose_options(tmp_path, files, args, option, reason):
    m, _ = files
    args = [m if a == "M" else tmp_path / "out" if a == "O" else a for a in args]
    refused([*args, "--store", tmp_path / "store"], option, reason)
    assert not (tmp_path / "store" / "runs").exists()


def test_a_parameter_with_its_switch_on_is_accepted():
    """The no-effect rule refuses only what would change nothing."""
    from yadecal.lab.parameters import validate_material, without_effect
    on = validate_material("cohfrict", {"rolling_stiffness": 1.0, "rolling_strength": 0.2})
    assert without_effect("yade", ["rolling_strength"], on) == {}
    off = validate_material("cohfrict", {"rolling_strength": 0.2})
    assert set(without_effect("yade", ["rolling_strength"], off)) == {"rolling_strength"}
    assert without_effect("yade", ["contact_modulus"], off) == {}
