"""The reference DEM (yadecal.refdem.model) against the contact law, lattice closed forms and YADE.

Real YADE, never skipped.  YADE runs go to a one-worker thread pool so that they overlap
with the reference DEM in this process: at most two busy processes.
"""
import json
import math
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

from yadecal.refdem import model as refdem
from yadecal.lab import resources
from yadecal.lab.engines.yade import YadeEngine
from yadecal.lab.laboratory import DEFAULT_STRAIN_RATE, LAB_SCENE, TEST_DEFAULTS, scene_conditions
from yadecal.lab.parameters import validate_conditions, validate_material, validate_numerics
from yadecal.lab.specimen import prepare

TWO_SPHERES = resources.scene("two_spheres.py")
MAT = validate_material("cohfrict", {})
POOL = ThreadPoolExecutor(max_workers=1)


def yade_two_spheres(work: Path, material, radii, mode, velocity, steps) -> dict:
    work.mkdir(parents=True, exist_ok=True)
    (work / "p.json").write_text(json.dumps({"material": material, "radii": list(radii), "mode": mode,
                                             "velocity": velocity, "steps": steps,
                                             "out": str(work / "out.json")}))
    out = YadeEngine().run_script(TWO_SPHERES, work / "p.json", work, timeout=300)
    assert (work / "out.json").exists(), f"two_spheres scene failed ({out.returncode}):\n{out.log_tail}"
    return json.loads((work / "out.json").read_text())


def yade_lab_file(work: Path, test, specimen: dict, material, conditions, numerics=None) -> dict:
    """scenes/lab.py on a hand-made specimen file, with a run.json built like Laboratory.run
    (and conditions defaulted as refdem.run does)."""
    work.mkdir(parents=True, exist_ok=True)
    (work / "specimen.json").write_text(json.dumps(specimen))
    cond = validate_conditions(test, {**TEST_DEFAULTS.get(test, {}), "strain_rate": DEFAULT_STRAIN_RATE,
                                      **conditions})
    (work / "run.json").write_text(json.dumps({
        "model": "cohfrict", "material": material, "test": test,
        "conditions": scene_conditions(cond), "specimen": str(work / "specimen.json"),
        "numerics": dict(validate_numerics(numerics or {}), seed=0), "joint": None, "out_dir": str(work)}))
    out = YadeEngine().run_script(LAB_SCENE, work / "run.json", work, timeout=600)
    res = json.loads((work / "result.json").read_text())
    assert res["status"] == "ok", f"{res['message']}\n{out.log_tail}"
    return dict(res["properties"], n_bonds=res["n_bonds"])


# ------------------------------------------------------------------------------------------
# 1. Two bonded spheres: the contact law itself
# ------------------------------------------------------------------------------------------
R1, R2 = 0.002, 0.003
KN = 2 * MAT["contact_modulus"] * R1 * R2 / (R1 + R2)
DT = 0.5 * min(R1, R2) * math.sqrt(MAT["density"] / MAT["contact_modulus"])


def _setup(mode):
    k = KN if mode == "normal" else KN / MAT["stiffness_ratio"]
    strength = MAT["bond_tensile_strength"] if mode == "normal" else MAT["bond_shear_strength"]
    limit = strength * math.pi * min(R1, R2) ** 2
    return k, limit, limit / k / (500 * DT)        # breaks after ~500 steps


@pytest.fixture(scope="module")
def two_sphere_runs(tmp_path_factory, yade_available):
    base = tmp_path_factory.mktemp("two_spheres")
    runs = {}
    for mode in ("normal", "shear"):
        k, limit, v = _setup(mode)
        runs[mode] = {"yade": POOL.submit(yade_two_spheres, base / mode, MAT, (R1, R2), mode, v, 520),
                      "reference": refdem.two_spheres(MAT, (R1, R2), mode, v, 520)}
    return {m: {e: (r.result() if e == "yade" else r) for e, r in d.items()} for m, d in runs.items()}


@pytest.mark.parametrize("engine", ["reference", "yade"])
@pytest.mark.parametrize("mode", ["normal", "shear"])
def test_two_bonded_spheres_follow_the_contact_law(two_sphere_runs, mode, engine):
    k, limit, v = _setup(mode)
    rec = two_sphere_runs[mode][engine]
    assert rec["kn"] == pytest.approx(KN, rel=1e-12)
    assert rec["ks"] == pytest.approx(KN / MAT["stiffness_ratio"], rel=1e-12)
    bonded = np.array(rec["bonded"])
    nb = int(bonded.sum())
    assert bonded[:nb].all() and not bonded[nb:].any()
    # the force of a step is computed before that step moves the sphere: displacement - v dt
    u = np.array(rec["displacement"][:nb]) - v * rec["dt"]
    f = np.array(rec["force_x"] if mode == "normal" else rec["force_y"])[:nb]
    slope = -np.polyfit(u, f, 1)[0]
    # shear: the normal turns by u / (R1 + R2) < 0.7 %, which costs O(1e-6) of the slope
    assert slope == pytest.approx(k, rel=1e-9 if mode == "normal" else 1e-5)
    if mode == "normal":
        # tension: the bond holds up to pi sigma_t min(R)^2 and the contact is gone at once
        assert -f.min() <= limit * (1 + 1e-9)
        assert -f.min() >= limit - k * v * rec["dt"]
        assert not any(rec["exists"][nb:]) and rec["force_x"][nb] == 0.0
    else:
        # shear: |Fs| <= pi tau min(R)^2 + Fn tan(phi) (Fn < 0: the centres separate a little
        # as sphere 2 moves tangentially); once broken the contact carries no tension
        fn = rec["fn"][nb - 1]
        cap = limit + fn * rec["tan_phi"]
        assert -0.01 * limit < fn < 0
        assert rec["fs"][nb - 1] <= cap * (1 + 1e-9)
        assert rec["fs"][nb - 1] >= cap - k * v * rec["dt"]
        assert rec["force_y"][nb] == 0.0 and not any(rec["exists"][nb + 1:])


def test_two_sphere_force_histories_are_the_same_in_both_engines(two_sphere_runs):
    for mode in ("normal", "shear"):
        y, r = two_sphere_runs[mode]["yade"], two_sphere_runs[mode]["reference"]
        assert y["bonded"] == r["bonded"]
        key = "force_x" if mode == "normal" else "force_y"
        scale = max(abs(x) for x in y[key])
        assert np.max(np.abs(np.array(y[key]) - np.array(r[key]))) < 1e-5 * scale


# ------------------------------------------------------------------------------------------
# 2. Regular packings: closed forms (both engines, the lab's UCS protocol)
# ------------------------------------------------------------------------------------------
ELASTIC = dict(MAT, bond_tensile_strength=1e9, bond_shear_strength=1e9)
ELASTIC_COND = {"strain_rate": 0.4, "max_strain": 0.001}
# Lattice neighbours touch exactly, so with the default factor 1.0 round-off decides whether a
# pair is "within R1 + R2" (about half of them are not).  Any factor in (1, sqrt 2) bonds the
# nearest neighbours only, in both lattices.
LATTICE_NUM = {"bond_detection_factor": 1.1}
LR = 0.003


@pytest.fixture(scope="module")
def lattice_runs(tmp_path_factory, yade_available):
    base = tmp_path_factory.mktemp("lattices")
    specs = {"sc": refdem.sc_specimen(LR, 5, 10, 5), "fcc": refdem.fcc_specimen(LR, 7, 14, 7)}
    futs = {n: POOL.submit(yade_lab_file, base / n, "ucs", s, ELASTIC, ELASTIC_COND, LATTICE_NUM)
            for n, s in specs.items()}
    ref = {n: refdem.run("ucs", s, ELASTIC, ELASTIC_COND, LATTICE_NUM)["properties"] for n, s in specs.items()}
    return {n: {"yade": futs[n].result(), "reference": ref[n]} for n in specs}


@pytest.mark.parametrize("engine", ["reference", "yade"])
def test_simple_cubic_lattice_matches_its_closed_form(lattice_runs, engine):
    p = lattice_runs["sc"][engine]
    cf = refdem.sc_ucs_between_walls(MAT["contact_modulus"], 10)
    assert p["n_bonds"] == 3 * 5 * 5 * 10 - 5 * 5 - 5 * 10 - 10 * 5      # nearest neighbours only
    assert p["broken_bonds_tensile"] + p["broken_bonds_shear"] == 0
    assert p["youngs_modulus"] == pytest.approx(cf["youngs_modulus"], rel=0.005)
    assert abs(p["poissons_ratio"]) < 0.002


def _fcc_neighbour_pairs(nx, ny, nz):
    """Nearest-neighbour pairs of fcc_specimen's sites, counted on the index lattice."""
    sites = {(i, j, k) for i in range(nx) for j in range(ny) for k in range(nz) if (i + j + k) % 2 == 0}
    steps = [(1, 1, 0), (1, -1, 0), (1, 0, 1), (1, 0, -1), (0, 1, 1), (0, 1, -1)]
    return sum((i + a, j + b, k + c) in sites for i, j, k in sites for a, b, c in steps)


@pytest.mark.parametrize("engine", ["reference", "yade"])
def test_fcc_lattice_matches_its_closed_form(lattice_runs, engine):
    """E and nu of the FCC block between platens: lattice constants C11, C12 in series with the
    platen contacts.  The four vertical edges of the block are not affine, hence 2.5 % on E
    (measured -1.8 % at 7x14x7) and 6 % on nu (measured +4.5 %)."""
    p = lattice_runs["fcc"][engine]
    cf = refdem.fcc_ucs_between_walls(MAT["contact_modulus"], MAT["stiffness_ratio"], LR, 7, 14, 7)
    assert p["n_bonds"] == _fcc_neighbour_pairs(7, 14, 7)    # the <110> nearest neighbours only
    assert p["broken_bonds_tensile"] + p["broken_bonds_shear"] == 0
    assert p["youngs_modulus"] == pytest.approx(cf["youngs_modulus"], rel=0.025)
    assert p["poissons_ratio"] == pytest.approx(cf["poissons_ratio"], rel=0.06)


def test_lattices_give_the_same_numbers_in_both_engines(lattice_runs):
    for name, r in lattice_runs.items():
        assert r["reference"]["n_bonds"] == r["yade"]["n_bonds"]
        assert r["reference"]["youngs_modulus"] == pytest.approx(r["yade"]["youngs_modulus"], rel=0.005), name
        assert r["reference"]["poissons_ratio"] == pytest.approx(r["yade"]["poissons_ratio"], abs=0.003), name


# ------------------------------------------------------------------------------------------
# 3. The same random specimen in both engines
# ------------------------------------------------------------------------------------------
# Tolerances (docs/refdem.md): both engines integrate the same equations on the same spheres
# (stress-free bonding, the same bonds), so before the first bond breaks they agree to
# round-off (this specimen: E within 0.02 %, nu within 0.0014).  Failure is a chaotic cascade:
# once one bond breaks a step earlier in one engine the trajectories drift apart, so the
# peaks may differ (measured: UCS 0.01 %, UCS kn/ks = 3 1.3 %, tension 0.01 %).  5 % on E and
# on both peaks keeps that room; it stays well inside the seed-to-seed scatter (+-6 % UCS at
# 2000 spheres, measured with the earlier bonding rule).
TOL = {"youngs_modulus": 0.05, "peak_stress": 0.05, "tensile_strength": 0.05}
CASES = {
    "ucs": ("ucs", {}),
    "ucs_kr3": ("ucs", {"stiffness_ratio": 3.0}),
    "tension": ("direct_tension", {}),
    "tension_strong": ("direct_tension", {"bond_tensile_strength": 40e6, "bond_shear_strength": 40e6}),
    "ucs_phi45": ("ucs", {"friction_angle": 45.0}),
    "ucs_phi45_cdf": ("ucs", {"friction_angle": 45.0, "cohesion_disables_friction": 1.0}),
}


@pytest.fixture(scope="module")
def random_runs(lab, tiny):
    path = prepare(tiny, lab.store.root, lab.engine)
    # 0.4 /s, not the lab's default 0.8 /s: on this 300-sphere specimen with kn/ks = 3, YADE's
    # UCS peak moved +7.9 % from 0.4 to 0.8 /s while the reference DEM's moved -0.5 % (a
    # chaotic change of the failure path, not inertia), so at 0.8 /s the two codes differed by
    # 6.6 % instead of 1.3 %; the plain UCS agreed within 0.1 % at both rates
    # (workflows/refdem_vs_yade_rate.py).
    reqs = {n: lab.request(t, material=m, specimen=tiny, conditions={"strain_rate": 0.4})
            for n, (t, m) in CASES.items()}
    futs = {n: POOL.submit(lab.run, q) for n, q in reqs.items()}
    ref = {n: refdem.run(q.test, path, q.material, q.conditions, q.numerics) for n, q in reqs.items()}
    out = {}
    for n in CASES:
        y = futs[n].result()
        assert y.ok, y.message
        out[n] = {"yade": y.properties, "reference": ref[n]["properties"],
                  "wall": (y.wall_time_s, ref[n]["wall_time_s"]),
                  "detection_factor": reqs[n].numerics["bond_detection_factor"]}
    out["specimen"] = json.loads(path.read_text())
    return out


def test_bonding_is_complete_and_the_ucs_lateral_walls_never_touch(random_runs):
    """Stress-free bonding: every pair within bond_detection_factor (R1 + R2) is a bond after
    bonding, in both engines (counted here by brute force on the specimen file), so none is
    lost at bonding.  UCS: the lateral walls stand off, carry no force, no lateral stress."""
    s = np.asarray(random_runs["specimen"]["spheres"], float)
    d = s[None, :, :3] - s[:, None, :3]
    for name in CASES:
        f = random_runs[name]["detection_factor"]
        within = np.triu((d ** 2).sum(axis=2) <= (f * (s[:, None, 3] + s[None, :, 3])) ** 2, k=1)
        assert f == 1.0
        assert random_runs[name]["yade"]["n_bonds"] == int(within.sum()), name
        assert random_runs[name]["reference"]["n_bonds"] == int(within.sum()), name
    for name in ("ucs", "ucs_kr3"):
        assert random_runs[name]["reference"]["lateral_wall_force_max"] == 0.0
        assert random_runs[name]["yade"]["confining_pressure"] == 0.0
        assert random_runs[name]["reference"]["confining_pressure"] == 0.0


def test_same_bonds_and_elastic_constants_on_a_random_specimen(random_runs):
    for name in ("ucs", "ucs_kr3"):
        y, r = random_runs[name]["yade"], random_runs[name]["reference"]
        assert r["n_bonds"] == y["n_bonds"] and r["n_particles"] == y["n_particles"]
        assert r["timestep"] == pytest.approx(y["timestep"], rel=1e-9)
        assert r["youngs_modulus"] == pytest.approx(y["youngs_modulus"], rel=TOL["youngs_modulus"])
        assert r["poissons_ratio"] == pytest.approx(y["poissons_ratio"], abs=0.02)


def test_same_strengths_on_a_random_specimen(random_runs):
    for name, prop in (("ucs", "peak_stress"), ("ucs_kr3", "peak_stress"), ("ucs_phi45", "peak_stress"),
                       ("ucs_phi45_cdf", "peak_stress"),
                       ("tension", "tensile_strength"), ("tension_strong", "tensile_strength")):
        y, r = random_runs[name]["yade"], random_runs[name]["reference"]
        assert r[prop] == pytest.approx(y[prop], rel=TOL[prop]), name
        broken_y = y["broken_bonds_tensile"] + y["broken_bonds_shear"]
        broken_r = r["broken_bonds_tensile"] + r["broken_bonds_shear"]
        assert broken_r > 0 and broken_y > 0


def test_same_trends_with_bond_strength_stiffness_ratio_and_bond_friction(random_runs):
    def ratio(engine, a, b, prop):
        return random_runs[a][engine][prop] / random_runs[b][engine][prop]
    for engine in ("yade", "reference"):
        assert ratio(engine, "tension_strong", "tension", "tensile_strength") > 1.5
        assert ratio(engine, "ucs_kr3", "ucs", "youngs_modulus") < 0.95
        assert random_runs["ucs_kr3"][engine]["poissons_ratio"] > random_runs["ucs"][engine]["poissons_ratio"] + 0.03
        # a bond in tension keeps its whole shear strength when cohesion disables friction
        # (YADE adds Fn tan(phi) < 0 otherwise): measured +35 % UCS in both engines at 45 deg
        assert ratio(engine, "ucs_phi45_cdf", "ucs_phi45", "peak_stress") > 1.2
    for a, b, prop in (("tension_strong", "tension", "tensile_strength"), ("ucs_kr3", "ucs", "youngs_modulus"),
                       ("ucs_phi45_cdf", "ucs_phi45", "peak_stress")):
        assert ratio("reference", a, b, prop) == pytest.approx(ratio("yade", a, b, prop), rel=0.05)
