"""The scaled re-fit of a diagnosis candidate (yadecal/diagnosis/scaled_refit.py), without DEM:
a synthetic bonded model that obeys the scaling law exactly (stresses = bond strength x a
function of the confinement over the bond strength; moduli = contact modulus x a function of
the dimensionless factors) stands in for the runs."""
from dataclasses import replace
from types import SimpleNamespace

import pytest

from yadecal.calibration.measurements import load_measurements
from yadecal.calibration.project import Project
from yadecal.calibration.calibrate import simulated_value
from yadecal.diagnosis.scaled_refit import (ScaledRefit, best_scales, relative_residuals, rescaled_runs, rms,
                                            with_free_stiffness_ratio)
from yadecal.lab.specimen import Specimen

CONDITIONS = [("ucs", 0.0, None), ("triaxial_compression", 10e6, None), ("triaxial_compression", 17.5e6, None),
              ("triaxial_compression", 25e6, None), ("brazilian", 0.0, None)]


def synthetic_runs(p: dict) -> dict:
    """A scale-invariant 'model': peaks s q(x), x = s3 / s, q concave; T = s t; E = M e; nu(kn/ks)."""
    s, M = p["bond_tensile_strength"], p["contact_modulus"]
    ratio, phi, kr = p["bond_shear_strength"] / s, p["friction_angle"], p.get("stiffness_ratio", 2.0)
    a = 2.0 + 0.9 * ratio                           # UCS / s
    k = 2.0 + 0.08 * phi                            # slope of the peaks at low confinement

    def q(x):
        return a + k * x - 0.02 * x ** 2            # concave envelope: friction falls with s3 / s

    out = {}
    for c in CONDITIONS:
        x = c[1] / s
        props = {"confining_pressure": c[1]} if c[0] == "triaxial_compression" else {}
        if c[0] == "brazilian":
            props["tensile_strength"] = s * (1.0 + 0.01 * phi)
        else:
            props["peak_stress"] = s * q(x)
            props["youngs_modulus"] = M * (0.3 + 0.05 * kr)
            props["poissons_ratio"] = 0.05 + 0.07 * kr
        out[c] = SimpleNamespace(ok=True, properties=props)
    return out


def at(measurements, runs):
    """The measurements with their values replaced by the synthetic model's."""
    return replace(measurements, rows=[replace(m, value=simulated_value(m, runs)) for m in measurements.rows])


def test_rescaled_runs_follow_the_scaling_law():
    p = {"bond_tensile_strength": 10e6, "bond_shear_strength": 50e6, "contact_modulus": 100e9, "friction_angle": 30}
    runs = synthetic_runs(p)
    for f in (0.7, 1.0, 1.6):
        want = synthetic_runs({**p, "bond_tensile_strength": f * 10e6, "bond_shear_strength": f * 50e6,
                               "contact_modulus": 2 * 100e9})
        got = rescaled_runs(runs, f, 2.0)
        for c in CONDITIONS:
            for k, v in want[c].properties.items():
                # the peaks at s3 / f come from the point's own peaks, linear between them: the
                # concave curve is read within 2 %
                assert got[c].properties[k] == pytest.approx(v, rel=0.02), (f, c, k)
        assert got[("ucs", 0.0, None)].properties["poissons_ratio"] == runs[("ucs", 0.0, None)].properties["poissons_ratio"]


def test_best_scales_recover_the_data_scales(granite):
    truth = {"bond_tensile_strength": 6e6, "bond_shear_strength": 30e6, "contact_modulus": 80e9, "friction_angle": 30}
    data = synthetic_runs(truth)
    granite = at(granite, data)                     # the 'measurements' are the model at the truth
    start = {**truth, "bond_tensile_strength": 18e6, "bond_shear_strength": 90e6, "contact_modulus": 300e9}
    r0 = relative_residuals(granite, synthetic_runs(start))
    fs, fm, r = best_scales(granite, synthetic_runs(start))
    assert rms(r0) > 0.5
    assert fs == pytest.approx(1 / 3, rel=0.03) and fm == pytest.approx(80 / 300, rel=1e-3)
    assert rms(r) < 0.02


def test_refit_reaches_a_point_far_from_its_start(granite):
    """Data from the synthetic model at one point; the re-fit starts with strengths 3x too
    high, the modulus 4x, the friction and the shear/tensile ratio off, and kn/ks free."""
    truth = {"bond_tensile_strength": 6e6, "bond_shear_strength": 42e6, "contact_modulus": 80e9,
             "friction_angle": 35.0, "stiffness_ratio": 1.6}
    data = synthetic_runs(truth)
    granite = at(granite, data)
    project = Project(free={"bond_tensile_strength": (10e6, 150e6), "bond_shear_strength": (50e6, 800e6),
                            "contact_modulus": (100e9, 400e9), "friction_angle": (10, 50)},
                      fixed={"stiffness_ratio": 2.0}, specimen=Specimen(n_particles=200))
    project = with_free_stiffness_ratio(project, granite)
    assert project.free["stiffness_ratio"] == (1.0, 4.0) and "stiffness_ratio" not in project.fixed
    calls = []

    def run_points(points, desc):
        calls.append(desc)
        return [synthetic_runs(p) for p in points]

    start = {"bond_tensile_strength": 18e6, "bond_shear_strength": 90e6, "contact_modulus": 320e9,
             "friction_angle": 25.0, "stiffness_ratio": 2.0}
    result = ScaledRefit(project, granite, run_points, log=lambda s: None, iterations=2).run(start)
    assert result.start_error > 0.4
    assert result.error < 0.03           # from 171 % (0.5 % at this writing)
    # points run: start, the scales, and per iteration 3 finite differences and up to 3 steps
    assert result.runs_used <= 2 + 2 * (3 + 3)
    assert result.point["contact_modulus"] == pytest.approx(80e9, rel=0.05)
    assert any("closed form" in line for line in result.history)


def test_the_diagnosis_confirms_a_given_candidate_by_the_scaled_refit(granite):
    """Diagnoser(confirm_by="scaled").confirm_only on the synthetic model, where bonds across gaps
    (bond_detection_factor) raise UCS/T: the pair of base re-fit and candidate re-fit, the
    switched-off control and the verdict, every DEM run replaced by the synthetic model."""
    from yadecal.diagnosis.compare import compare
    from yadecal.diagnosis.diagnose import Diagnoser

    def model(p):
        runs = synthetic_runs(p)
        gain = 1.0 + 4.0 * (p.get("bond_detection_factor", 1.0) - 1.0)    # compression only
        for c, r in runs.items():
            if "peak_stress" in r.properties:
                r.properties["peak_stress"] *= gain
        return runs

    truth = {"bond_tensile_strength": 6e6, "bond_shear_strength": 42e6, "contact_modulus": 80e9,
             "friction_angle": 35.0, "stiffness_ratio": 1.6, "bond_detection_factor": 1.3}
    granite = at(granite, model(truth))

    class Synthetic(Diagnoser):
        def _runs(self, project, points, desc):
            self.dem_runs += len(points) * 5
            return [model(p) for p in points]

        def model_comparison(self, project, factors, desc, seeds=None):       # noise-free: any packing
            values = {m.key: simulated_value(m, model({**project.fixed, **factors})) for m in self.measurements}
            return compare(self.measurements, values, {})

    project = Project(free={"bond_tensile_strength": (10e6, 150e6), "bond_shear_strength": (50e6, 800e6),
                            "contact_modulus": (100e9, 400e9), "friction_angle": (10, 50)},
                      fixed={"stiffness_ratio": 2.0}, specimen=Specimen(n_particles=200), validation_seeds=1)
    base = {"bond_tensile_strength": 18e6, "bond_shear_strength": 200e6, "contact_modulus": 300e9, "friction_angle": 25.0}
    start = {**base, "bond_detection_factor": 1.4}
    d = Synthetic(None, granite, project, base, effects=["interaction_range"], budget=1000, confirm_by="scaled",
                  confirm_from={"interaction_range": start}, refit_iterations=2, progress=False,
                  log=lambda s: None).confirm_only(("interaction_range",))
    cand = d.ranking[0] if d.ranking[0].effect == "interaction_range" else d.ranking[1]
    assert d.reference_name == "base re-fitted by the scaled method"
    assert d.reference_error < d.baseline_error
    assert cand.confirmed_error < 0.5 * d.reference_error and cand.confirmed_point["stiffness_ratio"] != 2.0
    assert d.verdict == "effect_missing" and d.missing_effect == "interaction_range"
    assert any("switched off" in e for e in cand.evidence) and any("scaled method" in e for e in cand.evidence)


def test_the_scaled_confirmation_refuses_a_project_without_both_scales_before_any_run(granite):
    from yadecal.diagnosis.diagnose import Diagnoser
    project = Project(free={"bond_tensile_strength": (10e6, 150e6), "friction_angle": (10, 50)},
                      specimen=Specimen(n_particles=200))
    with pytest.raises(ValueError, match="needs contact_modulus free"):
        Diagnoser(None, granite, project, {"bond_tensile_strength": 20e6, "friction_angle": 30}, confirm_by="scaled")


def test_the_ratio_learns_its_slope_towards_the_centre_of_its_range(granite):
    """Above sigma_s/sigma_t 15 no bond breaks in shear (as on the granite at 20.6): a step up
    from 20.6 reads exactly what the start read.  The difference runs step towards the centre of
    each range, here down to 13.0, where the ratio does matter: the re-fit moves the ratio down
    towards the data's 7."""
    def saturated(p):
        q = dict(p)
        q["bond_shear_strength"] = min(p["bond_shear_strength"], 15 * p["bond_tensile_strength"])
        return synthetic_runs(q)

    truth = {"bond_tensile_strength": 6e6, "bond_shear_strength": 42e6, "contact_modulus": 80e9,
             "friction_angle": 35.0, "stiffness_ratio": 1.6}
    granite = at(granite, saturated(truth))
    project = with_free_stiffness_ratio(Project(
        free={"bond_tensile_strength": (10e6, 150e6), "bond_shear_strength": (50e6, 800e6),
              "contact_modulus": (100e9, 400e9), "friction_angle": (10, 50)},
        fixed={"stiffness_ratio": 2.0}, specimen=Specimen(n_particles=200)), granite)
    seen = []

    def run_points(points, desc):
        seen.extend(points)
        return [saturated(p) for p in points]

    start = {"bond_tensile_strength": 9e6, "bond_shear_strength": 185e6, "contact_modulus": 95e9,
             "friction_angle": 28.0, "stiffness_ratio": 2.1}          # sigma_s/sigma_t 20.6
    result = ScaledRefit(project, granite, run_points, log=lambda s: None, iterations=1).run(start)
    ratio = result.point["bond_shear_strength"] / result.point["bond_tensile_strength"]
    assert any(12.5 < p["bond_shear_strength"] / p["bond_tensile_strength"] < 13.5 for p in seen)   # the step down
    assert ratio < 0.8 * 185 / 9, ratio
    assert result.error < 0.5 * result.start_error
