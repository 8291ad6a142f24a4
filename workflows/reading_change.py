"""What the lab's compression reading (``curves.compression_properties``) changes on runs
already made: every UCS and triaxial curve kept in the given run stores is read again by the
current rule and compared with the properties the run reported when it was made.  No DEM run.

    python workflows/reading_change.py STORE [STORE ...]

A store is a ``--store`` folder (its ``runs/`` hold one folder per run: result.json and
curve.csv).  A run key found in several stores counts once.  It prints, per test, how many
curves change their strength, E and nu, the median and extreme changes (relative for the
strength and E, absolute for nu), and what became of every Poisson's ratio above 0.5.
"""
import argparse
import csv
import json
import statistics
import sys
from pathlib import Path

from yadecal.lab.scenes.curves import compression_properties

TESTS = ("ucs", "triaxial_compression")
QUANTITIES = ("deviatoric_peak", "youngs_modulus", "poissons_ratio")


def stored_curves(stores):
    """(key, test, n_bonds, reported properties, rows) of every finished compression run."""
    seen = set()
    for store in stores:
        for result in sorted(Path(store).glob("runs/*/*/result.json")):
            key = result.parent.name
            curve = result.parent / "curve.csv"
            if key in seen or not curve.exists():
                continue
            try:
                r = json.loads(result.read_text())
                rows = [{k: float(v) for k, v in row.items()} for row in csv.DictReader(curve.open())]
            except (ValueError, OSError):
                continue
            if r.get("test") in TESTS and r.get("status") == "ok" and rows and r.get("n_bonds"):
                seen.add(key)
                yield key, r["test"], r["n_bonds"], r["properties"], rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("stores", nargs="+")
    a = ap.parse_args(argv)
    counts, changes = {t: 0 for t in TESTS}, {(t, q): [] for t in TESTS for q in QUANTITIES}
    for key, test, n_bonds, old, rows in stored_curves(a.stores):
        counts[test] += 1
        new = compression_properties(rows, n_bonds)
        for q in QUANTITIES:
            was, now = old.get(q), new[q]
            if isinstance(was, (int, float)) and now != was and abs(now - was) > 1e-9 * max(abs(was), 1e-12):
                d = now - was if q == "poissons_ratio" else (now - was) / was
                changes[(test, q)].append((d, was, now, key))
    for test in TESTS:
        print(f"{test}: {counts[test]} curves")
        for q in QUANTITIES:
            ch = sorted(changes[(test, q)])
            if not ch:
                print(f"  {q:16s} unchanged")
                continue
            unit = "" if q == "poissons_ratio" else " (relative)"
            print(f"  {q:16s} {len(ch)} changed{unit}: median {statistics.median(c[0] for c in ch):+.3f}, "
                  f"from {ch[0][0]:+.3f} to {ch[-1][0]:+.3f}")
        high = [(c[1], c[2], c[3]) for c in changes[(test, "poissons_ratio")] if c[1] > 0.5]
        for was, now, key in high:
            print(f"    nu {was:.2f} -> {now:.3f}  run {key}")
    return 0 if sum(counts.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
