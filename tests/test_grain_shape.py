"""grain_shape: grains as rigid YADE clumps of two overlapping spheres, packed as clumps,
cut whole, bonded only between grains, and loaded (real YADE, a few hundred spheres)."""
import json

import numpy as np
import pytest

from yadecal.calibration.project import Project
from yadecal.diagnosis.effects import get
from yadecal.lab import specimen as specimens
from yadecal.lab.parameters import ParameterError
from yadecal.lab.specimen import Specimen, cut

CLUMPED = Specimen(n_particles=240, clump_aspect=1.6)
MATERIAL = {"bond_tensile_strength": 20e6, "bond_shear_strength": 200e6, "contact_modulus": 50e9,
            "friction_angle": 30.0}


def test_plain_spheres_keep_their_packing_keys_and_bad_clumps_are_refused():
    assert not Specimen().clumped and Specimen(clump_aspect=1.5).clumped
    assert "clump" not in json.dumps(Specimen().key())          # a key, but the fields are left out
    assert Specimen().key() != Specimen(clump_aspect=1.5).key()
    with pytest.raises(ParameterError, match="clump_aspect"):
        Specimen(clump_aspect=2.5)           # two spheres 2.5 diameters long would not overlap


def test_a_grain_is_cut_whole_by_its_centroid():
    # two grains straddling a cylinder's edge (diameter 1, axis y through x = z = 0.5): the first
    # has its centroid inside, the second outside; a lone sphere inside
    packing = {"box_min": [0, 0, 0], "box_max": [1, 1, 1], "porosity": 0.4,
               "compaction_friction_deg": 0.0, "compaction_converged": True,
               "spheres": [[0.55, 0.5, 0.5, 0.05], [0.98, 0.5, 0.5, 0.05],      # grain 0: centroid 0.765
                           [0.96, 0.2, 0.5, 0.05], [1.08, 0.2, 0.5, 0.05],      # grain 1: centroid 1.02
                           [0.5, 0.8, 0.5, 0.05]],
               "clumps": [0, 0, 1, 1, -1], "grain_volumes": [1e-3, 1e-3]}
    out = cut(packing, Specimen(shape="cylinder", width=1.0, height=1.0, n_particles=20))
    assert out["n_particles"] == 3 and out["clumps"] == [0, 0, -1]
    assert np.allclose([s[0] for s in out["spheres"]], [0.55, 0.98, 0.5])


def test_grain_shape_is_a_packing_factor_of_the_catalogue():
    e = get("grain_shape")
    assert e.off == {"clump_aspect": 1.0} and "low_ucs_over_t" in e.cures
    p = e.apply(Project(free={"bond_tensile_strength": (10e6, 40e6)}))
    point = {"bond_tensile_strength": 20e6, "clump_aspect": 1.5}
    assert "clump_aspect" not in p.material(point)
    assert p.specimen_for(point, seed=3).clumped and p.specimen_for(point, seed=3).clump_aspect == 1.5


def test_a_clump_specimen_builds_bonds_between_grains_and_loads(lab):
    path = specimens.prepare(CLUMPED, lab.store.root, lab.engine)
    data = json.loads(path.read_text())
    grains = np.asarray(data["clumps"])
    sizes = np.bincount(grains[grains >= 0])
    assert 200 <= data["n_particles"] <= 300 and set(sizes.tolist()) == {2}, "every grain two spheres"
    assert 0.3 < data["porosity"] < 0.5, data["porosity"]
    s = np.asarray(data["spheres"])
    pair = s[grains == 0]
    gap = np.linalg.norm(pair[0, :3] - pair[1, :3])
    assert gap == pytest.approx(2 * 0.6 * pair[0, 3], rel=1e-3), "aspect 1.6: centres 1.2 R apart"
    plain = lab.run(lab.request("ucs", material=MATERIAL, specimen=Specimen(n_particles=240)))
    ucs = lab.run(lab.request("ucs", material=MATERIAL, specimen=CLUMPED))
    tension = lab.run(lab.request("direct_tension", material=MATERIAL, specimen=CLUMPED))
    assert plain.ok and ucs.ok and tension.ok, (ucs.message, tension.message)
    assert ucs.properties["n_particles"] == data["n_particles"] and ucs.properties["n_bonds"] > data["n_particles"]
    assert ucs.properties["peak_stress"] > 0 and 0 < ucs.properties["poissons_ratio"] < 0.5
    assert tension.properties["tensile_strength"] > 0
    # the grains interlock (Cho et al. 2007): stronger in compression than plain spheres with
    # the same bonds (measured at 240 spheres: 14.9 against 39.4 MPa)
    assert ucs.properties["peak_stress"] > 1.5 * plain.properties["peak_stress"]


def test_clumps_with_the_jcfpm_model_are_refused_before_any_run(tmp_path):
    from yadecal.lab.laboratory import Laboratory
    lab = Laboratory(tmp_path / "store")
    with pytest.raises(ParameterError, match="grain shape .* needs the cohfrict model"):
        lab.request("ucs", model="jcfpm", specimen=Specimen(n_particles=200, clump_aspect=1.6))
    assert lab.request("ucs", specimen=Specimen(n_particles=200, clump_aspect=1.6)).model == "cohfrict"


def test_a_clump_packing_depends_only_on_its_seed(lab, tmp_path):
    """The grains' orientations come from the packing's seed, not from YADE's unseeded random
    generator: the same specimen made twice, in two stores and after other work in the same
    engine process, is the same packing (before, seeds 1-3 gave UCS 463/475/462 MPa in one
    store and 337/530/438 MPa in another)."""
    spec = Specimen(n_particles=120, clump_aspect=1.6, seed=5)
    first = json.loads(specimens.prepare(spec, tmp_path / "a", lab.engine).read_text())
    specimens.prepare(Specimen(n_particles=120, clump_aspect=1.3, seed=6), tmp_path / "c", lab.engine)
    again = json.loads(specimens.prepare(spec, tmp_path / "b", lab.engine).read_text())
    assert first["spheres"] == again["spheres"] and first["clumps"] == again["clumps"]
