"""``workflows/reading_change.py``: stored compression curves read again by the lab's current
rule (``curves.compression_properties``), no DEM run."""
import csv
import json
from pathlib import Path

import pytest

from _workflows import load_workflow
from yadecal.lab.scenes import curves


def rehardening_curve():
    """Fails at 20 MPa (a 25 % drop, bonds breaking), then its fragments jam and carry 60+ MPa."""
    rows = []
    for k in range(300):
        ax = 1e-5 * k
        q = 20e9 * ax if ax <= 1e-3 else (20e6 - 5e6 * (ax - 1e-3) / 2e-4 if ax <= 1.2e-3
                                          else 15e6 + 30e9 * (ax - 1.2e-3))
        rows.append({"axial_strain": ax, "lateral_strain": -0.2 * ax, "deviatoric_stress": q,
                     "axial_stress": q, "lateral_stress": 0.0,
                     "broken_bonds_tensile": 0 if ax < 0.9e-3 else 100, "broken_bonds_shear": 0})
    return rows


def store_run(store: Path, key: str, test: str, properties: dict, rows: list, n_bonds=1000, status="ok"):
    run = store / "runs" / key[:2] / key
    run.mkdir(parents=True)
    (run / "result.json").write_text(json.dumps({"test": test, "status": status, "n_bonds": n_bonds,
                                                 "properties": properties}))
    with (run / "curve.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


def test_a_curve_read_at_its_final_maximum_changes_and_one_read_by_the_rule_does_not(tmp_path, capsys):
    rows = rehardening_curve()
    current = curves.compression_properties(rows, 1000)
    old = {**current, "deviatoric_peak": max(r["deviatoric_stress"] for r in rows), "poissons_ratio": 0.9}
    store_run(tmp_path / "a", "aa0001", "ucs", old, rows)
    store_run(tmp_path / "a", "aa0002", "triaxial_compression", current, rows)
    store_run(tmp_path / "b", "aa0001", "ucs", old, rows)             # the same run in a second store
    store_run(tmp_path / "b", "aa0003", "ucs", old, rows, status="failed")
    assert load_workflow("reading_change").main([str(tmp_path / "a"), str(tmp_path / "b")]) == 0
    out = capsys.readouterr().out
    ucs, triaxial = out.split("triaxial_compression:")
    assert "ucs: 1 curves" in ucs                      # counted once, the failed run left out
    assert "deviatoric_peak  1 changed (relative)" in ucs
    change = current["deviatoric_peak"] / old["deviatoric_peak"] - 1
    assert f"median {change:+.3f}" in ucs and change == pytest.approx(20e6 / old["deviatoric_peak"] - 1)
    assert f"nu 0.90 -> {current['poissons_ratio']:.3f}  run aa0001" in ucs
    assert "youngs_modulus   unchanged" in ucs
    assert " 1 curves" in triaxial and triaxial.count("unchanged") == 3


def test_a_store_with_no_compression_curve_says_so_by_its_exit_status(tmp_path):
    (tmp_path / "runs").mkdir()
    assert load_workflow("reading_change").main([str(tmp_path)]) == 1
