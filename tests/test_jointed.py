"""Jointed JCFpm specimens on the real YADE (small): joint orientation, direct shear, DFN discs."""
import json
import math

import pytest

from yadecal.lab.specimen import load, prepare

JOINT = {"joint_friction_angle": math.degrees(math.atan(0.5)), "joint_dilation_angle": 5.0,
         "joint_cohesion": 0.0, "joint_tensile_strength": 0.0}


# direct shear: halves bonded over the usual JCFpm range (with bonds at contacts only, loosely
# attached spheres next to the joint get caught between the halves: workflows/direct_shear.py)
SHEAR_NUMERICS = {"bond_detection_factor": 1.3}
SHEAR = {"joint_dip": 0.0, "confining_pressure": 5e5, "shear_velocity": 0.05, "max_shear_displacement": 0.0003}
BONDED_JOINT_COHESION = 300e3     # Pa, jointCohesion of the bonded-joint run


def joint_material(lab, spec):
    """Table 9 of 001: kn = ks = 2.5e7 N/m per contact -> JCFpm's per-area stiffness."""
    r = load(prepare(spec, lab.store.root, lab.engine))["mean_radius"]
    k = 2.5e7 / (math.pi * r ** 2)
    return dict(JOINT, joint_normal_stiffness=k, joint_shear_stiffness=k)


@pytest.fixture(scope="module")
def jointed_runs(lab, tiny):
    mat = joint_material(lab, tiny)
    q = lab.request
    # a sliding joint never drops to a fraction of a peak: stop at 1 % strain, not the default 3 %
    planes = [q("ucs", model="jcfpm", material=mat, specimen=tiny, conditions={"joint_dip": d, "max_strain": 0.01})
              for d in (0.0, 45.0, 90.0)]
    disc = q("ucs", model="jcfpm", material=mat, specimen=tiny).with_joints(
        [{"dip": 0.0, "dip_direction": 0.0, "centre": None, "radius": 0.012}])
    shear = [q("direct_shear", model="jcfpm", material=dict(mat, joint_cohesion=c), specimen=tiny,
               numerics=SHEAR_NUMERICS, conditions=SHEAR)
             for c in (0.0, BONDED_JOINT_COHESION)]
    reqs = planes + [disc] + shear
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


def test_direct_shear_unbonded_joint_is_coulomb(jointed_runs):
    """An unbonded smooth joint under constant normal stress: the shear stress rises to the
    friction limit and stays there (no start-up spike taken for a peak: the shear velocity is
    ramped up after the normal stress has settled); dilation is the joint's 5 deg."""
    reqs, res = jointed_runs
    p = res[4].properties
    sigma = SHEAR["confining_pressure"]
    assert p["joint_contacts"] > 10
    assert p["normal_stress_mean"] == pytest.approx(sigma, rel=0.02)
    assert p["residual_shear_stress"] / sigma == pytest.approx(0.5, abs=0.01)
    assert p["peak_shear_stress"] <= 1.03 * p["residual_shear_stress"]
    assert p["dilation_angle_measured"] == pytest.approx(5.0, abs=0.5)
    assert p["broken_bonds_shear"] + p["broken_bonds_tensile"] == 0
    header = open(res[4].curve).readline().strip().split(",")
    assert {"shear_displacement", "shear_stress", "normal_stress", "normal_displacement"} <= set(header)


def test_direct_shear_bonded_joint_has_a_peak(jointed_runs, lab, tiny):
    """A bonded joint (jointCohesion) peaks above the friction line, breaks, and slides at the
    friction limit; the peak excess cannot exceed every bond holding at once."""
    reqs, res = jointed_runs
    free, bonded = res[4].properties, res[5].properties
    data = load(prepare(tiny, lab.store.root, lab.engine))
    area = (data["box_max"][0] - data["box_min"][0]) * (data["box_max"][2] - data["box_min"][2])
    all_at_once = BONDED_JOINT_COHESION * bonded["joint_contact_area"] / area
    assert bonded["broken_bonds_shear"] > 0.5 * bonded["joint_contacts"]
    assert bonded["peak_shear_stress"] > 1.1 * free["peak_shear_stress"]
    assert bonded["peak_shear_stress"] - free["residual_shear_stress"] < 1.05 * all_at_once
    assert bonded["residual_shear_stress"] == pytest.approx(free["residual_shear_stress"], rel=0.03)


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
