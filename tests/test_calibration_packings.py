"""Packing offsets (calibration/packings.py): recovered from the points run on several packings,
the reference is the mean packing, and a one-packing run is taken to it.  No DEM run."""
import math

import numpy as np
import pytest

from yadecal.calibration.packings import PackingOffsets, describe, packing_offsets, paired_error, within_reference

OFFSET = {1: 0.14, 2: -0.05, 3: 0.02, 4: -0.08, 5: -0.03}     # packing 1 is 14 % strong


def point(factors, seed, value):
    return {"factors": factors, "seed": seed, "responses": {"ucs": value * (1 + OFFSET[seed])}}


def test_consistent_offsets_are_recovered_relative_to_the_mean_packing():
    a, b = {"kn_ks": 2.0}, {"kn_ks": 3.0}
    pts = [point(a, s, 40e6) for s in (1, 2, 3)] + [point(b, s, 55e6) for s in (1, 2, 3, 4, 5)] + \
          [point({"kn_ks": 2.5}, 1, 47e6)]                    # a one-packing design point: no information
    off = packing_offsets(pts, ["ucs"])["ucs"]
    assert off.points == 2 and sorted(off.log_offset) == [1, 2, 3, 4, 5]
    logs = {s: math.log1p(v) for s, v in OFFSET.items()}
    mean = np.mean(list(logs.values()))
    for s, b_s in off.log_offset.items():
        assert b_s == pytest.approx(logs[s] - mean, abs=1e-9)
    assert off.residual_sd == pytest.approx(0.0, abs=1e-9)
    # the one-packing point at kn/ks 2.5, taken to the mean packing
    corrected = 47e6 * (1 + OFFSET[1]) * off.correction(1)
    assert corrected == pytest.approx(47e6 * math.exp(logs[1] - (logs[1] - mean)), rel=1e-9)
    assert off.correction(99) == 1.0                          # an unseen packing is not corrected
    assert describe({"ucs": off}, 1, {"ucs": "UCS"}).startswith("packing 1: UCS +")


def test_a_paired_mean_carries_the_reference_error_and_the_corrected_scatter():
    b = [0.1, -0.1, 0.05, -0.05, 0.0, 0.08, -0.08, 0.02, -0.02]       # nine packings seen
    off = PackingOffsets(dict(enumerate(b, 1)), points=1)
    p = paired_error(100.0, 1.0, 3, off)
    sd_b = float(np.std(b, ddof=1))
    assert p["packing_sd"] == pytest.approx(100 * sd_b)
    assert p["se"] == pytest.approx(math.hypot(1.0 / math.sqrt(3), 100 * sd_b / 3))
    assert p["paired_seeds"] == 9 and 3 <= p["effective_seeds"] <= 9      # near 9: the correction is good
    assert paired_error(100.0, None, 1, off) is None and paired_error(100.0, 1.0, 3, PackingOffsets()) is None


def test_a_paired_mean_of_few_seeds_can_beat_a_plain_mean_of_many_a_lucky_one_cannot():
    from yadecal.calibration.result import better

    def rows(n, err, se, **kw):
        return [{"seeds": n, "relative_error": err, "simulated_se": se, "measured": 100.0, **kw}]
    unresolved = {"k": {"resolved": False}}
    many = (0.063, {}, rows(11, 0.063, 2.8), unresolved)                      # round 1 of the 1000-sphere twin
    paired = rows(3, 0.005, 2.9, paired_seeds=11, effective_seeds=9)
    lucky = rows(3, 0.01, 5.0)                                               # 3 plain seeds: se 5 %
    assert better(paired, 0.005, many, unresolved)
    assert not better(lucky, 0.01, (0.03, {}, rows(11, 0.03, 2.8), unresolved), unresolved)


def test_a_probe_is_judged_no_closer_than_its_mean_packing_is_known():
    three = PackingOffsets({1: math.log(1.14), 2: math.log(0.94), 3: math.log(1.03)}, points=1)
    ref = three.reference_se                                    # about 5.6 % from 3 packings
    assert 0.04 < ref < 0.07
    probe = [{"key": "ucs", "relative_error": 0.045}, {"key": "nu", "relative_error": -0.01}]
    assert within_reference(probe, {"ucs": three}, 0.02)        # 4.5 % <= 2 % + 5.6 %: as close as it can tell
    assert not within_reference(probe, {}, 0.02)                # no reference error known: the tolerance only
    assert not within_reference([{"key": "ucs", "relative_error": 0.09}], {"ucs": three}, 0.02)
    assert not within_reference([{"key": "ucs", "relative_error": None}], {"ucs": three}, 0.02)


def test_no_replicated_point_gives_no_offsets_and_inconsistent_ones_a_residual():
    pts = [point({"kn_ks": k}, 1, 40e6) for k in (1.0, 2.0, 3.0)]
    assert packing_offsets(pts, ["ucs"])["ucs"].log_offset == {}
    rng = np.random.default_rng(0)
    pts = [{"factors": {"kn_ks": k}, "seed": s, "responses": {"ucs": 40e6 * (1 + 0.1 * rng.standard_normal())}}
           for k in (1.0, 2.0, 3.0) for s in (1, 2, 3)]
    off = packing_offsets(pts, ["ucs"])["ucs"]
    assert off.points == 3 and off.residual_sd > 0.02            # no common offset: the fit says so


# -- the scaled loop on a stub laboratory whose packing 1 is 14 % strong ------------------------
from yadecal.calibration.calibrate import Calibrator                          # noqa: E402
from yadecal.calibration.measurements import load_measurements                # noqa: E402
from yadecal.calibration.project import Project                               # noqa: E402
from yadecal.lab.laboratory import Laboratory, RunResult                      # noqa: E402
from yadecal.lab.specimen import Specimen                                     # noqa: E402

# consistent packing offsets (1 is strong, the mean of 1-11 is 0) and 0.5 % inconsistent noise
PACKING = dict(zip(range(1, 12), [0.14, -0.06, 0.03, -0.09, 0.05, -0.02, -0.07, 0.04, -0.03, 0.01, 0.0]))


def ucs_model(mat, seed):
    st, ec, k = mat["bond_tensile_strength"], mat["contact_modulus"], mat["stiffness_ratio"]
    b = PACKING.get(seed, 0.0)
    noise = 0.005 * math.sin(1e3 * k + 7 * seed)
    return {"peak_stress": st * 2.0 * (1 + 0.04 * (k - 2)) * (1 + b + noise),
            "youngs_modulus": ec * 0.6 * (1 - 0.08 * (k - 2)) * (1 + 0.4 * b + noise),
            "poissons_ratio": (0.08 + 0.05 * (k - 1)) * (1 - 0.8 * b + noise)}


class OffsetLab(Laboratory):
    def __init__(self):
        super().__init__(store=None)
        self.records = {}
        self.store = type("Store", (), {"reusable": lambda _, key: self.records.get(key)})()
        self.engine = type("Engine", (), {"version": "stub"})()

    def run_many(self, requests, workers=1, client=None, progress=True, desc=""):
        out = []
        for q in requests:
            key = q.key("stub")
            cached = key in self.records
            self.records.setdefault(key, ucs_model(q.material, q.specimen.seed))
            out.append(RunResult(key, "ok", dict(self.records[key]), None, "", 0.0, 0.0, cached, q))
        return out


TRUTH = {"bond_tensile_strength": 57e6, "contact_modulus": 33e9, "stiffness_ratio": 2.7}


def ucs_twin(tmp_path, budget=20, truth=TRUTH):
    """The 3-parameter UCS problem on OffsetLab: measurements of the mean packing."""
    mean = ucs_model(truth, seed=0)                     # the mean packing (offset 0), as a lab would see it
    rows = [("peak_stress", 1e6, "MPa"), ("youngs_modulus", 1e9, "GPa"), ("poissons_ratio", 1.0, "-")]
    (tmp_path / "m.csv").write_text("test,confining_pressure_MPa,property,value,unit,std\n" + "".join(
        f"ucs,0,{p},{mean[p] / f:.6g},{u},{0.01 * mean[p] / f:.3g}\n" for p, f, u in rows))
    meas = load_measurements(tmp_path / "m.csv")
    project = Project(free={"bond_tensile_strength": (30e6, 90e6), "contact_modulus": (15e9, 60e9),
                            "stiffness_ratio": (1.0, 4.0)}, fixed={"friction_angle": 30.0},
                      tied={"bond_shear_strength": ("bond_tensile_strength", 1.0)},
                      specimen=Specimen(n_particles=300), tolerance=0.02, budget=budget, workers=1)
    return meas, project


def test_the_scaled_loop_is_not_fooled_by_a_strong_design_packing(tmp_path):
    meas, project = ucs_twin(tmp_path)
    logs = []
    cal = Calibrator(OffsetLab(), project, meas, progress=False, log=logs.append, method="scaled").run()
    ucs = next(r for r in cal.comparison if r["property"] == "peak_stress")
    # a probe on packing 1 alone would put the mean packing's UCS ~12 % low; the offsets remove that
    assert any("paired with 11 packings" in line for line in logs)
    assert abs(ucs["relative_error"]) <= 0.02 and cal.converged
    assert cal.parameters["bond_tensile_strength"] == pytest.approx(57e6, rel=0.03)


def test_the_design_centre_on_the_validation_packings_corrects_the_first_probe(tmp_path):
    meas, project = ucs_twin(tmp_path)
    logs = []
    calibrator = Calibrator(OffsetLab(), project, meas, progress=False, log=logs.append, method="scaled")
    calibrator.run()
    centre = [p for p in calibrator.points[:5] if abs(p["factors"]["stiffness_ratio"] - 2.5) < 1e-9]
    assert sorted(p["seed"] for p in centre) == [1, 2, 3]         # centre replicates on the validation packings
    first_probe = next(n for n, line in enumerate(logs) if line.startswith("round 1"))
    # packing 1 is 14 % strong, the mean of packings 1-3 3.7 %: its offset from that mean, +10.0 %
    assert "the probe is taken to the mean packing (packing 1: ucs: peak_stress +10.0 %" in logs[first_probe]


def test_the_full_loop_fits_its_surfaces_at_the_mean_packing(tmp_path):
    truth = {"bond_tensile_strength": 40e6, "contact_modulus": 22e9, "stiffness_ratio": 1.6}   # off the centre
    meas, project = ucs_twin(tmp_path, budget=18, truth=truth)     # one Box-Behnken iteration + its validation
    calibrator = Calibrator(OffsetLab(), project, meas, progress=False, log=lambda s: None, method="full")
    calibrator.run()
    # 13 of the 15 design runs are on packing 1 (14 % strong; packings 2, 3 only at the centre):
    # fitted raw, the quadratic terms take packing 1's offset for curvature away from the centre
    surfaces = calibrator.fit_surfaces(project.problem)
    x = np.array([[truth[n] for n in project.problem.names]])
    mean_123 = np.mean([ucs_model(truth, s)["peak_stress"] for s in (1, 2, 3)])
    assert surfaces["ucs_p0_peak_stress"].predict(x)[0] == pytest.approx(mean_123, rel=0.01)
