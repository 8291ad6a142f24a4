"""Does the Brazilian disc resolve its own test, and what is its failure load?  Tensile
strength over packing seeds against (a) the number of spheres across the disc, (b) the
loading jaws (flat platens, or ISRM curved jaws of radius 1.5 x the disc's), and (c) the
definition of the failure load, read from each run's curve and crack log:

- ``peak``: the peak of the curve (the run stops 30 % below it: the lab's value before issue 15);
- ``drop10``: the load before the first 10 % load drop (``curves.first_drop_index``);
- ``centre3``: the load at the third tensile crack within D/5 of the disc's centre;
- ``split``: the load at which tensile cracks first run along the loaded diameter through its
  central 80 % (``curves.through_crack_iteration``), one crack in each of its SPLIT_BINS parts;
- ``centre``: the load at which the disc failed at its centre (``curves.brazilian_failure``: 1 %
  of the bonds within D/5 of the centre broken in tension), the lab's rule since issue 15, and
  whether that came before a loading zone failed (a valid test);

with UCS and direct tension of the 500-sphere prism of the same material on the same seeds,
so that each definition gives a UCS/T.  Also where the cracks up to the reported load are:
the fraction near the jaws (within D/5 of a loading point, where an invalid test starts).

    python workflows/disc_resolution.py [--material range-clump] [--across 7,10,14] [--jaws 0,1.5]
        [--seeds 3] [--prism-tests ucs,direct_tension] [--store DIR] [--out out/disc_resolution]

One YADE process at a time.  The sphere size is that of a 500-sphere 50 x 100 mm prism.
"""
import argparse
import csv
import json
import math
from pathlib import Path

import numpy as np

from yadecal.lab.laboratory import Laboratory
from yadecal.lab.parameters import NUMERICS
from yadecal.lab.scenes.curves import (SPLIT_BAND, brazilian_failure, first_drop_index, through_crack_iteration,
                                       zone_of)
from yadecal.lab.specimen import Specimen, bond_coordination_number

GRANITE_LIKE = {"bond_tensile_strength": 60e6, "bond_shear_strength": 300e6, "contact_modulus": 250e9,
                "friction_angle": 30.0, "stiffness_ratio": 2.0}
# workflows/granite_explore.py's base; "range-clump" is its case clump1.9+range1.4, where direct
# tension gave UCS/T 21.6 and the Brazilian peak 2.9 (docs/diagnosis.md).
EXPLORE_BASE = {"bond_tensile_strength": 20e6, "bond_shear_strength": 200e6, "contact_modulus": 250e9,
                "stiffness_ratio": 2.0, "friction_angle": 30.0}
MATERIALS = {
    "granite-like": (GRANITE_LIKE, {}, {}),
    "base": (EXPLORE_BASE, {}, {}),
    "range": (EXPLORE_BASE, {"bond_detection_factor": 1.4}, {}),
    "range-clump": (EXPLORE_BASE, {"bond_detection_factor": 1.4}, {"clump_aspect": 1.9}),
}
DEFINITIONS = ("peak", "drop10", "centre3", "split", "centre")


def read_run(curve_path):
    run_dir = Path(curve_path).parent
    spec = json.loads(Path(json.loads((run_dir / "run.json").read_text())["specimen"]).read_text())
    rows = [{k: float(v) for k, v in r.items()} for r in csv.DictReader(open(curve_path))]
    cracks = [(int(r["iteration"]), float(r["x"]), float(r["y"]), r["mode"], float(r["axial_strain"]))
              for r in csv.DictReader(open(run_dir / "cracks.csv"))]
    lo, hi = spec["box_min"], spec["box_max"]
    return rows, cracks, (0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1])), hi[1] - lo[1]


def stress_at(rows, strain):
    return min(rows, key=lambda r: abs(r["axial_strain"] - strain))["axial_stress"]


def zone_area_fractions(n=400):
    """Fractions of a disc's area in its central zone and its two loading zones (curves.zone_of)."""
    g = (np.arange(n) + 0.5) / n - 0.5
    x, y = np.meshgrid(g, g)
    inside = x * x + y * y < 0.25
    zones = [zone_of(a, b, (0.0, 0.0), 1.0) for a, b in zip(x[inside], y[inside])]
    return {z: zones.count(z) / len(zones) for z in ("centre", "jaw")}


def definitions(curve_path, props):
    """Failure load of one Brazilian run by each definition (Pa), and the fraction of cracks
    near the jaws up to it.  Runs made before the scene counted the bonds of its zones
    (centre_zone_bonds, jaw_zone_bonds) get them from the zones' area fractions."""
    n_bonds = props["n_bonds"]
    rows, cracks, (cx, cy), d = read_run(curve_path)
    out = {"peak": max(r["axial_stress"] for r in rows)}
    out["drop10"] = rows[first_drop_index(rows, 0.10, n_bonds)]["axial_stress"]
    central = sorted(c for c in cracks if c[3] == "tensile" and math.hypot(c[1] - cx, c[2] - cy) < 0.2 * d)
    out["centre3"] = stress_at(rows, central[2][4]) if len(central) >= 3 else float("nan")
    it = through_crack_iteration([c[:4] for c in cracks], (cx, cy), d)
    strain = next((c[4] for c in cracks if c[0] == it), None) if it is not None else None
    out["split"] = stress_at(rows, strain) if strain is not None else float("nan")
    on_diameter = [c for c in cracks if c[3] == "tensile" and abs(c[1] - cx) < SPLIT_BAND * d]
    out["first_crack_offsets"] = [abs(c[2] - cy) / d for c in sorted(on_diameter)[:5]]   # |y| / D
    if "centre_zone_bonds" in props:
        zb = {"centre": props["centre_zone_bonds"], "jaw": props["jaw_zone_bonds"]}
    else:
        zb = {z: f * n_bonds for z, f in zone_area_fractions().items()}
    itc, valid = brazilian_failure([c[:4] for c in cracks], zb, (cx, cy), d)
    at = next((c[4] for c in cracks if c[0] == itc), None) if itc is not None else None
    out["centre"] = stress_at(rows, at) if at is not None else out["peak"]
    out["valid"] = float(valid)
    # cracks up to the splitting load (or all): near a loading point or not
    upto = [c for c in cracks if strain is None or c[4] <= strain]
    near = [c for c in upto if math.hypot(c[1] - cx, abs(c[2] - cy) - 0.5 * d) < 0.2 * d]
    out["near_jaw_fraction"] = len(near) / len(upto) if upto else float("nan")
    out["n_cracks_to_split"] = len(upto)
    return out


def summary(values):
    v = np.array([x for x in values if np.isfinite(x)])
    return (float(v.mean()) if len(v) else float("nan"),
            float(v.std(ddof=1) / v.mean()) if len(v) > 1 else float("nan"), len(v))


def stored_runs(store):
    """(result.json, run.json, run directory) of every successful run in a store."""
    for p in sorted(store.glob("runs/*/*/result.json")):
        res = json.loads(p.read_text())
        if res.get("status") == "ok":
            yield res, json.loads((p.parent / "run.json").read_text()), p.parent


def reanalyse(store, out):
    prisms, groups = {}, {}
    for res, run, d in stored_runs(store):
        props = {**res["properties"], "n_bonds": res["n_bonds"]}
        if res["test"] in ("ucs", "direct_tension"):
            key = "peak_stress" if res["test"] == "ucs" else "tensile_strength"
            prisms.setdefault(res["test"], []).append(props[key] / 1e6)
        elif res["test"] == "brazilian":
            spec = json.loads(Path(run["specimen"]).read_text())
            across = round((spec["box_max"][1] - spec["box_min"][1]) / (2 * res["mean_radius"]))
            groups.setdefault((across, run["conditions"].get("jaw_radius_ratio", 0.0)), []).append(
                (res["n_particles"], definitions(d / "curve.csv", props)))
    ucs = summary(prisms.get("ucs", []))[0]
    lines = ["500-sphere prism: UCS " + ", ".join(f"{v:.1f}" for v in prisms.get("ucs", [])) + " MPa; direct tension "
             + ", ".join(f"{v:.1f}" for v in prisms.get("direct_tension", [])) + " MPa", "",
             "| spheres across (stored radius) | disc spheres | jaws | " + " | ".join(f"T {n} (cv), UCS/T" for n in DEFINITIONS)
             + " | valid | cracks near the jaws to the split | first 5 tensile cracks on the diameter, |y|/D, per seed |",
             "|---:|---:|---|" + "---|" * (len(DEFINITIONS) + 3)]
    table = []
    for (across, jaw), runs in sorted(groups.items()):
        cells, row = [], {"spheres_across": across, "jaw_radius_ratio": jaw, "disc_spheres": [n for n, _ in runs]}
        for name in DEFINITIONS:
            mean, cv, n = summary([p[name] / 1e6 for _, p in runs])
            row[name] = [p[name] / 1e6 for _, p in runs]
            cells.append(f"{mean:.1f} ({100 * cv:.0f} %, n={n}), {ucs / mean:.1f}")
        row["valid"] = [p["valid"] for _, p in runs]
        row["first_crack_offsets"] = [p["first_crack_offsets"] for _, p in runs]
        table.append(row)
        lines.append(f"| {across} | {'/'.join(str(n) for n, _ in runs)} | {'flat' if jaw == 0 else 'curved %.1f R' % jaw} | "
                     + " | ".join(cells) + f" | {int(sum(row['valid']))}/{len(runs)} | "
                     + f"{100 * np.nanmean([p['near_jaw_fraction'] for _, p in runs]):.0f} % | "
                     + "; ".join(" ".join(f"{v:.2f}" for v in p["first_crack_offsets"]) for _, p in runs) + " |")
    out.mkdir(parents=True, exist_ok=True)
    (out / "disc_resolution.json").write_text(json.dumps({"prisms": prisms, "discs": table}, indent=1))
    (out / "disc_resolution.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--material", default="range-clump", choices=sorted(MATERIALS))
    ap.add_argument("--across", default="7,10,14", help="spheres across the disc diameter")
    ap.add_argument("--jaws", default="0,1.5", help="jaw_radius_ratio values (0: flat platens)")
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--prism-tests", default="ucs,direct_tension")
    ap.add_argument("--store", default=None)
    ap.add_argument("--out", default="out/disc_resolution")
    ap.add_argument("--reanalyse", metavar="STORE", default=None,
                    help="no runs: read every Brazilian, UCS and direct tension run of this store (made by an "
                         "earlier scene) and tabulate them by jaws and spheres across with today's definitions")
    a = ap.parse_args()
    if a.reanalyse:
        return reanalyse(Path(a.reanalyse), Path(a.out))
    material, numerics, packing = MATERIALS[a.material]
    assert set(numerics) <= set(NUMERICS)
    lab = Laboratory(a.store)
    prism = Specimen(n_particles=500, **packing)
    seeds = range(1, a.seeds + 1)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    prisms = {}
    for test in filter(None, a.prism_tests.split(",")):
        res = lab.run_many([lab.request(test, material=material, specimen=prism.with_seed(s), numerics=numerics)
                            for s in seeds], workers=1, progress=False)
        key = "peak_stress" if test == "ucs" else "tensile_strength"
        prisms[test] = [r.properties[key] / 1e6 if r.ok else float("nan") for r in res]
        cn = [bond_coordination_number(r.properties.get("n_bonds"), r.properties.get("n_particles")) for r in res]
        print(json.dumps({"prism": test, "MPa": prisms[test], "bonds_per_sphere": cn}), flush=True)
    ucs = summary(prisms.get("ucs", []))[0]
    rows = []
    base_across = prism.brazilian_disc().spheres_across()
    for across in (float(x) for x in a.across.split(",") if x):
        k = across / base_across
        disc = prism.like("disc", k * prism.width, 0.5 * k * prism.width)
        for jaw in (float(x) for x in a.jaws.split(",") if x):
            reqs = [lab.request("brazilian", material=material, specimen=disc.with_seed(s), numerics=numerics,
                                conditions={"jaw_radius_ratio": jaw}) for s in seeds]
            res = lab.run_many(reqs, workers=1, progress=False)
            per_seed = [definitions(r.curve, r.properties) if r.ok and r.curve else None for r in res]
            row = {"material": a.material, "spheres_across": round(disc.spheres_across(), 2),
                   "disc_spheres": [r.properties.get("n_particles") for r in res], "diameter_mm": round(1000 * disc.width, 1),
                   "jaw_radius_ratio": jaw, "failed": [r.message for r in res if not r.ok],
                   "dem_time_s": [round(r.dem_time_s, 1) for r in res]}
            for name in DEFINITIONS + ("valid", "near_jaw_fraction", "n_cracks_to_split"):
                vals = [p[name] if p else float("nan") for p in per_seed]
                row[name] = vals
            for name in DEFINITIONS:
                mean, cv, n = summary([v / 1e6 for v in row[name]])
                row[name + "_MPa"] = {"mean": mean, "cv": cv, "n": n, "ucs_over_t": ucs / mean if mean else float("nan")}
            rows.append(row)
            print(json.dumps(row), flush=True)
            (out / "disc_resolution.json").write_text(json.dumps({"prisms": prisms, "discs": rows}, indent=1))
    lines = [f"material {a.material}; 500-sphere prism, seeds 1-{a.seeds}: UCS "
             + ", ".join(f"{v:.1f}" for v in prisms.get("ucs", [])) + " MPa; direct tension "
             + ", ".join(f"{v:.1f}" for v in prisms.get("direct_tension", [])) + " MPa", "",
             "| spheres across | disc spheres | jaws | " + " | ".join(f"T {d} (cv), UCS/T" for d in DEFINITIONS)
             + " | valid (centre first) | cracks near the jaws to the split |", "|---:|---:|---|" + "---|" * (len(DEFINITIONS) + 2)]
    for r in rows:
        cells = [f"{r[d + '_MPa']['mean']:.1f} ({100 * r[d + '_MPa']['cv']:.0f} %, n={r[d + '_MPa']['n']}), "
                 f"{r[d + '_MPa']['ucs_over_t']:.1f}" for d in DEFINITIONS]
        nj = np.nanmean(r["near_jaw_fraction"]) if any(np.isfinite(r["near_jaw_fraction"])) else float("nan")
        lines.append(f"| {r['spheres_across']:.1f} | {'/'.join(str(n) for n in r['disc_spheres'])} | "
                     f"{'flat' if r['jaw_radius_ratio'] == 0 else 'curved %.1f R' % r['jaw_radius_ratio']} | "
                     + " | ".join(cells) + f" | {int(np.nansum(r['valid']))}/{len(r['valid'])} | {100 * nj:.0f} % |")
    (out / "disc_resolution.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
