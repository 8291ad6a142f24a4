"""Joint-set statistics -> disc parameters -> DFN (pure, no engine)."""
import json
import math
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from yadecal.rockmass import dfn
from yadecal.cli.main import main

CSV = Path(__file__).resolve().parent.parent.parent / "shared" / "reference" / "joint_sets_shuichang.csv"


@pytest.fixture(scope="module")
def sets():
    return dfn.read_sets(CSV)


def test_table3_radii_reproduce_with_the_full_trace_length(sets):
    """r = 2 l / pi with l = 2 x the half trace length reproduces every printed radius
    (B: 2.776 printed 2.77, rounded down); with the half trace they would be half as large."""
    rows = {r["set"]: r for r in dfn.table3_reproduction(sets)}
    for name, row in rows.items():
        assert row["mean_radius_m"] == pytest.approx(row["paper"]["mean_radius_m"], abs=0.006)
        half = 2 * next(s for s in sets if s.name == name).half_trace_mean / math.pi
        assert half == pytest.approx(row["paper"]["mean_radius_m"] / 2, abs=0.006)


def test_table3_densities_reproduce_only_where_the_paper_is_consistent(sets):
    rows = {r["set"]: r for r in dfn.table3_reproduction(sets)}
    # linear density 1/spacing: only C matches its printed value (3.226 vs 3.22)
    assert rows["C"]["linear_density_per_m"] == pytest.approx(3.22, abs=0.01)
    for name in "ABD":
        assert abs(rows[name]["rel_error"]["linear_density_per_m"]) > 0.009
    # Eq. 7 on the paper's own printed r and lambda_d: A reproduces, B, C, D do not (>3 %)
    assert rows["A"]["volume_density_from_paper_r_and_lambda_d"] == pytest.approx(0.1325, rel=0.002)
    for name in "BCD":
        got = rows[name]["volume_density_from_paper_r_and_lambda_d"]
        assert abs(got / rows[name]["paper"]["volume_density_per_m3"] - 1) > 0.03
    # and ours (from Table 2) for A within 1 %
    assert rows["A"]["volume_density_per_m3"] == pytest.approx(0.1325, rel=0.01)


def test_eq7_is_p32_equals_linear_density(sets):
    for s in sets:
        p = s.disc_parameters()
        assert p["p32_per_m"] == pytest.approx(s.linear_density, rel=1e-9)


def test_dfn_counts_follow_lambda_v_times_volume(sets):
    """Over seeds, the disc count per set is Poisson with mean lambda_V x V."""
    box = 6.0
    counts = {s.name: [] for s in sets}
    for seed in range(60):
        net = dfn.generate(sets, box, seed=seed)
        for s in sets:
            counts[s.name].append(net.count(s.name))
    for s in sets:
        mean = s.volume_density * box ** 3
        c = np.array(counts[s.name])
        assert abs(c.mean() - mean) < 4 * math.sqrt(mean / len(c)), s.name
        assert c.var() == pytest.approx(mean, rel=0.5)          # Poisson: var = mean
    assert dfn.generate(sets, box, seed=3).as_dict() == dfn.generate(sets, box, seed=3).as_dict()
    assert dfn.generate(sets, box, seed=3).as_dict() != dfn.generate(sets, box, seed=4).as_dict()


def test_scanline_frequency_matches_linear_density(sets):
    """Parallel discs of set A (no scatter): a scanline along the normal crosses lambda_d per m
    once discs centred outside the box are generated too (margin)."""
    a = sets[0]
    flat = dfn.JointSet(**{**a.__dict__, "dip_std": 1e-6, "dip_direction_std": 1e-6,
                           "dip_law": "normal", "dip_direction_law": "normal"})
    freqs = []
    for seed in range(8):
        net = dfn.generate([flat], 10.0, seed=seed, margin=12.0)
        for p in ([5, 5, 5], [3, 4, 6], [7, 6, 4]):
            freqs.append(dfn.scanline_frequency(net, flat.mean_normal(), point=p))
    assert np.mean(freqs) == pytest.approx(a.linear_density, rel=0.12)


def test_orientation_laws(sets):
    rng = np.random.default_rng(0)
    a = sets[0]          # dip direction uniform 57 +- 8.39, dip normal 44 +- 16.25
    dip, ddir = dfn.sample_orientations(rng, a, 20000)
    ok = np.abs(ddir - 57) < 30      # drop the few reflected (dip < 0 or > 90: ddir + 180)
    assert ok.mean() > 0.99
    assert ddir[ok].mean() == pytest.approx(57, abs=0.5)
    assert ddir[ok].std() == pytest.approx(8.39, rel=0.05)
    assert ddir[ok].max() - ddir[ok].min() == pytest.approx(2 * math.sqrt(3) * 8.39, rel=0.02)  # uniform
    assert np.median(dip) == pytest.approx(44, abs=0.8)
    assert (0 <= dip).all() and (dip <= 90).all()
    # Fisher: kappa = 1 / sigma^2 gives a per-axis angular std of about sigma
    fis = dfn.JointSet(**{**a.__dict__, "dip_law": "fisher", "dip_std": 10.0})
    n = dfn.sample_fisher(rng, fis.mean_normal(), fis.kappa, 20000)
    ang = np.degrees(np.arccos(np.clip(n @ fis.mean_normal(), -1, 1)))
    assert np.sqrt(np.mean(ang ** 2) / 2) == pytest.approx(10.0, rel=0.05)
    assert np.allclose(np.linalg.norm(n, axis=1), 1)
    # a plane's normal round-trips through dip / dip direction
    d, dd = dfn.normal_to_dip(dfn.plane_normal(44.0, 57.0))
    assert d[0] == pytest.approx(44) and dd[0] == pytest.approx(57)


def test_length_laws():
    rng = np.random.default_rng(1)
    for law in ("negative_exponential", "normal", "lognormal"):
        x = dfn.sample_length(rng, law, 2.0, 0.8, 50000)
        assert (x > 0).all()
        assert x.mean() == pytest.approx(2.0, rel=0.03 if law != "normal" else 0.02), law
        if law != "negative_exponential":
            assert x.std() == pytest.approx(0.8, rel=0.05), law
    with pytest.raises(dfn.DFNError):
        dfn.sample_length(rng, "weibull", 1, 1, 3)


def test_section_traces_lie_in_the_window_and_scene_mapping(sets):
    net = dfn.generate(sets, 10.0, seed=2)
    tr = dfn.section_traces(net, axis=1)
    assert len(tr) > 20
    for t in tr:
        assert all(-1e-9 <= v <= 10 + 1e-9 for v in t["p0"] + t["p1"])
        assert t["length"] <= t["unclipped_length"] + 1e-9
    # geographic (E, N, U) -> scene (N, U, E): a horizontal plane has the scene normal +y
    assert dfn.to_scene(dfn.plane_normal(0.0, 0.0)) == pytest.approx([0, 1, 0])
    # the scene's joint_dip convention: normal (sin d cos a, cos d, sin d sin a)
    d, a = math.radians(30), math.radians(70)
    assert dfn.to_scene(dfn.plane_normal(30.0, 70.0)) == pytest.approx(
        [math.sin(d) * math.cos(a), math.cos(d), math.sin(d) * math.sin(a)])


def test_cli_json_shape(tmp_path):
    out = tmp_path / "dfn.json"
    res = CliRunner().invoke(main, ["dfn", str(CSV), "--box", "8", "--seed", "5", "--json", str(out),
                                    "--plots", str(tmp_path / "plots")])
    assert res.exit_code == 0, res.output
    assert "A" in res.output and "2.139" in res.output
    data = json.loads(out.read_text())
    assert [s["set"] for s in data["sets"]] == ["A", "B", "C", "D"]
    for s in data["sets"]:
        assert set(s) >= {"set", "mean_radius_m", "linear_density_per_m", "volume_density_per_m3", "discs_generated"}
        assert isinstance(s["discs_generated"], int)
    assert sum(s["discs_generated"] for s in data["sets"]) == len(data["dfn"]["discs"])
    for name in ("stereonet_poles.png", "rose_dip_direction.png", "trace_map.png"):
        assert (tmp_path / "plots" / name).stat().st_size > 1000
    bad = CliRunner().invoke(main, ["dfn", str(tmp_path / "missing.csv")])
    assert bad.exit_code != 0
