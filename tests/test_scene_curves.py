"""The curve analysis shared by the YADE scene and the reference DEM (yadecal/lab/scenes/curves.py),
on curves made here with known answers, and the rules that keep the scene free of its own
defaults.  No engine needed."""
import math
import random
import re
import tomllib
from fnmatch import fnmatch
from pathlib import Path

import pytest

from yadecal.lab import resources
from yadecal.lab.laboratory import TEST_DEFAULTS, scene_conditions
from yadecal.lab.parameters import CONDITIONS
from yadecal.lab.scenes import curves
from yadecal.refdem import model as refdem

SCENES = resources.scene("lab.py").parent


def elastic_curve(E, nu, peak, n=200, soft=0.3):
    """Linear elastic up to `peak`, then linear softening: rows as the scene records them."""
    e_pk = peak / E
    rows = []
    for k in range(n):
        ax = 2 * e_pk * k / (n - 1)
        q = E * ax if ax <= e_pk else peak - soft * E * (ax - e_pk)
        rows.append({"axial_strain": ax, "lateral_strain": -nu * ax, "deviatoric_stress": q,
                     "axial_stress": q, "lateral_stress": 0.0})
    return rows


def test_elastic_window_recovers_the_moduli_of_a_known_curve():
    rows = elastic_curve(E=12e9, nu=0.21, peak=40e6)
    ipk = max(range(len(rows)), key=lambda i: rows[i]["deviatoric_stress"])
    e_tan, e_sec, nu = curves.elastic_properties(rows, ipk)
    assert e_tan == pytest.approx(12e9, rel=1e-9)
    assert e_sec == pytest.approx(12e9, rel=1e-9)
    assert nu == pytest.approx(0.21, rel=1e-9)


def with_bonds_broken(rows, broken_at):
    """The rows with a broken-bond count: ``broken_at(k, row)`` tensile bonds at point k."""
    return [{**r, "broken_bonds_tensile": broken_at(k, r), "broken_bonds_shear": 0} for k, r in enumerate(rows)]


def test_a_brittle_curve_reads_its_peak_and_the_window_of_the_peak():
    """The common case, as the lab has read it all along: few bonds break before the peak, the
    load then falls.  Strength = the peak, E and nu from 40-60 % of it."""
    rows = with_bonds_broken(elastic_curve(E=12e9, nu=0.21, peak=40e6),
                             lambda k, r: 0 if r["deviatoric_stress"] < 0.9 * 40e6 or k < 100 else 5 * (k - 90))
    p = curves.compression_properties(rows, n_bonds=1000)
    ipk = max(range(len(rows)), key=lambda i: rows[i]["deviatoric_stress"])
    assert p["deviatoric_peak"] == rows[ipk]["deviatoric_stress"] and p["strain_at_peak"] == rows[ipk]["axial_strain"]
    assert (p["youngs_modulus"], p["youngs_modulus_secant"], p["poissons_ratio"]) == \
        curves.elastic_properties(rows, ipk)
    assert p["poissons_ratio"] == pytest.approx(0.21, rel=1e-9)


def test_the_strength_is_the_peak_before_the_first_major_failure():
    """A specimen that fails (a 25 % load drop, bonds breaking) and whose fragments then jam and
    carry more: the strength is the first peak, not the later maximum."""
    rows = []
    for k in range(300):
        ax = 1e-5 * k
        q = 20e9 * ax if ax <= 1e-3 else (20e6 - 5e6 * (ax - 1e-3) / 2e-4 if ax <= 1.2e-3 else 15e6 + 30e9 * (ax - 1.2e-3))
        rows.append({"axial_strain": ax, "lateral_strain": -0.2 * ax, "deviatoric_stress": q,
                     "axial_stress": q, "lateral_stress": 0.0,
                     "broken_bonds_tensile": 0 if ax < 0.9e-3 else 100, "broken_bonds_shear": 0})
    assert max(r["deviatoric_stress"] for r in rows) > 60e6
    p = curves.compression_properties(rows, n_bonds=1000)
    assert p["deviatoric_peak"] == pytest.approx(20e6) and p["strain_at_peak"] == pytest.approx(1e-3)
    assert p["youngs_modulus"] == pytest.approx(20e9, rel=1e-9)
    # a 5 % dip is not a failure, nor is a drop while no bond has broken (seating)
    for dip, bonds in ((0.05, 100), (0.25, 0)):
        small = [{**r, "broken_bonds_tensile": bonds} for r in rows]
        for r in small:
            if 1e-3 < r["axial_strain"] <= 1.2e-3:
                r["deviatoric_stress"] = max(r["deviatoric_stress"], (1 - dip) * 20e6)
        assert curves.compression_properties(small, 1000)["deviatoric_peak"] > 60e6


def test_a_fluctuation_early_in_a_curve_is_not_its_failure():
    """Near q = 0 at the start of a triaxial: a drop from a maximum below FAILURE_FLOOR x the
    peak, or with no bond broken since the loading started (those broken while the cell was
    confined do not count), is not a failure."""
    def curve(broken_at):
        rows = [{"axial_strain": 1e-5 * k, "lateral_strain": 0.0, "axial_stress": 0.0, "lateral_stress": 0.0,
                 "deviatoric_stress": (1e5 if k == 1 else 0.0) + 1e10 * 1e-5 * k,
                 "broken_bonds_tensile": broken_at(k), "broken_bonds_shear": 0} for k in range(100)]
        rows[2]["deviatoric_stress"] = 0.0
        return rows
    assert curves.failure_index(curve(lambda k: 50), 1000) == 99              # confined: no new damage
    assert curves.failure_index(curve(lambda k: 0 if k < 2 else 50), 1000) == 99   # 2 % of the peak
    assert curves.first_drop_index(curve(lambda k: 0 if k < 2 else 50), 0.1, 1000, key="deviatoric_stress") == 1


def test_elastic_constants_are_read_on_the_intact_specimen():
    """A specimen that loses bonds long before its peak and dilates as it does (the pair
    interaction range + grain shape on the granite, docs/diagnosis.md): E and nu come from the
    window of the stress it carried before 5 % of its bonds broke, not from 40-60 % of the peak."""
    rows = []
    for k in range(200):
        ax = 1e-5 * k
        damaged = max(0.0, ax - 5e-4)                    # damage from q = 25 MPa on
        rows.append({"axial_strain": ax, "lateral_strain": -0.1 * ax - 3.0 * damaged,
                     "deviatoric_stress": 50e9 * ax - 20e9 * damaged, "axial_stress": 0.0, "lateral_stress": 0.0,
                     "broken_bonds_tensile": int(2000 * damaged / 1e-3), "broken_bonds_shear": 0})
    old_window = curves.elastic_properties(rows, len(rows) - 1)          # no bond count: 40-60 % of the peak
    assert old_window[2] > 0.5
    e_tan, e_sec, nu = curves.elastic_properties(rows, len(rows) - 1, n_bonds=1000)
    assert nu == pytest.approx(0.1, rel=1e-6) and e_tan == pytest.approx(50e9, rel=1e-6)
    # bonds broken before the loading (a triaxial cell's confinement) do not count as damage
    confined = [{**r, "broken_bonds_tensile": r["broken_bonds_tensile"] + 80} for r in rows]
    assert curves.elastic_properties(confined, len(rows) - 1, n_bonds=1000)[2] == pytest.approx(nu)


def test_tension_modulus_of_a_weak_specimen_that_peaks_within_a_few_samples():
    rows = [{"axial_strain": e, "axial_stress": s} for e, s in
            [(1e-4, 2e6), (2e-4, 4e6), (3e-4, 6e6), (4e-4, 8e6), (5e-4, 10e6), (6e-4, 7e6)]]
    assert curves.tension_modulus(rows, 4, 10e6) == pytest.approx(20e9)       # slope of 3 points
    few = [{"axial_strain": 5e-5, "axial_stress": 1.4e4}, {"axial_strain": 1e-4, "axial_stress": 5.7e4},
           {"axial_strain": 1.5e-4, "axial_stress": 6.3e4}]                    # a 300-sphere curve, 40 % unbonded
    assert curves.tension_modulus(few, 2, 6.3e4) == pytest.approx(1.4e4 / 5e-5)   # its one point's secant
    assert math.isnan(curves.tension_modulus(few[1:], 1, 6.3e4))                # no point below 60 %


def test_tangent_and_secant_differ_on_a_seated_curve():
    """A curve that starts soft (platen seating): the secant at half the peak is below the
    tangent of the 40-60 % window, which sees only the stiff part."""
    rows = []
    for k in range(300):
        ax = 1e-5 * k
        q = 2e9 * ax if ax < 5e-4 else 1e6 + 10e9 * (ax - 5e-4)
        rows.append({"axial_strain": ax, "lateral_strain": 0.0, "deviatoric_stress": q})
    e_tan, e_sec, _ = curves.elastic_properties(rows, len(rows) - 1)
    assert e_tan == pytest.approx(10e9, rel=1e-6)
    assert e_sec < 0.8 * e_tan


def test_post_peak_stop_needs_the_fall_and_enough_broken_bonds():
    peak = curves.Peak()
    for k, q in enumerate([1.0, 5.0, 10.0, 9.0]):
        peak.update(q, k)
    assert (peak.value, peak.index) == (10.0, 2)
    assert not peak.should_stop(8.5, 0.8, n_broken=100, n_bonds=1000)    # not fallen enough
    assert peak.should_stop(7.9, 0.8, n_broken=100, n_bonds=1000)
    assert peak.should_stop(7.0, 0.75, n_broken=10, n_bonds=1000)         # 10 >= max(5, 1 % of 1000)
    assert not peak.should_stop(7.0, 0.75, n_broken=9, n_bonds=1000)      # 1 % of 1000 = 10
    assert not peak.should_stop(7.0, 0.75, n_broken=4, n_bonds=100)       # at least 5
    assert peak.should_stop(7.0, 0.75, n_broken=5, n_bonds=100)
    tension = curves.Peak(floor=0.0)
    tension.update(-1.0, 0)                                           # never pulled: strength 0
    assert tension.value == 0.0 and not tension.should_stop(-2.0, 0.5, 1000, 10)


def test_the_scene_and_the_reference_dem_share_one_rule():
    """refdem imports the scene's own module: one copy of each rule."""
    assert refdem.Peak is curves.Peak and refdem.compression_properties is curves.compression_properties
    assert refdem.StrainGauge is curves.StrainGauge and refdem.cross_section_area is curves.cross_section_area
    scene_text = "\n".join(p.read_text() for p in SCENES.glob("*.py") if p.name != "curves.py")
    assert "from curves import" in scene_text
    for rule in ("def slope", "def elastic_properties", "def cross_section_area", "max(5", "max(10",
                 "ELASTIC_WINDOW", "FAILURE_DROP", "ELASTIC_DAMAGE_LIMIT"):
        assert rule not in scene_text and rule not in Path(refdem.__file__).read_text()


def test_strain_gauge_measures_a_homogeneous_strain_of_the_middle_half():
    rnd = random.Random(3)
    pts = [(rnd.uniform(0, 0.05), rnd.uniform(0, 0.1), rnd.uniform(0, 0.05)) for _ in range(400)]
    g = curves.StrainGauge(pts, [0, 0, 0], [0.05, 0.1, 0.05])
    assert all(0.025 < pts[n][1] < 0.075 for n in g.select) and 150 < len(g.select) < 250
    eps = {0: -3e-4, 2: 1.5e-3}                  # lateral extension and a compression
    for k, e in eps.items():
        c = g.mean[k]
        coords = [c + (pts[n][k] - c) * (1 - e) + 1e-6 for n in g.select]    # plus a rigid shift
        assert g.strain(k, coords) == pytest.approx(e, rel=1e-9)


def test_cross_section_and_uniaxial_strain_moduli():
    box = {"box_min": [0, 0, 0], "box_max": [0.04, 0.1, 0.03]}
    assert curves.cross_section_area(box) == pytest.approx(0.04 * 0.03)
    assert curves.cross_section_area(dict(box, shape="cylinder")) == pytest.approx(math.pi * 0.02 ** 2)
    lam, g = 4e9, 6e9
    rows = [{"axial_strain": 1e-5 * k, "axial_stress": (lam + 2 * g) * 1e-5 * k + 1e5,
             "lateral_stress": lam * 1e-5 * k + 1e5} for k in range(50)]
    m = curves.uniaxial_strain_moduli(rows)
    assert m["shear_modulus"] == pytest.approx(g) and m["lame_lambda"] == pytest.approx(lam)
    assert m["youngs_modulus"] == pytest.approx(g * (3 * lam + 2 * g) / (lam + g))
    assert m["poissons_ratio"] == pytest.approx(lam / (2 * (lam + g)))


def test_the_scene_has_no_defaults_of_its_own():
    """Every value comes from the run file: no .get(name, default) on the run's sections, and
    the laboratory writes every condition (parameter defaults under the request's)."""
    for path in SCENES.glob("*.py"):
        text = path.read_text()
        assert not re.search(r"\b(cond|num|mat|COND|NUM|MAT|conditions|numerics|material)\.get\(", text), path.name
    full = scene_conditions({"strain_rate": 0.2})
    assert set(full) == set(CONDITIONS) and full["strain_rate"] == 0.2
    assert TEST_DEFAULTS["uniaxial_strain"]["max_strain"] == 0.001
    from yadecal.lab.scenes.run_file import MissingValue, Section
    with pytest.raises(MissingValue, match="conditions.strain_rate"):
        Section("conditions", {})["strain_rate"]


def test_every_scene_module_is_package_data():
    cfg = tomllib.loads((Path(__file__).parent.parent / "pyproject.toml").read_text())
    globs = cfg["tool"]["setuptools"]["package-data"]["yadecal.lab"]
    for path in SCENES.glob("*.py"):
        assert any(fnmatch(f"scenes/{path.name}", g) for g in globs), path.name
