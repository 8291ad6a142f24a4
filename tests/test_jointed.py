"""Jointed JCFpm specimens on the real YADE (small): joint orientation, direct shear, DFN discs."""
import json
import math

import pytest

from yadecal.specimen import load, prepare

JOINT = {"joint_friction_angle": math.degrees(math.atan(0.5)), "joint_dilation_angle": 5.0,
         "joint_cohesion": 0.0, "joint_tensile_strength": 0.0}


def joint_material(lab, spec):
    """Table 9 of 001: kn = ks = 2.5e7 N/m per contact -> JCFpm's per-area stiffness."""
    r = load(prepare(spec, lab.store.root, lab.engine))["mean_radius"]
    k = 2.5e7 / (math.pi * r ** 2)
    return dict(JOINT, joint_normal_stiffness=k, joint_shear_stiffness=k)


@pytest.fixture(scope="module")
def jointed_runs(lab, tiny):
    mat = joint_material(lab, tiny)
    q = lab.request
    planes = [q("ucs", model="jcfpm", material=mat, specimen=tiny, conditions={"joint_dip": d})
              for d in (0.0, 45.0, 90.0)]
    disc = q("ucs", model="jcfpm", material=mat, specimen=tiny).with_joints(
        [{"dip": 0.0, "dip_direction": 0.0, "centre": None, "radius": 0.012}])
    shear = q("direct_shear", model="jcfpm", material=mat, specimen=tiny,
              conditions={"joint_dip": 0.0, "confining_pressure": 5e5, "shear_velocity": 0.05,
                          "max_shear_displacement": 0.0003})
    reqs = planes + [disc, shear]
    res = lab.run_many(reqs, workers=2, progress=False)
    for r in res:
        assert r.ok, r.message
    return reqs, res


def test_ucs_depends_on_joint_orientation(jointed_runs):
    """An unbonded joint at 45 deg (steeper than its 26.6 + 5 deg friction + dilation) slides:
    far weaker than with the joint normal (0 deg) or parallel (90 deg) to the load."""
    _, res = jointed_runs
    u0, u45, u90 = (r.properties["peak_stress"] for r in res[:3])
    assert u45 < 0.7 * min(u0, u90)
    assert u0 > 1e6 and u90 > 1e6


def test_direct_shear_peak_and_residual(jointed_runs, lab):
    reqs, res = jointed_runs
    p = res[4].properties
    assert p["peak_shear_stress"] >= p["residual_shear_stress"] > 0
    assert p["joint_contacts"] > 10
    assert p["normal_stress_mean"] == pytest.approx(5e5, rel=0.1)
    # a smooth unbonded joint: tau / sigma_n near tan(friction + dilation), far below intact rock
    assert 10 < p["peak_friction_angle"] < 50
    header = open(res[4].curve).readline().strip().split(",")
    assert {"shear_displacement", "shear_stress", "normal_stress", "normal_displacement"} <= set(header)


def test_dfn_disc_marks_spheres_on_joint(jointed_runs, lab):
    """A finite disc marks spheres around its part of the plane only; the run key holds it."""
    reqs, res = jointed_runs
    info_plane = json.loads((lab.store.run_dir(res[0].key) / "joints.json").read_text())
    info_disc = json.loads((lab.store.run_dir(res[3].key) / "joints.json").read_text())
    assert info_disc["spheres_on_joint"] > 5
    assert info_disc["spheres_on_joint"] < 0.6 * info_plane["spheres_on_joint"]
    assert reqs[3].key("x") != reqs[3].with_joints([]).key("x")
    assert reqs[3].joint[0]["radius"] == 0.012
    assert lab.request("ucs", model="jcfpm", conditions={"joint_dip": 30.0}).joint[0]["dip"] == 30.0
