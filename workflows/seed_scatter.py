"""Seed scatter of the UCS test: peak stress, Young's modulus and Poisson's ratio over packing
seeds, for the prism and the cylinder (D x 2D, the ISRM shape) at several particle counts.
This scatter sets the resolution of a calibration (the standard error of a mean of n seeds is
sd / sqrt(n)), so it chooses the calibration's default specimen.

For Poisson's ratio it also asks whether the lateral-strain gauge (the least-squares fit of the
middle-half particle displacements, ``scenes/curves.py``) is what scatters: from each run's
curve it gives the fit's own standard error of nu in the elastic window and nu in the lower
window (20-40 % of the peak) beside the reported one (40-60 %), and their correlation over the
packings.  If the within-run standard error is small against the seed-to-seed sd and the two
windows agree packing by packing, the gauge reads each packing well and the scatter is the
packings' own lateral response, which a better fit over the same spheres cannot remove.

``--second-point SHAPE,N``: the same packings of that shape and size also at a second material
point (kn/ks 3.0, bond shear/tensile strength 1.5, friction 20 deg, against the defaults kn/ks
2.0, 1.0, 30 deg), and the correlation of each packing's relative offset (its run over the
mean of the seeds) between the two points: whether a packing that is strong at one point of
the micro-parameter space is strong at another - what correcting a run on one packing by its
offset (``calibration/packings.py``) rests on.

    python workflows/seed_scatter.py [--sizes 500,1000] [--shapes prism,cylinder] [--seeds 8]
                                     [--second-point prism,500] [--store DIR] [--json OUT]
One YADE run at a time; each result is printed as it comes, the table at the end.
"""
import argparse
import csv
import json
import math
import statistics
import time
from pathlib import Path

import numpy as np

from yadecal.lab.laboratory import Laboratory
from yadecal.lab.scenes.curves import ELASTIC_WINDOW
from yadecal.lab.specimen import Specimen

QUANTITIES = ("peak_stress", "youngs_modulus", "poissons_ratio")
SECOND_POINT = {"stiffness_ratio": 3.0, "bond_shear_strength": 30e6, "friction_angle": 20.0}


def nu_fit(curve_csv, window):
    """(nu, its least-squares standard error, points) in ``window`` (fractions of the peak
    deviatoric stress) of one compression curve."""
    rows = [{k: float(v) for k, v in r.items()} for r in csv.DictReader(open(curve_csv))]
    q = [r["deviatoric_stress"] for r in rows]
    ipk = int(np.argmax(q))
    pre = rows[:ipk + 1]
    sel = [r for r in pre if window[0] * q[ipk] <= r["deviatoric_stress"] <= window[1] * q[ipk]]
    if len(sel) < 3:
        return math.nan, math.nan, len(sel)
    x = np.array([r["axial_strain"] for r in sel])
    y = -np.array([r["lateral_strain"] for r in sel])
    (b, a), cov = np.polyfit(x, y, 1, cov=True) if len(sel) > 3 else (np.polyfit(x, y, 1), np.full((2, 2), np.nan))
    return float(b), float(math.sqrt(cov[0, 0])), len(sel)


def summary(values):
    v = [x for x in values if x is not None and not math.isnan(x)]
    m = statistics.mean(v)
    sd = statistics.stdev(v) if len(v) > 1 else math.nan
    return m, sd, sd / abs(m)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", default="500,1000")
    ap.add_argument("--shapes", default="prism,cylinder")
    ap.add_argument("--seeds", type=int, default=8)
    ap.add_argument("--second-point", default=None, metavar="SHAPE,N")
    ap.add_argument("--store", default="out/seed_scatter_store")
    ap.add_argument("--json", default="out/seed_scatter.json")
    a = ap.parse_args()
    lab = Laboratory(a.store)
    out = []
    t_start = time.perf_counter()
    cases = [(shape, n, "default") for n in map(int, a.sizes.split(",")) for shape in a.shapes.split(",")]
    if a.second_point:
        shape2, n2 = a.second_point.split(",")
        cases += [(shape2, int(n2), "default"), (shape2, int(n2), "second")]
    for shape, n, point in dict.fromkeys(cases):
        material = SECOND_POINT if point == "second" else {}
        for seed in range(1, a.seeds + 1):
            r = lab.run(lab.request("ucs", material=material,
                                    specimen=Specimen(shape=shape, n_particles=n, seed=seed)))
            row = {"shape": shape, "n_particles": n, "seed": seed, "point": point, "status": r.status,
                   "wall_s": r.wall_time_s, "cached": r.cached}
            if r.ok:
                row.update({k: r.properties.get(k) for k in QUANTITIES})
                if r.curve:
                    row["nu_fit"], row["nu_fit_se"], row["nu_fit_points"] = nu_fit(r.curve, ELASTIC_WINDOW)
                    row["nu_low"], row["nu_low_se"], _ = nu_fit(r.curve, (0.2, 0.4))
            out.append(row)
            print(json.dumps(row), flush=True)
            Path(a.json).parent.mkdir(parents=True, exist_ok=True)
            json.dump(out, open(a.json, "w"), indent=1)
    print(f"\nwall {time.perf_counter() - t_start:.0f} s for {len(out)} runs (one at a time)")
    print(f"{'shape':9s} {'spheres':>7s} {'seeds':>5s}  {'UCS MPa':>14s} {'E GPa':>14s} {'nu':>14s}"
          f"  {'nu fit se':>9s} {'nu 20-40%':>9s} {'r(nu,nu20-40)':>13s}  seeds for 2/5 % UCS")
    for n in map(int, a.sizes.split(",")):
        for shape in a.shapes.split(","):
            rows = [r for r in out if r["shape"] == shape and r["n_particles"] == n and r["status"] == "ok"
                    and r["point"] == "default"]
            if len(rows) < 2:
                continue
            cells = []
            for k, f in zip(QUANTITIES, (1e6, 1e9, 1.0)):
                m, sd, cv = summary([r[k] for r in rows])
                cells.append(f"{m / f:7.3g} ±{100 * cv:4.1f}%")
            ucs_cv = summary([r["peak_stress"] for r in rows])[2]
            se = statistics.mean([r.get("nu_fit_se", math.nan) for r in rows])
            nlo = summary([r.get("nu_low", math.nan) for r in rows])
            corr = float(np.corrcoef([r["poissons_ratio"] for r in rows], [r.get("nu_low", math.nan) for r in rows])[0, 1])
            print(f"{shape:9s} {n:7d} {len(rows):5d}  {cells[0]:>14s} {cells[1]:>14s} {cells[2]:>14s}"
                  f"  {se:9.4f} {nlo[0]:5.3f}±{100 * nlo[2]:3.0f}% {corr:13.2f}  "
                  f"{math.ceil((ucs_cv / 0.02) ** 2)} / {math.ceil((ucs_cv / 0.05) ** 2)}")

    if a.second_point:
        print(f"\npacking offsets at two material points ({a.second_point}; second point {SECOND_POINT}):")
        for k in QUANTITIES:
            off = {}
            for point in ("default", "second"):
                rows = {r["seed"]: r[k] for r in out if (r["shape"], r["n_particles"], r["point"], r["status"])
                        == (shape2, int(n2), point, "ok")}
                m = statistics.mean(rows.values())
                off[point] = {s: v / m - 1 for s, v in rows.items()}
            seeds = sorted(set(off["default"]) & set(off["second"]))
            x = np.array([off["default"][s] for s in seeds])
            y = np.array([off["second"][s] for s in seeds])
            r = float(np.corrcoef(x, y)[0, 1])
            left = float(np.std(y - x, ddof=1))
            print(f"  {k:16s} offsets sd {100 * np.std(x, ddof=1):4.1f} % / {100 * np.std(y, ddof=1):4.1f} %, "
                  f"correlation {r:+.2f}; second point corrected by the first's offsets: sd {100 * left:4.1f} %  "
                  + " ".join(f"{s}:{100 * a_:+.0f}/{100 * b_:+.0f}" for s, a_, b_ in zip(seeds, x, y)))


if __name__ == "__main__":
    main()
