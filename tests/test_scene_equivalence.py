"""The split scene with its loop inside YADE gives what the previous scene gave: the same run
file (same packing, same seed) through the previous scenes/lab.py (``git show 4885bdd``, run
by the yade launcher as it was) and through the current one.  Measured run-to-run tolerance
with one thread and the same packing: none (bit-identical), so properties, curves and crack
records must be identical, not merely close.  Real YADE, 300 spheres.

One exception, by design: the CohFrictMat crack bookkeeping (scenes/cracks.py) now samples
the load of a bond only near its limits, so the *mode* of a bond that broke while far from
both limits at its last sample may differ.  The number of broken bonds at every sample (which
the post-peak stop reads), the properties, the steps, every other curve column and each
crack's iteration and position stay identical; the modes may differ for at most
MODE_TOLERANCE of the cracks (measured with the previous and the current bookkeeping watching
one run, workflows/crack_bookkeeping.py: 0 of 80 cracks in a UCS test of 1000 spheres, 0 of
362 in a triaxial test at 5 MPa, 13 of 510 (2.5 %) in a UCS test of 4000 spheres)."""
import csv
import io
import json
from pathlib import Path

import pytest

from yadecal.lab.engines.yade import YadeEngine
from yadecal.lab.laboratory import LAB_SCENE, scene_conditions
from yadecal.lab.specimen import prepare

PREVIOUS = "4885bdd"
MODE_TOLERANCE = 0.05           # fraction of the cracks whose mode may differ (CohFrictMat; at least 2)
MODES = ("broken_bonds_tensile", "broken_bonds_shear")
REPO = Path(__file__).resolve().parent.parent
CASES = {   # name: (test, model, conditions): every loop of the scene at least once
    "ucs": ("ucs", "cohfrict", {}),
    "triaxial": ("triaxial_compression", "cohfrict", {"confining_pressure": 5e6}),
    "tension": ("direct_tension", "cohfrict", {}),         # breaks mostly in tension
    "tension_jcfpm": ("direct_tension", "jcfpm", {}),
    "shear_jcfpm": ("direct_shear", "jcfpm", {"joint_dip": 0.0, "confining_pressure": 5e5,
                                             "shear_velocity": 0.05, "max_shear_displacement": 0.0003}),
}


@pytest.fixture(scope="module")
def previous_scene(tmp_path_factory):
    """The scene of 4885bdd, frozen as test data (tests/data/previous_scene_4885bdd.py, the
    output of ``git show 4885bdd:yadecal/lab/scenes/lab.py``) so that a shallow clone runs
    this test too."""
    path = tmp_path_factory.mktemp("previous") / "lab.py"
    path.write_text((REPO / "tests" / "data" / f"previous_scene_{PREVIOUS}.py").read_text())
    return path


def run_both(lab, tiny, tmp_path, previous_scene, test, model, conditions):
    req = lab.request(test, model=model, conditions=conditions, specimen=tiny)
    spec = prepare(req.specimen, lab.store.root, lab.engine)
    out = {}
    for name, engine, scene in (("previous", YadeEngine(launcher=True), previous_scene),
                                ("current", YadeEngine(), LAB_SCENE)):
        work = tmp_path / name
        work.mkdir()
        (work / "run.json").write_text(json.dumps({
            "model": req.model, "material": req.material, "test": req.test,
            "conditions": scene_conditions(req.conditions), "specimen": str(spec),
            "numerics": dict(req.numerics, seed=req.seed), "joint": req.joint, "out_dir": str(work)}))
        engine.run_script(scene, work / "run.json", work, timeout=900)
        res = json.loads((work / "result.json").read_text())
        assert res["status"] == "ok", f"{name}: {res['message']}"
        out[name] = (res, (work / "curve.csv").read_text(), (work / "cracks.csv").read_text())
    return out


@pytest.mark.parametrize("case", list(CASES))
def test_the_current_scene_gives_the_previous_results(lab, tiny, tmp_path, previous_scene, case):
    test, model, cond = CASES[case]
    runs = run_both(lab, tiny, tmp_path, previous_scene, test, model, cond)
    (old, old_curve, old_cracks), (new, new_curve, new_cracks) = runs["previous"], runs["current"]
    assert (new["steps"], new["n_bonds"], new["n_particles"]) == (old["steps"], old["n_bonds"], old["n_particles"])
    assert len(new_curve.splitlines()) > 10
    if model == "jcfpm":               # cracks counted by the law in C++: all identical
        assert new["properties"] == old["properties"]
        assert new_curve == old_curve and new_cracks == old_cracks
    else:
        assert_same_but_modes(old, new, old_curve, new_curve, old_cracks, new_cracks)
    # and the loop ran inside YADE: one phase per loop, its Python a fraction of its time
    loading = [p for p in new["loop_phases"] if p["name"] == "loading"]
    assert len(loading) == 1 and loading[0]["python_s"] < 0.5 * loading[0]["wall_s"]


def rows(text):
    return list(csv.DictReader(io.StringIO(text)))


def assert_same_but_modes(old, new, old_curve, new_curve, old_cracks, new_cracks):
    """Identical runs, cracks found at the same iterations and places, modes within tolerance."""
    props = {k: v for k, v in new["properties"].items() if k not in MODES}
    assert props == {k: v for k, v in old["properties"].items() if k not in MODES}
    n_broken = sum(new["properties"][m] for m in MODES)
    assert n_broken == sum(old["properties"][m] for m in MODES)
    for a, b in zip(rows(old_curve), rows(new_curve), strict=True):
        assert {k: v for k, v in a.items() if k not in MODES} == {k: v for k, v in b.items() if k not in MODES}
        assert sum(int(float(a[m])) for m in MODES) == sum(int(float(b[m])) for m in MODES)
    old_c, new_c = rows(old_cracks), rows(new_cracks)
    assert len(old_c) == len(new_c) == n_broken
    where = [k for k in old_c[0] if k != "mode"]
    assert [[c[k] for k in where] for c in old_c] == [[c[k] for k in where] for c in new_c]
    differ = sum(a["mode"] != b["mode"] for a, b in zip(old_c, new_c))
    assert differ <= max(2, MODE_TOLERANCE * n_broken), f"{differ} of {n_broken} cracks changed mode"
