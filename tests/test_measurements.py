"""Measurements files: every error reported with file, line and field; units to SI."""
import pytest

from yadecal.calibration.measurements import MeasurementError, load_measurements

GOOD = """test,confining_pressure_MPa,property,value,unit,std
ucs,0,peak_stress,102.61,MPa,2
ucs,0,youngs_modulus,20.78,GPa,
ucs,0,poissons_ratio,0.258,-,
triaxial_compression,10,peak_stress,180,MPa,
triaxial_compression,10-25,friction_angle,41.5,deg,
brazilian,0,tensile_strength,6650,kPa,
"""


def write(tmp_path, text, name="m.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_good_file_is_converted_to_si(tmp_path):
    m = load_measurements(write(tmp_path, GOOD))
    by = {r.key: r for r in m}
    assert by["ucs_p0_peak_stress"].value == pytest.approx(102.61e6)
    assert by["ucs_p0_peak_stress"].std == pytest.approx(2e6)
    assert by["ucs_p0_youngs_modulus"].value == pytest.approx(20.78e9)
    assert by["brazilian_p0_tensile_strength"].value == pytest.approx(6.65e6)
    fa = by["triaxial_compression_p10-25_friction_angle"]
    assert fa.is_envelope and fa.confining_range == (10e6, 25e6)
    # the envelope needs triaxial runs across 10-25 MPa; the 10 MPa peak is shared
    conds = m.conditions()
    assert ("triaxial_compression", 10e6, None) in conds and ("triaxial_compression", 25e6, None) in conds
    assert len([c for c in conds if c[1] == 10e6]) == 1


@pytest.mark.parametrize("line, field", [
    ("ucs,0,peak_strength,10,MPa,", "property: unknown property 'peak_strength'"),
    ("uniaxial,0,peak_stress,10,MPa,", "test: unknown test 'uniaxial'"),
    ("ucs,0,peak_stress,10,deg,", "unit: 'deg' does not fit peak_stress"),
    ("ucs,0,peak_stress,nan,MPa,", "value: nan is not finite"),
    ("ucs,0,peak_stress,-5,MPa,", "must not be negative"),
    ("ucs,0,poissons_ratio,0.7,-,", "outside 0-0.5"),
    ("ucs,0,peak_stress,abc,MPa,", "value: 'abc' is not a number"),
    ("ucs,0,peak_stress,102.61,MPa,", "duplicate of line 2"),
    ("brazilian,0,peak_stress,5,MPa,", "a brazilian test does not give peak_stress"),
    # physically implausible magnitudes: a wrong unit or a typo, caught before any DEM run
    ("triaxial_compression,5,peak_stress,1e30,MPa,", "value: peak_stress = 1e+30 MPa is not a physically plausible"),
    ("triaxial_compression,5,peak_stress,0,MPa,", "value: peak_stress = 0 MPa must be positive"),
    ("direct_shear,1,cohesion,-0.5,MPa,", "value: cohesion = -0.5 MPa must not be negative"),
    ("uniaxial_strain,0,youngs_modulus,1e-30,GPa,", "value: youngs_modulus = 1e-30 GPa is not a physically"),
    ("direct_tension,0,tensile_strength,0,MPa,", "value: tensile_strength = 0 MPa must be positive"),
    ("uniaxial_strain,0,poissons_ratio,0,-,", "value: Poisson's ratio 0.0 outside 0-0.5"),
    ("direct_tension,0,strain_at_peak,80,%,", "value: strain_at_peak = 80 % is not a physically plausible"),
    ("lab,,density,2.65,g/cm3,", "unit: density must be given in kg/m3, not 'g/cm3' (2.65 g/cm3 = 2650 kg/m3)"),
    ("lab,,density,2.65,kg/m3,", "value: density 2.65 kg/m3 is not a plausible rock density"),
    ("lab,,density,heavy,kg/m3,", "value: 'heavy' is not a number"),
])
def test_errors_name_file_line_and_field(tmp_path, line, field):
    p = write(tmp_path, GOOD + line + "\n")
    with pytest.raises(MeasurementError) as exc:
        load_measurements(p)
    msg = str(exc.value)
    assert f"{p}:8:" in msg and field in msg


def test_missing_column_and_all_errors_at_once(tmp_path):
    with pytest.raises(MeasurementError, match="missing column"):
        load_measurements(write(tmp_path, "test,property,value\nucs,peak_stress,1\n"))
    bad = GOOD + "ucs,0,peak_strength,10,MPa,\nucs,0,poissons_ratio,0.9,-,\n"
    with pytest.raises(MeasurementError) as exc:
        load_measurements(write(tmp_path, bad))
    assert len(exc.value.problems) == 2


def test_plausible_extremes_pass_and_density_is_read(tmp_path):
    """The plausibility bounds do not refuse real rocks: a weak chalk, a strong basalt."""
    m = load_measurements(write(tmp_path, "test,confining_pressure_MPa,property,value,unit\n"
                                          "ucs,0,peak_stress,1.5,MPa\nucs,0,youngs_modulus,0.4,GPa\n"
                                          "triaxial_compression,200,peak_stress,1400,MPa\n"
                                          "uniaxial_strain,0,youngs_modulus,110,GPa\n"
                                          "lab,,density,2950,kg/m3\n"))
    assert len(m) == 4 and m.density == 2950


def test_bom_header_is_read(tmp_path):
    """A UTF-8 byte-order mark (Excel's "CSV UTF-8") is not part of the first column name."""
    p = tmp_path / "bom.csv"
    p.write_bytes(b"\xef\xbb\xbf" + GOOD.encode())
    assert [r.key for r in load_measurements(p)] == [r.key for r in load_measurements(write(tmp_path, GOOD))]


def test_reference_table_by_rock():
    from _reference import REFERENCE
    path = REFERENCE / "lab_measurements.csv"
    m = load_measurements(path, rock="shuichang_granite")
    assert m.density == 2640
    keys = {r.key for r in m}
    assert "triaxial_compression_p10-25_cohesion" in keys and "brazilian_p0_tensile_strength" in keys
    j = load_measurements(path, rock="shuichang_granite_joint")
    assert {r.property for r in j} == {"cohesion", "friction_angle"}


def test_several_rocks_without_a_choice_named_in_one_sentence():
    """A file of several rocks read without naming one: one sentence that lists them, not a
    duplicate per row of the others."""
    from _reference import REFERENCE
    with pytest.raises(MeasurementError) as err:
        load_measurements(REFERENCE / "lab_measurements.csv")
    assert len(err.value.problems) == 1
    assert "shuichang_granite, shuichang_granite_joint" in err.value.problems[0]
    assert "--rock" in err.value.problems[0]


def test_written_measurements_read_back(tmp_path):
    """write_measurements (used by the twins) writes what load_measurements reads, in SI."""
    from yadecal.calibration.measurements import load_measurements, write_measurements
    rows = [{"test": "ucs", "confining_pressure_MPa": "0", "property": "peak_stress", "value": "102.6",
             "unit": "MPa", "std": "2"},
            {"test": "ucs", "confining_pressure_MPa": "0", "property": "youngs_modulus", "value": "20.78",
             "unit": "GPa", "std": "0.4"}]
    m = load_measurements(write_measurements(rows, tmp_path / "sub" / "m.csv"))
    values = {r.property: r.value for r in m}
    assert values == {"peak_stress": 102.6e6, "youngs_modulus": 20.78e9}
