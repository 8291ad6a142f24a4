"""Specimens with openings and crack records: pure geometry and grouping, then real YADE on
a few hundred spheres (an opening lowers the peak; cracks.csv is written for both models)."""
import math

import numpy as np
import pandas as pd
import pytest

from yadecal.rockmass.cracks import (Frame, appearance_order, classify, counts_over_strain,
                            follows_sequence, group_table, load_cracks)
from yadecal.lab.parameters import ParameterError
from yadecal.lab.specimen import Specimen, cut, equal_area_openings, load, prepare

PLATE = Specimen(width=0.1, height=0.15, thickness=0.0125, n_particles=600)


# -- geometry ----------------------------------------------------------------------------
def test_equal_area_openings_match_the_paper():
    area = math.pi * 0.010 ** 2
    sizes = equal_area_openings(area)
    assert sizes["circle"][0] == pytest.approx(0.010)
    assert sizes["square"][0] == pytest.approx(0.01772, abs=1e-5)          # paper: 17.72 mm
    w, h = sizes["d_shape"]
    assert (w, h) == (pytest.approx(0.02211, abs=2e-5), pytest.approx(0.01659, abs=2e-5))
    for kind, (a, hh) in sizes.items():
        assert PLATE.with_opening(kind, a, hh).opening_area() == pytest.approx(area, rel=1e-9)


def _grid_packing(spec, step=0.002):
    xs = np.arange(step / 2, spec.width, step)
    ys = np.arange(step / 2, spec.height, step)
    zs = np.arange(step / 2, spec.depth, step)
    g = np.array([(x, y, z, 0.4 * step) for x in xs for y in ys for z in zs])
    return {"spheres": g.tolist(), "box_min": [0, 0, 0], "box_max": list(spec.box()),
            "porosity": 0.5, "compaction_friction_deg": 0.0, "compaction_converged": True}


@pytest.mark.parametrize("kind", ["circle", "square", "d_shape"])
def test_opening_removes_the_spheres_whose_centre_is_inside(kind):
    size = equal_area_openings(math.pi * 0.015 ** 2)[kind]
    spec = PLATE.with_opening(kind, *size)
    packing = _grid_packing(spec)
    data = cut(packing, spec)
    s = np.asarray(packing["spheres"])
    kept = np.asarray(data["spheres"])
    inside = spec.inside_opening(s[:, 0] - 0.05, s[:, 1] - 0.075)
    assert data["n_particles"] == len(s) - inside.sum() == len(kept)
    assert not spec.inside_opening(kept[:, 0] - 0.05, kept[:, 1] - 0.075).any()
    # removed spheres x their cell volume ~ the nominal opening area x depth
    removed_area = inside.sum() * 0.002 ** 3 / spec.depth
    assert removed_area == pytest.approx(spec.opening_area(), rel=0.05)
    assert data["opening"]["type"] == kind and data["opening"]["removed"] == inside.sum()
    assert data["opening"]["centre"] == pytest.approx([0.05, 0.075])
    intact = cut(packing, spec.intact())
    assert intact["n_particles"] == len(s) and intact["opening"] is None


def test_d_shape_has_a_flat_floor_and_an_arched_roof():
    w, h = 0.02, 0.015
    d = PLATE.with_opening("d_shape", w, h)
    assert d.inside_opening(0.0099, -0.0074)            # bottom corner: square floor
    assert not d.inside_opening(0.0099, 0.0074)         # top corner: cut off by the arch
    assert d.inside_opening(0.0, 0.0074)                # just under the crown
    assert not d.inside_opening(0.0, 0.0076)
    assert d.opening_half_extents() == (pytest.approx(0.01), pytest.approx(0.0075))


def test_specimen_keys_and_validation():
    assert Specimen().key() == Specimen(opening=None, thickness=None).key()
    keys = {PLATE.key(), PLATE.with_opening("circle", 0.01).key(),
            PLATE.with_opening("circle", 0.011).key(), PLATE.with_opening("square", 0.01).key()}
    assert len(keys) == 4
    assert PLATE.box() == (0.1, 0.15, 0.0125) and PLATE.with_opening("circle", 0.01).intact() == PLATE
    with pytest.raises(ParameterError, match="prism"):
        Specimen(shape="cylinder", opening="circle", opening_size=0.005)
    with pytest.raises(ParameterError, match="fit"):
        PLATE.with_opening("circle", 0.06)
    with pytest.raises(ParameterError, match="unknown"):
        PLATE.with_opening("oval", 0.01)
    with pytest.raises(ParameterError, match="half its width"):
        PLATE.with_opening("d_shape", 0.02, 0.008)


# -- crack grouping on a synthetic crack set ---------------------------------------------------
FRAME = Frame(cx=0.05, cy=0.075, hx=0.01, hy=0.01, half_width=0.05, half_height=0.075, opening="circle")


def _synthetic():
    """Roof/floor cracks first, then sidewalls, corners, diagonal band; one early outlier
    at a sidewall that must not decide the order."""
    rows = []
    def add(x, y, e, mode="tensile"):
        rows.append({"iteration": int(1e6 * e), "x": x, "y": y, "z": 0.006, "mode": mode, "axial_strain": e})
    add(0.05 + 0.014, 0.075, 0.0005)                                  # outlier: sidewall, early
    for k in range(4):
        add(0.05 + 0.001 * k, 0.075 + 0.013, 0.002 + 1e-5 * k)       # roof
        add(0.05 - 0.001 * k, 0.075 - 0.015, 0.0021 + 1e-5 * k)      # floor
    for k in range(4):
        add(0.05 - 0.013, 0.075 + 0.002 * k, 0.003 + 1e-5 * k)       # left sidewall
    for k in range(4):
        add(0.05 + 0.011, 0.075 + 0.011 + 0.001 * k, 0.0035 + 1e-5 * k)   # upper-right corner
    for k in range(5):                                                # on the diagonal, far
        t = 0.45 + 0.05 * k
        add(0.05 + t * 0.05, 0.075 + t * 0.075, 0.004 + 1e-5 * k, "shear")
    add(0.05, 0.148, 0.0045)                                          # at the top platen
    return pd.DataFrame(rows)


def test_cracks_are_grouped_by_location_and_ordered_by_appearance(tmp_path):
    cr = _synthetic()
    path = tmp_path / "cracks.csv"
    cr.to_csv(path, index=False)
    cr = load_cracks(path)
    groups = classify(cr, FRAME)
    assert list(groups[:3]) == ["sidewalls", "roof_floor", "roof_floor"]
    assert (groups == "corners").sum() == 4 and (groups == "diagonal_band").sum() == 5
    assert groups[-1] == "other"
    table = group_table(cr, groups)
    order = appearance_order(table)
    assert order == ["roof_floor", "sidewalls", "corners", "diagonal_band"]
    assert follows_sequence(order)
    assert not follows_sequence(["sidewalls", "roof_floor"])
    row = table.set_index("group").loc["diagonal_band"]
    assert row["shear"] == 5 and row["tensile"] == 0
    side = table.set_index("group").loc["sidewalls"]
    assert side["first_strain"] == pytest.approx(0.0005) and side["onset_strain"] == pytest.approx(0.00301)
    c = counts_over_strain(cr, [0.001, 0.0035, 1.0])
    assert list(c["tensile"]) == [1, 14, 18] and list(c["shear"]) == [0, 0, 5]


def test_crack_map_and_counts_plot_are_written(tmp_path):
    from yadecal.rockmass.crack_plots import counts_plot, crack_map
    cr = _synthetic()
    curve = pd.DataFrame({"axial_strain": [0, 0.002, 0.005], "axial_stress": [0, 5e7, 3e7]})
    for kind, (hx, hy) in {"circle": (0.01, 0.01), "square": (0.009, 0.009), "d_shape": (0.011, 0.0083)}.items():
        f = Frame(0.05, 0.075, hx, hy, 0.05, 0.075, kind)
        p = crack_map(cr, f, [0.002, 0.005], tmp_path / f"{kind}.png")
        assert p.stat().st_size > 5000
    assert counts_plot({"circle": (cr, curve)}, tmp_path / "counts.png").stat().st_size > 5000


# -- real YADE, a few hundred spheres -------------------------------------------------------------
def _check_cracks_csv(res, spec_data):
    cr = load_cracks(res.curve.replace("curve.csv", "cracks.csv"))
    p = res.properties
    assert len(cr) == p["broken_bonds_tensile"] + p["broken_bonds_shear"] > 0
    assert (cr["mode"] == "tensile").sum() == p["broken_bonds_tensile"]
    lo, hi = np.asarray(spec_data["box_min"]), np.asarray(spec_data["box_max"])
    pad = 2 * spec_data["mean_radius"]
    for k, c in enumerate("xyz"):
        assert cr[c].between(lo[k] - pad, hi[k] + pad).all()
    curve = pd.read_csv(res.curve)
    e = cr["axial_strain"].to_numpy()
    assert np.all(np.diff(e) >= -1e-12)                       # strain grows with iteration
    assert e.min() >= curve["axial_strain"].min() - 1e-12 and e.max() <= curve["axial_strain"].max() + 1e-12
    return cr


def test_an_opening_lowers_the_peak_and_cracks_are_recorded(lab, tiny):
    holed = tiny.with_opening("circle", 0.3 * tiny.width)
    reqs = [lab.request("ucs", specimen=tiny), lab.request("ucs", specimen=holed),
            lab.request("ucs", model="jcfpm", specimen=holed)]
    res = lab.run_many(reqs, workers=1, progress=False)   # one engine at a time (shared machine)
    for r in res:
        assert r.ok, r.message
    intact, hole, hole_jc = res
    data = load(prepare(holed, lab.store.root, lab.engine))
    base = load(prepare(tiny, lab.store.root, lab.engine))
    assert 0 < base["n_particles"] - data["n_particles"] == data["opening"]["removed"]
    assert hole.properties["peak_stress"] < 0.85 * intact.properties["peak_stress"]
    for r in (hole, hole_jc):
        cr = _check_cracks_csv(r, data)
        assert not holed.inside_opening(cr["x"] - 0.025, cr["y"] - 0.05).all()


def test_combine_puts_seeds_side_by_side(tmp_path):
    """``workflows/openings.py --combine`` (yadecal.rockmass.openings.combine): per-seed rows,
    mean and range of each reduction and the strength order per seed, from the files of
    earlier runs (no engine)."""
    import json
    from yadecal.rockmass import openings as wf
    dirs = []
    for seed, peaks in ((1, (100.0, 80.0, 70.0, 90.0)), (2, (110.0, 77.0, 88.0, 99.0))):
        d = tmp_path / f"s{seed}"
        d.mkdir()
        rows = [{"specimen": n, "peak_stress_MPa": pk, "youngs_modulus_GPa": 5.0, "strain_at_peak": 0.01,
                 "cracks_tensile": 1, "cracks_shear": 2} for n, pk in zip(wf.NAMES, peaks)]
        details = {"seed": seed, "specimens": {n: {"cracks_before_peak": {"tensile": 0, "shear": 0},
                                                   "order": ["sidewalls"]} for n in wf.NAMES}}
        (d / "openings.json").write_text(json.dumps(rows))
        (d / "details.json").write_text(json.dumps(details))
        dirs.append(d)
    text = wf.combine(dirs)
    assert "circle    reduction: mean  25.0 %, range  20.0- 30.0 %" in text     # 20 % and 30 %
    assert "square    reduction: mean  25.0 %, range  20.0- 30.0 %" in text     # 30 % and 20 %
    assert "seed 1: d_shape > circle > square; seed 2: d_shape > square > circle" in text
    assert "range 100.00-110.00 (9.5 % of the mean)" in text
