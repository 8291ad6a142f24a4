"""The calibration loop's orchestration on a stub laboratory (an analytic bonded-rock model
that obeys the dimensional scaling exactly, with seed-to-seed scatter): budget plans, stops
that write what was computed, out-of-reach verdicts, seed resolution, confidence intervals,
one- and two-parameter designs.  No DEM run; the DEM end-to-end tests are in test_calibrate.py."""
import json
import math
import zlib

import numpy as np
import pytest

from yadecal.calibration.budget import CalibrationStopped, calibration_plan
from yadecal.calibration.calibrate import Calibrator
from yadecal.calibration.result import save_calibration
from yadecal.calibration.measurements import load_measurements
from yadecal.calibration.project import Project
from yadecal.calibration.scaling import ScaledSpace
from yadecal.lab.laboratory import Laboratory, RunResult
from yadecal.lab.specimen import Specimen

TRUTH = {"bond_tensile_strength": 40e6, "bond_shear_strength": 60e6, "contact_modulus": 30e9,
         "stiffness_ratio": 2.5, "friction_angle": 35.0}


def model(test, cp, mat, seed, scatter):
    """Analytic responses: strengths ∝ bond strength, moduli ∝ contact modulus.  ``scatter``:
    relative seed scatter, one number or test -> number."""
    st, ss, ec = mat["bond_tensile_strength"], mat["bond_shear_strength"], mat["contact_modulus"]
    k, phi = mat["stiffness_ratio"], mat["friction_angle"]
    r = ss / st
    scatter = scatter.get(test, 0.01) if isinstance(scatter, dict) else scatter
    eps = 1 + scatter * (zlib.crc32(f"{seed}{test}{cp}".encode()) % 2001 - 1000) / 1000
    ucs = st * 2.0 * (1 + 0.4 * (r - 1)) * (1 + 0.01 * (phi - 30)) * (1 + 0.04 * (k - 2))
    b = math.tan(math.radians(45 + (15 + 0.5 * phi) / 2)) ** 2
    if test == "ucs":
        return {"peak_stress": ucs * eps, "youngs_modulus": ec * 0.6 * (1 - 0.08 * (k - 2)) * eps,
                "poissons_ratio": (0.08 + 0.05 * (k - 1) + 0.0005 * (phi - 30)) * eps}
    if test == "direct_tension":
        return {"tensile_strength": st * 0.35 * (1 + 0.05 * (r - 1)) * eps}
    return {"peak_stress": (ucs + b * cp) * eps, "confining_pressure": cp}


class StubStore:
    def __init__(self):
        self.records = {}

    def get(self, key):
        return self.records.get(key)

    def reusable(self, key):      # every stub record is a success (RunStore.reusable)
        return self.records.get(key)


class StubLab(Laboratory):
    """The YADE laboratory's requests and keys, with the analytic model instead of YADE."""

    def __init__(self, scatter=0.01):
        super().__init__(store=None)
        self.store, self.scatter, self.runs = StubStore(), scatter, 0

    def run_many(self, requests, workers=1, client=None, progress=True, desc=""):
        out = []
        for q in requests:
            key = q.key("stub")
            cached = key in self.store.records
            if not cached:
                self.runs += 1
                self.store.records[key] = model(q.test, q.conditions.get("confining_pressure", 0.0), q.material,
                                                q.specimen.seed, self.scatter)
            out.append(RunResult(key, "ok", dict(self.store.records[key]), None, "", 0.0, 0.0, cached, q))
        return out


class StubEngine:
    version = "stub"


@pytest.fixture
def stub():
    lab = StubLab()
    lab.engine = StubEngine()
    return lab


ROWS = [("ucs", 0, "peak_stress", "MPa"), ("ucs", 0, "youngs_modulus", "GPa"), ("ucs", 0, "poissons_ratio", "-"),
        ("direct_tension", 0, "tensile_strength", "MPa"), ("triaxial_compression", 5, "peak_stress", "MPa"),
        ("triaxial_compression", 10, "peak_stress", "MPa"), ("triaxial_compression", 20, "peak_stress", "MPa")]
FACTOR = {"MPa": 1e6, "GPa": 1e9, "-": 1.0}


def write_twin(path, rows=ROWS, truth=TRUTH, override=None, seeds=(101, 102, 103), scatter=0.01):
    lines = ["test,confining_pressure_MPa,property,value,unit,std"]
    for test, cp, prop, unit in rows:
        vals = [model(test, cp * 1e6, truth, s, scatter)[prop] for s in seeds]
        v = (override or {}).get(prop, float(np.mean(vals)) / FACTOR[unit])
        lines.append(f"{test},{cp},{prop},{v:.6g},{unit},{0.02 * v:.3g}")
    path.write_text("\n".join(lines) + "\n")
    return load_measurements(path)


def full_project(**kw):
    opts = dict(free={"bond_tensile_strength": (20e6, 80e6), "bond_shear_strength": (30e6, 120e6),
                      "contact_modulus": (15e9, 60e9), "stiffness_ratio": (1.0, 4.0), "friction_angle": (20.0, 50.0)},
                specimen=Specimen(n_particles=300), tolerance=0.03, budget=150, workers=1,
                unseen_packings=0)       # the hold-out: its own tests below, the rest count the answer's runs
    opts.update(kw)
    return Project(**opts)


def test_scaled_space_splits_scales_from_dimensionless_factors(stub, tmp_path):
    meas = write_twin(tmp_path / "m.csv")
    space, why = ScaledSpace.of(full_project(), meas)
    assert why == "" and space.scale_names == ("bond_tensile_strength", "contact_modulus")
    assert space.shape_names == ("bond_strength_ratio", "stiffness_ratio", "friction_angle")
    v = space.free_values({"bond_strength_ratio": 1.5, "stiffness_ratio": 2, "friction_angle": 30}, 40e6, 30e9)
    assert v["bond_shear_strength"] == pytest.approx(60e6) and space.shape_of(v)["bond_strength_ratio"] == 1.5
    joint = full_project(model="jcfpm", fixed={"joint_normal_stiffness": 1e10})
    assert ScaledSpace.of(joint, meas)[0] is None
    # a free numerical setting (`calibrate --with interaction_range`) is a dimensionless factor too;
    # it raised a KeyError before any run (the tutorial, session 14)
    from yadecal.diagnosis.effects import apply_effects
    ranged, why = ScaledSpace.of(apply_effects(full_project(), ["interaction_range"]), meas)
    assert why == "" and "bond_detection_factor" in ranged.shape_names


def test_scaled_loop_matches_a_five_parameter_twin_in_few_runs(stub, tmp_path):
    meas = write_twin(tmp_path / "m.csv")
    logs = []
    cal = Calibrator(stub, full_project(unseen_packings=2), meas, progress=False, log=logs.append).run()
    assert cal.method == "scaled" and cal.converged, cal.summary()
    assert logs[0].startswith("budget plan, 150 DEM runs: design")
    assert cal.runs_used <= 80 and cal.dem_runs == stub.runs        # the answer's own runs
    # then the answer once more on two packings no step ran on: every test on each, where it holds
    u = cal.unseen
    assert u["packings"][0] > max(p["seed"] for p in cal.points if p["seed"] not in u["packings"])
    assert len(u["packings"]) == 2 and all(r["seeds"] == 2 for r in u["rows"])
    assert stub.runs == cal.runs_used + 2 * len(meas.conditions())
    assert u["within_tolerance"] and u["error"] <= 0.03 and u["pooled_error"] <= 0.03
    assert u["pooled_packings"] == 5 and all(r["seeds"] == 5 for r in u["pooled_rows"])
    assert "which no step ran on" in cal.summary() and "over all 5 packings" in cal.summary()
    assert "the match holds" in cal.summary()
    assert all(abs(r["relative_error"]) <= 0.03 for r in cal.comparison)
    assert all(r["seeds"] == 3 and r["simulated_se"] is not None and r["z"] is not None for r in cal.comparison)
    ints = cal.intervals["intervals"]
    for k in ("bond_tensile_strength", "contact_modulus"):
        assert ints[k]["identified"] and ints[k]["low"] < cal.parameters[k] < ints[k]["high"]
    save_calibration(cal, tmp_path / "c.json")
    data = json.loads((tmp_path / "c.json").read_text())
    for key in ("method", "complete", "incomplete", "left_undone", "plan", "resolution", "resolved",
                "parameter_intervals", "out_of_reach", "verdict", "warnings", "scaling", "validated"):
        assert key in data
    assert data["complete"] and not data["incomplete"] and data["plan"]["budget"] == 150


def test_full_loop_is_far_more_expensive_on_the_same_twin(stub, tmp_path):
    meas = write_twin(tmp_path / "m.csv", rows=ROWS[:3])
    proj = full_project(free={k: full_project().free[k] for k in ("bond_tensile_strength", "contact_modulus",
                                                                  "stiffness_ratio")},
                        fixed={"friction_angle": 35.0}, tied={"bond_shear_strength": ("bond_tensile_strength", 1.5)})
    scaled = Calibrator(stub, proj, meas, progress=False, log=lambda s: None).run()
    new = stub.runs
    full = Calibrator(stub, proj, meas, progress=False, log=lambda s: None, method="full").run()
    assert scaled.converged and full.method == "full" and full.dem_runs >= 2 * new
    assert set(full.intervals["intervals"]) == set(proj.free)


def test_out_of_reach_quantity_stops_the_loop_with_a_verdict(stub, tmp_path):
    meas = write_twin(tmp_path / "m.csv", override={"poissons_ratio": 0.45})   # the model's nu stays < 0.25
    cal = Calibrator(stub, full_project(), meas, progress=False, log=lambda s: None).run()
    assert not cal.converged and cal.complete
    assert [o["key"] for o in cal.out_of_reach] == ["ucs_p0_poissons_ratio"]
    assert cal.out_of_reach[0]["direction"] == "too low"
    assert "Poisson's ratio in uniaxial compression (the model stays too low" in cal.verdict
    assert "kn/ks at its upper bound" in cal.verdict and "yadecal diagnose" in cal.verdict
    assert cal.dem_runs < 100


def test_budget_is_a_plan_the_design_shrinks_and_the_stop_keeps_the_best_point(stub, tmp_path):
    meas = write_twin(tmp_path / "m.csv")
    per_point = len(meas.conditions())
    budget = 5 * per_point + 3 * per_point + 2       # a small design and one validation round only
    logs = []
    cal = Calibrator(stub, full_project(budget=budget, tolerance=0.001), meas, progress=False,
                     log=logs.append).run()
    assert cal.dem_runs <= budget and not cal.complete and cal.left_undone
    assert cal.iterations and cal.parameters and "budget exhausted" in cal.stop_reason
    assert "design" in logs[0]
    with pytest.raises(CalibrationStopped) as info:
        Calibrator(stub, full_project(budget=per_point), meas,
                   progress=False, log=lambda s: None).run()
    assert info.value.calibration is not None and not info.value.calibration.validated
    assert "before any validated point" in info.value.sentence


def test_coarse_seed_scatter_adds_seeds_then_says_it_is_not_resolved(tmp_path):
    lab = StubLab(scatter=0.3)                # sd ~17 %: a 3 % tolerance needs ~30 seeds
    lab.engine = StubEngine()
    meas = write_twin(tmp_path / "m.csv")
    logs = []
    cal = Calibrator(lab, full_project(tolerance=0.03), meas, progress=False, log=logs.append).run()
    assert cal.resolved is False and not cal.converged
    assert any("resolution too coarse for a 3 % tolerance" in w for w in cal.warnings)
    assert any("more runs at the same point" in line for line in logs)     # seeds were added first
    # the extra seeds stand behind the answer: its own runs, or the packings a paired validation rests on
    assert max(r.get("paired_seeds") or r["seeds"] for r in cal.comparison) > 3


@pytest.mark.parametrize("rows, free", [
    (ROWS[:1], {"bond_tensile_strength": (10e6, 90e6)}),
    (ROWS[:2], {"bond_tensile_strength": (10e6, 90e6), "contact_modulus": (10e9, 60e9)}),
    (ROWS[:3], {"bond_tensile_strength": (10e6, 90e6), "stiffness_ratio": (1.0, 4.0)})])
@pytest.mark.parametrize("method", ["scaled", "full"])
def test_one_and_two_free_parameters_calibrate(stub, tmp_path, rows, free, method):
    meas = write_twin(tmp_path / "m.csv", rows=rows)
    proj = Project(free=free, fixed={"friction_angle": 35.0, "contact_modulus": 30e9, "stiffness_ratio": 2.5}
                   if "contact_modulus" not in free and "stiffness_ratio" not in free else
                   {"friction_angle": 35.0, **({"contact_modulus": 30e9} if "contact_modulus" not in free else
                                               {"stiffness_ratio": 2.5})},
                   tied={"bond_shear_strength": ("bond_tensile_strength", 1.5)},
                   specimen=Specimen(n_particles=300), tolerance=0.03, budget=120, workers=1)
    cal = Calibrator(stub, proj, meas, progress=False, log=lambda s: None, method=method).run()
    assert all(abs(r["relative_error"]) <= 0.03 for r in cal.comparison), cal.summary()


def test_plan_describes_every_phase():
    plan = calibration_plan(200, tests=5, design_points=11, validation_seeds=3, pilot=True)
    text = plan.describe()
    assert "pilot 5" in text and "design 55" in text and "validation" in text
    assert plan.planned <= 200


def test_probes_on_the_design_packing_come_before_the_validation(stub, tmp_path):
    meas = write_twin(tmp_path / "m.csv")
    logs = []
    cal = Calibrator(stub, full_project(budget=75, tolerance=0.05), meas, progress=False, log=logs.append,
                     criterion="rms").run()
    per_point = len(meas.conditions())
    assert cal.converged and cal.runs_used == stub.runs <= 75, cal.summary()
    assert "probes" in logs[0] and "screening" not in logs[0]
    kinds = [it.kind for it in cal.iterations]
    assert kinds[-1] == "validation" and set(kinds) <= {"probe", "validation"}
    probes = [it for it in cal.iterations if it.kind == "probe"]
    assert all(r["seeds"] == 1 for it in probes for r in it.validation)
    assert all(not it.within_tolerance for it in probes)
    assert stub.runs <= 5 * per_point + 4 * per_point + 3 * per_point      # screen + probes + validation
    assert all(r["seeds"] == 3 for r in cal.comparison)
    assert all(abs(r["z"]) <= 2 for r in cal.comparison) and cal.error <= 0.05


def test_extra_seeds_go_only_to_the_test_that_scatters(tmp_path):
    scatter = {"ucs": 0.3}                    # the rest 1 %
    lab = StubLab(scatter=scatter)
    lab.engine = StubEngine()
    meas = write_twin(tmp_path / "m.csv")       # consistent measurements, 1 % scatter
    logs = []
    cal = Calibrator(lab, full_project(budget=150, tolerance=0.03), meas, progress=False, log=logs.append,
                     criterion="rms").run()
    assert any("more runs at the same point (ucs 0 MPa:" in line for line in logs), logs
    seeds = {r["test"]: r.get("paired_seeds") or r["seeds"] for r in cal.comparison}   # the seeds behind each
    assert seeds["ucs"] > 3 and 2 <= seeds["direct_tension"] <= 3 and 2 <= seeds["triaxial_compression"] <= 3
    added = [line for line in logs if "more runs at the same point" in line]
    assert all("direct_tension" not in line and "triaxial" not in line for line in added)


def test_screening_start_is_a_small_orthogonal_design(stub, tmp_path):
    from yadecal.calibration.sequential import screening_start
    d3 = screening_start(3)
    assert d3.shape == (5, 3) and np.allclose(d3[:4].T @ d3[:4], 4 * np.eye(3))
    assert screening_start(1).ravel().tolist() == [-1.0, 0.0, 1.0]
    with pytest.raises(ValueError, match="criterion"):
        Calibrator(stub, full_project(), write_twin(tmp_path / "m.csv"), criterion="some")


def test_trust_region_keeps_the_optimum_near_its_anchor(stub, tmp_path):
    from yadecal.calibration.sequential import ScaledModel
    meas = write_twin(tmp_path / "m.csv")
    cal = Calibrator(stub, full_project(budget=75, tolerance=0.05), meas, progress=False, log=lambda s: None,
                     criterion="rms")
    cal.run()
    space = cal.space
    model = ScaledModel(space, meas, cal.points, space.reference_scales()[0], {})
    centre = np.array([-0.8, 0.8, -0.8])
    opt = model.optimum({}, centre=centre, radius=0.1)
    assert np.all(np.abs(opt["coded"] - centre) <= 0.1 + 1e-9)
    free = model.optimum({})
    assert free["desirability"] >= opt["desirability"] - 1e-9


def test_better_ranks_a_resolved_validation_above_a_lucky_one():
    from yadecal.calibration.result import better

    def rows(n):
        return [{"seeds": n}]
    probe = (0.001, {}, rows(1), {})
    lucky = (0.005, {}, rows(3), {"k": {"resolved": False}})
    resolved = (0.015, {}, rows(11), {"k": {"resolved": True}})
    assert better(lucky[2], lucky[0], probe, lucky[3])              # several seeds beat one packing
    assert better(resolved[2], resolved[0], lucky, resolved[3])     # resolved beats lucky
    assert not better(lucky[2], lucky[0], resolved, lucky[3])
    assert better(rows(11), 0.01, resolved, {"k": {"resolved": True}})    # then the lower error


class LuckyLab(StubLab):
    """The stub rock, but every packing after the third carries 15 % more in compression: the
    validation packings (1-3) agree with each other, the rock does not."""

    def run_many(self, requests, **kw):
        out = super().run_many(requests, **kw)
        for r, q in zip(out, requests):
            if q.specimen.seed > 3 and "peak_stress" in r.properties:
                r.properties["peak_stress"] *= 1.15
        return out


def test_the_hold_out_says_when_the_match_rests_on_the_validation_packings(tmp_path):
    lab = LuckyLab()
    lab.engine = StubEngine()
    meas = write_twin(tmp_path / "m.csv")
    logs = []
    cal = Calibrator(lab, full_project(unseen_packings=2), meas, progress=False, log=logs.append).run()
    assert cal.converged and cal.error <= 0.03                     # on packings 1-3 (and the design's)
    u = cal.unseen
    assert not u["within_tolerance"] and u["error"] > 0.05, cal.summary()
    ucs = next(r for r in u["rows"] if r["key"] == "ucs_p0_peak_stress")
    assert ucs["relative_error"] == pytest.approx(0.15, abs=0.03)
    # over the five packings the UCS is about 2/5 of 15 % high: beyond the 3 % tolerance still
    pooled = next(r for r in u["pooled_rows"] if r["key"] == "ucs_p0_peak_stress")
    assert pooled["relative_error"] == pytest.approx(0.06, abs=0.02)
    assert "NOT within the tolerance" in cal.summary() and "rests on its packings" in cal.summary()
    assert any("which no step ran on" in x for x in logs)
    save_calibration(cal, tmp_path / "c.json")
    data = json.loads((tmp_path / "c.json").read_text())
    saved = data["unseen_packings"]
    assert saved["packings"] == u["packings"] and saved["within_tolerance"] is False
    # every packing a run used, the hold-out's included: a later diagnosis's hold-out goes after them
    assert data["packings_used"] == sorted({p["seed"] for p in cal.points} | set(u["packings"]))
    assert data["packings_used"][-1] == u["packings"][-1]


def test_the_hold_out_is_not_run_beyond_the_budget_or_on_an_answer_that_does_not_match(stub, tmp_path):
    from dataclasses import replace
    meas = write_twin(tmp_path / "m.csv")
    c = Calibrator(stub, full_project(unseen_packings=0), meas, progress=False, log=lambda s: None)
    cal = c.run()
    assert cal.converged and cal.unseen == {}                             # none asked
    c.project = replace(c.project, unseen_packings=2, budget=c.dem_runs + 5)
    runs = stub.runs
    c.hold_out(cal)
    tests = len(meas.conditions())
    assert cal.unseen["note"] == (f"not run: the answer on packings {cal.unseen['packings'][0]}–"
                                  f"{cal.unseen['packings'][1]} needs {2 * tests} new DEM runs, 5 left in the budget")
    assert stub.runs == runs and "unseen packings: not run" in cal.summary()
    assert cal.packings_used[-1] < cal.unseen["packings"][0]                # a hold-out not run used none
    far = write_twin(tmp_path / "far.csv", override={"poissons_ratio": 0.45})    # out of the model's reach
    stub3 = StubLab()
    stub3.engine = StubEngine()
    off = Calibrator(stub3, full_project(unseen_packings=2), far, progress=False, log=lambda s: None).run()
    assert not off.converged and off.unseen["note"].startswith("not run: the answer is not within the tolerance")
