"""The effects catalogue in the field's words, and compare's findings pointing at candidates
before any DEM run (no engine)."""
import pytest

from yadecal.calibration.measurements import load_measurements
from yadecal.calibration.project import Project
from yadecal.diagnosis.compare import compare
from yadecal.diagnosis.effects import EFFECTS, SYMPTOMS, candidates_for, get
from yadecal.lab.parameters import ParameterError
from yadecal.lab.specimen import (DISC_SPHERES_ACROSS_FOR_CALIBRATION, Specimen, bond_coordination_number,
                                  disc_resolution)


def test_every_effect_names_the_symptoms_it_cures():
    for e in EFFECTS.values():
        assert e.cures and set(e.cures) <= set(SYMPTOMS), e.name
        assert all(e.free[k][0] <= e.value_at(0)[k] <= e.free[k][1] for k in e.free)
        assert e.value_at(1) == {k: hi for k, (lo, hi) in e.free.items()}
    assert get("interaction_range").free == {"bond_detection_factor": (1.0, 1.6)}
    assert set(get("rolling_resistance").free) == {"rolling_stiffness", "rolling_strength"}
    assert set(get("joint_set").free) == {"joint_friction_angle", "joint_cohesion"}
    first = [name for name, _ in candidates_for(["low_ucs_over_t", "low_friction_angle", "flat_envelope"])]
    assert first[0] in ("interaction_range", "rolling_resistance") and "porosity" not in first


def test_interaction_range_is_a_numeric_the_project_passes_to_the_scene():
    p = get("interaction_range").apply(Project(free={"bond_tensile_strength": (10e6, 40e6)}))
    point = {"bond_tensile_strength": 20e6, "bond_detection_factor": 1.3}
    assert "bond_detection_factor" not in p.material(point)
    assert p.numerics_for(point) == {"bond_detection_factor": 1.3}
    with pytest.raises(ParameterError, match="bond_detection_factor"):
        Project(free={"bond_detection_factor": (0.5, 1.6)})


def test_granite_like_misfit_points_at_interaction_range_and_rolling(tmp_path):
    p = tmp_path / "m.csv"
    p.write_text("test,confining_pressure_MPa,property,value,unit\n"
                 "ucs,0,peak_stress,125.7,MPa\nucs,0,youngs_modulus,55.2,GPa\nucs,0,poissons_ratio,0.183,-\n"
                 "brazilian,0,tensile_strength,6.65,MPa\n"
                 "triaxial_compression,10-25,cohesion,12.35,MPa\ntriaxial_compression,10-25,friction_angle,41.5,deg\n")
    m = load_measurements(p)
    sim = {"ucs_p0_peak_stress": 40.6e6, "ucs_p0_youngs_modulus": 49.6e9, "ucs_p0_poissons_ratio": 0.243,
           "brazilian_p0_tensile_strength": 11.0e6, "triaxial_compression_p10-25_cohesion": 17.0e6,
           "triaxial_compression_p10-25_friction_angle": 28.8}
    comp = compare(m, {k: sim[k] for k in sim if k in {x.key for x in m}}, {})
    assert {"low_ucs_over_t", "low_friction_angle", "too_weak"} <= set(comp.symptoms), comp.symptoms
    names = [c["effect"] for c in comp.candidates]
    assert names[0] == "interaction_range" and "rolling_resistance" in names[:3]
    assert any(f.startswith("candidates before any run: interaction_range") for f in comp.findings)


def test_a_coarse_brazilian_disc_is_enlarged_or_refused_before_any_run():
    coarse = Specimen(n_particles=300)
    assert coarse.brazilian_disc().spheres_across() < DISC_SPHERES_ACROSS_FOR_CALIBRATION
    disc, warning = disc_resolution(coarse)
    assert disc.spheres_across() == pytest.approx(DISC_SPHERES_ACROSS_FOR_CALIBRATION, rel=0.02)
    assert disc.mean_radius_estimate() == pytest.approx(coarse.mean_radius_estimate(), rel=0.02)
    assert "enlarged" in warning and "spheres across" in warning
    with pytest.raises(ParameterError, match="at least"):
        disc_resolution(coarse, enlarge=False)
    fine = Specimen(n_particles=3000)
    assert disc_resolution(fine)[1] == ""
    assert bond_coordination_number(1128, 500) == pytest.approx(4.512)
    assert bond_coordination_number(None, 500) is None
