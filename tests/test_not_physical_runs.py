"""Runs that are not physical (a Poisson's ratio above 0.5, a reading that is not finite) in the
scaled re-fit and the scaled check of the diagnosis, without DEM: no scales are fitted to such a
run, a step to one counts as failed, and a pair whose own point is not physical is checked from
its two singles' checked points.  On the granite (session 6) a UCS test read nu = 2.28 at the
pair's point; the closed-form scales fitted to it took the bonds from 5.2 to 1.8 MPa."""
from types import SimpleNamespace

import numpy as np
import pytest

from yadecal.calibration.project import Project
from yadecal.diagnosis.diagnose import Candidate
from yadecal.diagnosis.scaled_refit import ScaledRefit, not_physical, relative_residuals, with_free_stiffness_ratio
from yadecal.lab.specimen import Specimen

from test_scaled_refit import at, synthetic_runs
from test_scaled_screen import BASE, diagnoser, granite_data, rock

UCS = ("ucs", 0.0, None)


def dilating(runs: dict, nu: float = 2.28) -> dict:
    """The runs with the UCS test's lateral gauge reading ``nu`` (and E halved), as the granite's
    pair point read: everything else as run."""
    out = dict(runs)
    props = {**runs[UCS].properties, "poissons_ratio": nu, "youngs_modulus": 0.5 * runs[UCS].properties["youngs_modulus"]}
    out[UCS] = SimpleNamespace(ok=True, properties=props)
    return out


def test_not_physical_names_the_reading(granite):
    r = relative_residuals(granite, synthetic_runs({"bond_tensile_strength": 6e6, "bond_shear_strength": 42e6,
                                                    "contact_modulus": 80e9, "friction_angle": 35.0}))
    assert not_physical(granite, r) is None
    nu = next(i for i, m in enumerate(granite) if m.property == "poissons_ratio")
    bad = r.copy()
    bad[nu] = (2.28 - 0.183) / 0.183
    assert "2.28" in not_physical(granite, bad) and "Poisson" in not_physical(granite, bad)
    bad[nu] = (-1.2 - 0.183) / 0.183
    assert not_physical(granite, bad) is not None
    gone = r.copy()
    gone[0] = np.nan
    assert "not finite" in not_physical(granite, gone)
    assert not_physical(granite, gone, expected=np.zeros(len(r), dtype=bool)) is None


def _project(granite):
    project = Project(free={"bond_tensile_strength": (10e6, 150e6), "bond_shear_strength": (50e6, 800e6),
                            "contact_modulus": (100e9, 400e9), "friction_angle": (10, 50)},
                      fixed={"stiffness_ratio": 2.0}, specimen=Specimen(n_particles=200))
    return with_free_stiffness_ratio(project, granite)


def test_no_scales_are_fitted_to_a_start_that_is_not_physical(granite):
    truth = {"bond_tensile_strength": 6e6, "bond_shear_strength": 42e6, "contact_modulus": 80e9,
             "friction_angle": 35.0, "stiffness_ratio": 1.6}
    granite = at(granite, synthetic_runs(truth))
    ran = []

    def run_points(points, desc):
        ran.extend(points)
        return [dilating(synthetic_runs(p)) for p in points]

    start = {"bond_tensile_strength": 18e6, "bond_shear_strength": 90e6, "contact_modulus": 320e9,
             "friction_angle": 25.0, "stiffness_ratio": 2.0}
    result = ScaledRefit(_project(granite), granite, run_points, log=lambda s: None, iterations=2).run(start)
    assert ran == [start]                          # the start only: no scales, no Jacobian, no step
    assert not result.start_physical and "2.28" in result.start_not_physical
    assert result.error == float("inf") and np.isfinite(result.start_error)
    assert result.point == start


def test_a_step_to_a_run_that_is_not_physical_counts_as_failed(granite):
    """The data want kn/ks 3.0; above 2.2 the stand-in's UCS gauge reads nu 2.28 (E halved) and
    such a run would fit E and nu no worse than the linear model predicts.  The re-fit never
    accepts one; its steps there fail and the trust region halves."""
    truth = {"bond_tensile_strength": 6e6, "bond_shear_strength": 42e6, "contact_modulus": 80e9,
             "friction_angle": 35.0, "stiffness_ratio": 3.0}
    granite = at(granite, synthetic_runs(truth))
    seen = []

    def run_points(points, desc):
        out = [dilating(synthetic_runs(p)) if p["stiffness_ratio"] > 2.2 else synthetic_runs(p) for p in points]
        seen.extend((p, relative_residuals(granite, o)) for p, o in zip(points, out))
        return out

    start = {"bond_tensile_strength": 7e6, "bond_shear_strength": 49e6, "contact_modulus": 90e9,
             "friction_angle": 32.0, "stiffness_ratio": 1.6}
    result = ScaledRefit(_project(granite), granite, run_points, log=lambda s: None, iterations=3).run(start)
    assert any(p["stiffness_ratio"] > 2.2 for p, _ in seen), "the test must reach the dilating region"
    assert result.point["stiffness_ratio"] <= 2.2
    assert not_physical(granite, result.residual) is None
    assert result.error < result.start_error
    failed = [line for line in result.history if "not physical" in line]
    assert failed and all("counts as failed" in line for line in failed)


def test_a_pair_whose_point_is_not_physical_is_checked_from_its_singles(tmp_path):
    meas = granite_data(tmp_path)
    d = diagnoser(meas, "scaled")
    ran = []
    bad_aspect = 1.56

    def runs(project, points, desc):
        d._count(5 * len(points), desc)
        ran.extend(points)
        return [dilating(rock(p, project.effects, d.seed)) if p.get("clump_aspect") == bad_aspect
                else rock(p, project.effects, d.seed) for p in points]
    d._runs = runs
    base = {**BASE, "bond_tensile_strength": 6e6, "bond_shear_strength": 60e6, "contact_modulus": 90e9}
    rng = Candidate(("interaction_range",), ["bond_detection_factor"], checked_error=0.31, thetas=[0.4],
                    screened_point={**base, "bond_detection_factor": 1.23})
    shape = Candidate(("grain_shape",), ["clump_aspect"], checked_error=0.42, thetas=[0.5],
                      screened_point={**base, "contact_modulus": 120e9, "clump_aspect": 1.52})
    pair = Candidate(("interaction_range", "grain_shape"), ["bond_detection_factor", "clump_aspect"],
                     screened_error=0.26, thetas=[0.3, 0.6],
                     screened_point={**base, "bond_tensile_strength": 5.2e6, "bond_shear_strength": 106e6,
                                     "contact_modulus": 75e9, "bond_detection_factor": 1.2, "clump_aspect": bad_aspect})
    d._state = {"cands": [rng, shape, pair]}
    d.screener.check(pair, base, np.zeros(len(meas)))
    assert ran[0]["clump_aspect"] == bad_aspect
    # nothing was fitted to the dilating run: every later point is the singles' combination, rescaled
    assert all(p["clump_aspect"] == 1.52 and p["bond_detection_factor"] == 1.23 for p in ran[1:]) and len(ran) >= 2
    assert ran[1]["contact_modulus"] == pytest.approx(90e9)        # interaction_range's (the better) base point
    assert np.isfinite(pair.checked_error)
    assert pair.screened_point["clump_aspect"] == 1.52
    text = " ".join(pair.evidence)
    assert "not physical" in text and "two singles' checked points" in text


def test_a_factor_whose_difference_run_is_not_physical_is_held(granite):
    """kn/ks 2.1 at the start (the data's 1.6): its finite difference (+0.3) reads nu 2.28; no
    slope is fitted to it (fitted, it would say kn/ks moves nu 50x as much as it does), so
    kn/ks stays where it is while the other factors and the scales move."""
    truth = {"bond_tensile_strength": 6e6, "bond_shear_strength": 42e6, "contact_modulus": 80e9,
             "friction_angle": 35.0, "stiffness_ratio": 1.6}
    granite = at(granite, synthetic_runs(truth))

    def run_points(points, desc):
        return [dilating(synthetic_runs(p)) if p["stiffness_ratio"] > 2.2 else synthetic_runs(p) for p in points]

    start = {"bond_tensile_strength": 8e6, "bond_shear_strength": 48e6, "contact_modulus": 95e9,
             "friction_angle": 28.0, "stiffness_ratio": 2.1}
    result = ScaledRefit(_project(granite), granite, run_points, log=lambda s: None, iterations=2).run(start)
    assert result.point["stiffness_ratio"] == 2.1
    assert result.error < result.start_error
    assert not any("not physical" in line for line in result.history)     # no step went there


def test_a_step_whose_reading_is_not_finite_counts_as_failed(granite):
    """Above kn/ks 2.2 the stand-in's Brazilian test fails (no tensile strength) and its UCS test
    reads the data's E and nu exactly: over the quantities left its rms error is lower than the
    start's, yet the re-fit does not accept such a run."""
    truth = {"bond_tensile_strength": 6e6, "bond_shear_strength": 42e6, "contact_modulus": 80e9,
             "friction_angle": 35.0, "stiffness_ratio": 3.0}
    granite = at(granite, synthetic_runs(truth))
    brazilian = next(c for c in synthetic_runs(truth) if c[0] == "brazilian")
    accepted_if_finite = []

    def run_points(points, desc):
        out = []
        for p in points:
            runs = synthetic_runs(p)
            if p["stiffness_ratio"] > 2.2:
                runs = {**synthetic_runs({**p, "stiffness_ratio": 3.0}),
                        brazilian: SimpleNamespace(ok=False, properties={})}
                accepted_if_finite.append(p)
            out.append(runs)
        return out

    start = {"bond_tensile_strength": 6e6, "bond_shear_strength": 42e6, "contact_modulus": 80e9,
             "friction_angle": 35.0, "stiffness_ratio": 1.6}
    result = ScaledRefit(_project(granite), granite, run_points, log=lambda s: None, iterations=2).run(start)
    assert accepted_if_finite, "the test must reach the region where the Brazilian fails"
    assert result.point["stiffness_ratio"] <= 2.2 and np.all(np.isfinite(result.residual))
    assert any("not finite" in line and "counts as failed" in line for line in result.history)


def test_a_check_that_was_not_physical_is_null_in_the_json():
    import json
    pair = Candidate(("interaction_range", "grain_shape"), ["bond_detection_factor", "clump_aspect"],
                     screened_error=0.26, checked_error=float("inf"), score=float("inf"))
    out = json.loads(json.dumps(pair.to_json(), allow_nan=False))
    assert out["checked_error"] is None and out["checked_physical"] is False and out["score"] is None
    assert Candidate(("grain_shape",), ["clump_aspect"], checked_error=0.42).to_json()["checked_physical"] is True
