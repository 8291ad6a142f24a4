"""The YADE virtual laboratory on tiny specimens, for real: properties, trends, the store."""
import json
import math
import shutil

import pytest

from yadecal.lab.laboratory import Laboratory, parse_result
from yadecal.lab.parameters import ParameterError
from yadecal.lab.engines import yade as yade_engine
from yadecal.lab.engines.yade import Outcome, YadeEngine
from yadecal.lab.specimen import Specimen, load, prepare


def run_all(lab, reqs):
    res = lab.run_many(reqs, workers=2, progress=False)
    for q, r in zip(reqs, res):
        assert r.ok, f"{q.test} failed: {r.message}"
    return [r.properties for r in res]


def test_specimen_is_generated_once_and_reports_porosity(lab, tiny):
    path = prepare(tiny, lab.store.root, lab.engine)
    data = load(path)
    assert abs(data["n_particles"] - tiny.n_particles) <= 2
    assert 0.3 < data["porosity"] < 0.5
    r = [s[3] for s in data["spheres"]]
    assert max(r) / min(r) == pytest.approx(tiny.size_ratio, rel=0.1)
    mtime = path.stat().st_mtime
    assert prepare(tiny, lab.store.root, lab.engine) == path and path.stat().st_mtime == mtime


def test_cylinder_is_cut_radially_and_lower_friction_packs_denser(lab):
    cyl = load(prepare(Specimen(shape="cylinder", n_particles=300), lab.store.root, lab.engine))
    xs = [math.hypot(s[0] - 0.025, s[2] - 0.025) for s in cyl["spheres"]]
    assert max(xs) <= 0.025 + 1e-12
    ys = [s[1] for s in cyl["spheres"]]
    assert min(ys) < 0.01 and max(ys) > 0.09          # full height kept
    loose = load(prepare(Specimen(n_particles=300, compaction_friction_deg=30), lab.store.root, lab.engine))
    dense = load(prepare(Specimen(n_particles=300), lab.store.root, lab.engine))
    assert dense["porosity"] < loose["porosity"] - 0.02


def test_ucs_returns_curve_and_properties_and_is_cached(lab, tiny):
    req = lab.request("ucs", specimen=tiny)
    first = lab.run(req)
    assert first.ok, first.message
    p = first.properties
    assert 1e6 < p["peak_stress"] < 1e8
    # tangent (40-60 % of the peak) and secant (at 50 %) moduli of one pre-peak curve: the
    # tangent sees past the platens' seating, so it is the stiffer, but of the same order
    assert 1e9 < p["youngs_modulus_secant"] <= p["youngs_modulus"] < 3 * p["youngs_modulus_secant"]
    assert 0.0 < p["poissons_ratio"] < 0.5
    assert 0 < p["strain_at_peak"] < 0.03
    assert p["broken_bonds_tensile"] + p["broken_bonds_shear"] > 0
    header = open(first.curve).readline().strip().split(",")
    for col in ("axial_strain", "lateral_strain", "volumetric_strain", "axial_stress",
                "broken_bonds_tensile", "broken_bonds_shear"):
        assert col in header
    again = lab.run(req)
    assert again.cached and again.properties == pytest.approx(first.properties)


def test_trends_of_the_bonded_model(lab, tiny):
    """UCS rises with bond strength; E with contact modulus; nu with kn/ks; rolling resistance
    raises the triaxial peak; unbonded contacts lower E and the tensile strength; cohesion that
    disables friction breaks more bonds in shear under confinement."""
    base = {"bond_tensile_strength": 20e6, "bond_shear_strength": 20e6}
    q = lab.request
    reqs = [q("ucs", material=base, specimen=tiny),
            q("ucs", material=dict(base, bond_tensile_strength=40e6, bond_shear_strength=40e6), specimen=tiny),
            q("ucs", material=dict(base, contact_modulus=40e9), specimen=tiny),
            q("ucs", material=dict(base, stiffness_ratio=1.0), specimen=tiny),
            q("ucs", material=dict(base, stiffness_ratio=3.0), specimen=tiny),
            q("triaxial_compression", material=base, conditions={"confining_pressure": 2e6}, specimen=tiny),
            q("triaxial_compression", material=dict(base, rolling_stiffness=1.0, rolling_strength=0.2),
              conditions={"confining_pressure": 2e6}, specimen=tiny),
            q("direct_tension", material=base, specimen=tiny),
            q("direct_tension", material=dict(base, unbonded_fraction=0.4), specimen=tiny),
            q("ucs", material=dict(base, unbonded_fraction=0.4), specimen=tiny),
            q("triaxial_compression", material=dict(base, cohesion_disables_friction=1.0),
              conditions={"confining_pressure": 2e6}, specimen=tiny)]
    (ucs, strong, stiff, kr1, kr3, tx, tx_roll, dt, dt_unb, ucs_unb, tx_cdf) = run_all(lab, reqs)
    assert strong["peak_stress"] > 1.5 * ucs["peak_stress"]
    assert stiff["youngs_modulus"] > 1.6 * ucs["youngs_modulus"]
    assert kr3["poissons_ratio"] > kr1["poissons_ratio"] + 0.03
    assert tx["peak_stress"] > ucs["peak_stress"]
    assert tx_roll["peak_stress"] > 1.05 * tx["peak_stress"]
    assert dt_unb["tensile_strength"] < 0.8 * dt["tensile_strength"]
    assert ucs_unb["youngs_modulus"] < 0.95 * ucs["youngs_modulus"]
    # without friction a compressed bond is weaker in shear: measured 68 shear breaks against 28
    assert tx_cdf["broken_bonds_shear"] > 1.5 * tx["broken_bonds_shear"]


def test_other_tests_run(lab, tiny):
    reqs = [lab.request("triaxial_extension", conditions={"confining_pressure": 2e6}, specimen=tiny),
            lab.request("uniaxial_strain", specimen=tiny),
            lab.request("brazilian", specimen=tiny),
            lab.request("ucs", model="jcfpm", specimen=tiny)]
    ext, us, br, jc = run_all(lab, reqs)
    assert ext["peak_stress"] > 2e6 and ext["confining_pressure"] == pytest.approx(2e6, rel=0.05)
    assert us["constrained_modulus"] > us["youngs_modulus"] * 0.99 and 0 < us["poissons_ratio"] < 0.5
    assert br["tensile_strength"] > 1e5 and br["n_particles"] < tiny.n_particles
    assert jc["peak_stress"] > 1e6


def test_bad_parameters_are_rejected_before_yade_starts(lab, tiny):
    with pytest.raises(ParameterError, match="bond_tensile_strength"):
        lab.request("ucs", material={"bond_tensile_strength": -5})
    with pytest.raises(ParameterError, match="rolling_stiffness"):
        lab.request("ucs", model="jcfpm", material={"rolling_stiffness": 1.0})
    with pytest.raises(ParameterError, match="bond_strenght"):
        lab.request("ucs", material={"bond_strenght": 1e6})
    with pytest.raises(ParameterError, match="confining_pressure"):
        lab.request("triaxial_compression", conditions={"confining_pressure": float("nan")})
    with pytest.raises(ParameterError, match="cohesion_disables_friction = 0.5 is a switch"):
        lab.request("ucs", material={"cohesion_disables_friction": 0.5})
    with pytest.raises(ParameterError, match="does not exist in the jcfpm model"):
        lab.request("ucs", model="jcfpm", material={"cohesion_disables_friction": 1})


def test_hung_run_is_killed_and_recorded_and_the_batch_goes_on(tmp_path, yade_available, tiny, lab,
                                                              monkeypatch):
    packing = prepare(tiny, lab.store.root, lab.engine)      # the session's packing: not timed out
    (tmp_path / "specimens").mkdir()
    shutil.copy(packing, tmp_path / "specimens" / packing.name)
    monkeypatch.setattr(yade_engine, "POLL_S", 1.0)         # the timeout is seen within a second
    lab = Laboratory(tmp_path, YadeEngine(timeout=3))
    slow = lab.request("ucs", conditions={"strain_rate": 0.001}, specimen=tiny)
    fast_lab = Laboratory(tmp_path)
    good = fast_lab.request("direct_tension", specimen=tiny)
    res = lab.run_many([slow], progress=False) + fast_lab.run_many([good], progress=False)
    assert res[0].status == "failed" and "timed out" in res[0].message
    assert res[1].ok
    rec = lab.store.get(res[0].key)
    assert rec["status"] == "failed" and "timed out" in rec["message"]


def test_crash_without_result_file_is_a_failure(tmp_path):
    status, props, message, _ = parse_result(tmp_path, Outcome(-6, "Aborted", 1.0))
    assert status == "failed" and "without writing result.json" in message
    (tmp_path / "result.json").write_text(json.dumps({"status": "ok", "properties": {"peak_stress": float("nan")}}))
    status, _, message, _ = parse_result(tmp_path, Outcome(0, "", 1.0))
    assert status == "failed" and "peak_stress" in message
