"""Cross-check YADE against the reference DEM (yadecal.refdem.model) on the same specimen.

    python workflows/crosscheck.py [--particles 1000] [--seed 1] [--json OUT] [--store DIR]

Runs UCS and direct tension on one cached specimen in both engines, at the base
micro-parameters and with kn/ks = 3 (UCS), doubled bond strengths (tension), and friction 45 deg
with and without friction on bonded contacts (``cohesion_disables_friction``, UCS), prints
the table quantity / YADE / reference / relative difference / tolerance, and the wall-time
ratio of the two engines at equal particle count.  YADE runs in a background thread (one
process), the reference DEM in this process: two busy processes at most.

Also checked: the bonding is complete (both engines bond every pair within
bond_detection_factor (R1 + R2) of the specimen file, none is lost at bonding) and the UCS
lateral walls, which stand 5 mean radii off the specimen, never touch it (reference DEM).
"""
import argparse
import csv
import json
import math
import os
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from yadecal.refdem import model as refdem
from yadecal.lab.laboratory import Laboratory
from yadecal.lab.specimen import Specimen, prepare

CASES = {
    "ucs": ("ucs", {}),
    "ucs kn/ks=3": ("ucs", {"stiffness_ratio": 3.0}),
    "tension": ("direct_tension", {}),
    "tension 2x bonds": ("direct_tension", {"bond_tensile_strength": 40e6, "bond_shear_strength": 40e6}),
    "ucs phi45": ("ucs", {"friction_angle": 45.0}),
    "ucs phi45 cdf": ("ucs", {"friction_angle": 45.0, "cohesion_disables_friction": 1.0}),
}
# quantity -> (case, property, tolerance: relative, or ("abs", value))
QUANTITIES = [
    ("n_bonds", "ucs", "n_bonds", 0.0),
    ("E (ucs) [Pa]", "ucs", "youngs_modulus", 0.05),
    ("nu (ucs)", "ucs", "poissons_ratio", ("abs", 0.02)),
    ("UCS [Pa]", "ucs", "peak_stress", 0.05),
    ("strain at peak (ucs)", "ucs", "strain_at_peak", 0.15),   # argmax of a flat peak
    ("broken bonds at peak (ucs)", "ucs", "broken_bonds_at_peak", 0.30),
    # not compared: where the post-peak curve first drops below stop_fraction x peak
    ("broken bonds at stop (ucs)", "ucs", "broken_bonds", None),
    ("E (ucs, kn/ks=3) [Pa]", "ucs kn/ks=3", "youngs_modulus", 0.05),
    ("nu (ucs, kn/ks=3)", "ucs kn/ks=3", "poissons_ratio", ("abs", 0.02)),
    ("UCS (kn/ks=3) [Pa]", "ucs kn/ks=3", "peak_stress", 0.05),
    ("tensile strength [Pa]", "tension", "tensile_strength", 0.05),
    ("E (tension) [Pa]", "tension", "youngs_modulus_tension", 0.05),
    ("tensile strength (2x bonds) [Pa]", "tension 2x bonds", "tensile_strength", 0.05),
    ("UCS (friction 45 deg) [Pa]", "ucs phi45", "peak_stress", 0.05),
    ("UCS (45 deg, no bonded friction) [Pa]", "ucs phi45 cdf", "peak_stress", 0.05),
]
TRENDS = [("E ratio kn/ks=3 : 2", "ucs kn/ks=3", "ucs", "youngs_modulus", 0.05),
          ("UCS ratio kn/ks=3 : 2", "ucs kn/ks=3", "ucs", "peak_stress", 0.07),
          ("tensile ratio 2x bonds : 1x", "tension 2x bonds", "tension", "tensile_strength", 0.07),
          ("UCS ratio bonded friction off : on", "ucs phi45 cdf", "ucs phi45", "peak_stress", 0.07)]


def _get(props, name):
    if name == "broken_bonds":
        return props["broken_bonds_tensile"] + props["broken_bonds_shear"]
    return props[name]


def _broken_at_peak(rows) -> int:
    """Broken bonds in the curve row of the (first) peak of the deviatoric stress."""
    if not rows:
        return -1
    key = "deviatoric_stress" if "deviatoric_stress" in rows[0] else "axial_stress"
    ipk = max(range(len(rows)), key=lambda k: (rows[k][key], -k))
    return int(rows[ipk]["broken_bonds_tensile"] + rows[ipk]["broken_bonds_shear"])


def _csv_rows(path) -> list:
    """The rows of a stored curve (RunResult.curve is the path of its CSV file)."""
    if not path or not Path(path).exists():
        return []
    with open(path) as f:
        return [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]


def _row(quantity, y, r, tol):
    diff = (r - y) / abs(y) if y else (0.0 if r == y else math.inf)
    if tol is None:
        ok, tol_text, diff_out = True, "info", diff
    elif isinstance(tol, tuple):
        ok, tol_text, diff_out = abs(r - y) <= tol[1], f"abs {tol[1]}", r - y
    else:
        ok, tol_text, diff_out = abs(diff) <= tol, tol, diff
    return {"quantity": quantity, "yade": y, "reference": r, "relative_difference": diff,
            "tolerance": tol_text, "within": bool(ok), **({"absolute_difference": diff_out} if isinstance(tol, tuple) else {})}


def pairs_within(spheres, factor: float) -> int:
    """Pairs with |x2 - x1|^2 <= (factor (R1 + R2))^2: the bonds of a complete bonding."""
    s = np.asarray(spheres, float)
    cand = cKDTree(s[:, :3]).query_pairs(factor * 2 * s[:, 3].max(), output_type="ndarray")
    d = s[cand[:, 1], :3] - s[cand[:, 0], :3]
    return int(((d ** 2).sum(axis=1) <= (factor * (s[cand[:, 0], 3] + s[cand[:, 1], 3])) ** 2).sum())


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--particles", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--store", default=None)
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    lab = Laboratory(a.store)
    spec = Specimen(n_particles=a.particles, seed=a.seed)
    path = prepare(spec, lab.store.root, lab.engine)
    reqs = {n: lab.request(t, material=m, specimen=spec) for n, (t, m) in CASES.items()}
    load0 = os.getloadavg()[0]
    with ThreadPoolExecutor(max_workers=1) as pool:
        futs = {n: pool.submit(lab.run, q) for n, q in reqs.items()}
        ref = {}
        for n, q in reqs.items():
            ref[n] = refdem.run(q.test, path, q.material, q.conditions, q.numerics)
            print(f"reference {n:18s} {ref[n]['wall_time_s']:7.1f} s", flush=True)
        yade = {n: f.result() for n, f in futs.items()}
    for n, y in yade.items():
        if not y.ok:
            raise SystemExit(f"YADE run {n} failed: {y.message}")
    props_y = {c: dict(y.properties, broken_bonds_at_peak=_broken_at_peak(_csv_rows(y.curve)))
               for c, y in yade.items()}
    props_r = {c: dict(r["properties"], broken_bonds_at_peak=_broken_at_peak(r["curve"])) for c, r in ref.items()}
    rows = [_row(q, _get(props_y[c], p), _get(props_r[c], p), tol) for q, c, p, tol in QUANTITIES]
    for q, a_, b_, p, tol in TRENDS:
        rows.append(_row(q, yade[a_].properties[p] / yade[b_].properties[p],
                         ref[a_]["properties"][p] / ref[b_]["properties"][p], tol))
    factor = reqs["ucs"].numerics["bond_detection_factor"]
    n_pairs = pairs_within(json.loads(path.read_text())["spheres"], factor)
    bonds = {c: (yade[c].properties["n_bonds"], ref[c]["properties"]["n_bonds"]) for c in CASES}
    complete = all(b == (n_pairs, n_pairs) for b in bonds.values())
    lateral = max(ref[c]["properties"]["lateral_wall_force_max"] for c in CASES if CASES[c][0] == "ucs")
    n = yade["ucs"].properties["n_particles"]
    print(f"\nspecimen {path.name}: {n} spheres, porosity {yade['ucs'].properties['porosity']:.3f}\n")
    print(f"{'quantity':34s} {'YADE':>12s} {'reference':>12s} {'difference':>10s} {'tolerance':>10s}")
    for r in rows:
        fmt = (lambda v: f"{v:12.4g}")
        diff = (f"{r['absolute_difference']:+9.4f} " if "absolute_difference" in r
                else f"{100 * r['relative_difference']:+9.2f}%")
        print(f"{r['quantity']:34s} {fmt(r['yade'])} {fmt(r['reference'])} {diff} "
              f"{str(r['tolerance']):>10s} {'' if r['within'] else '  <-- outside'}")
    print(f"\nbonding: {n_pairs} pairs within {factor} (R1 + R2) in the specimen file; bonds (YADE, reference) "
          f"per case: {bonds} -> {'complete, none lost' if complete else 'INCOMPLETE'}")
    print(f"UCS lateral walls (5 mean radii off): largest force on them {lateral:.3g} N (reference DEM)")
    wall_y = sum(y.wall_time_s for y in yade.values())
    wall_r = sum(r["wall_time_s"] for r in ref.values())
    cached = any(y.cached for y in yade.values())
    print(f"\nwall time at {n} spheres, load average {load0:.2f} at start, {os.getloadavg()[0]:.2f} at end:")
    print(f"{'case':18s} {'steps':>7s} {'YADE [s]':>9s} {'ref. [s]':>9s} {'ratio':>6s}")
    for c in CASES:
        print(f"{c:18s} {ref[c]['steps']:7d} {yade[c].wall_time_s:9.1f} {ref[c]['wall_time_s']:9.1f} "
              f"{ref[c]['wall_time_s'] / yade[c].wall_time_s:6.2f}{'  (YADE cached)' if yade[c].cached else ''}")
    print(f"{'all':18s} {'':7s} {wall_y:9.1f} {wall_r:9.1f} {wall_r / wall_y:6.2f}{'  (some cached)' if cached else ''}")
    if a.json:
        out = rows + [{"quantity": "wall_time_s (sum of runs)", "yade": wall_y, "reference": wall_r,
                       "relative_difference": wall_r / wall_y - 1, "tolerance": None, "within": True,
                       "yade_cached": cached, "per_case": {c: {"steps": ref[c]["steps"], "yade": yade[c].wall_time_s,
                                                                "reference": ref[c]["wall_time_s"]} for c in CASES},
                       "load_average": [load0, os.getloadavg()[0]]},
                      {"quantity": "pairs within factor (R1+R2)", "yade": bonds["ucs"][0], "reference": bonds["ucs"][1],
                       "pairs": n_pairs, "bond_detection_factor": factor, "within": complete, "tolerance": 0},
                      {"quantity": "largest force on the UCS lateral walls [N]", "yade": None,
                       "reference": lateral, "within": lateral == 0.0, "tolerance": 0}]
        json.dump(out, open(a.json, "w"), indent=1)
    return 0 if all(r["within"] for r in rows) and complete and lateral == 0.0 else 1


if __name__ == "__main__":
    raise SystemExit(main())
