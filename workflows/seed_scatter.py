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

``--cases SHAPE:N:BDF,...``: instead of sizes x shapes, these specimens, each with its bond
detection factor BDF (1: bonds at the packing's contacts only; 1.2-1.4: also across small gaps,
about twice the bonds per sphere), so that scatter per CPU second can be compared across
resolution and bonding.  ``--material twin-ucs`` runs them at the 3-parameter UCS twin's truth
(workflows/twin_calibration.py) instead of the defaults.  Each run's CPU seconds (the engine
process's, from ``getrusage``) are recorded beside its wall time, its packing's apart (a
packing is made once per seed and reused by every run on it).

    python workflows/seed_scatter.py [--sizes 500,1000] [--shapes prism,cylinder] [--seeds 8]
                                     [--second-point prism,500] [--store DIR] [--json OUT]
    python workflows/seed_scatter.py --cases cylinder:1000:1,cylinder:1000:1.3 --seeds 6 --material twin-ucs
One YADE run at a time; each result is printed as it comes, the table at the end.
"""
import argparse
import csv
import json
import math
import os
import resource
import statistics
import time
from pathlib import Path

import numpy as np

from yadecal.lab.engines.yade import cpu_seconds, idle_workers
from yadecal.lab.laboratory import Laboratory
from yadecal.lab.scenes.curves import ELASTIC_WINDOW
from yadecal.lab.specimen import Specimen, prepare

QUANTITIES = ("peak_stress", "youngs_modulus", "poissons_ratio")
TWIN_UCS_POINT = {"bond_tensile_strength": 57e6, "bond_shear_strength": 57e6, "contact_modulus": 33e9,
                  "stiffness_ratio": 2.7, "friction_angle": 30.0}     # twin_calibration.TRUTH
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


def child_cpu() -> float:
    """CPU seconds of the engine processes so far (user + system): the finished ones and the
    idle long-lived YADE workers (engines/yade.py), which keep running between runs."""
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime + sum(cpu_seconds(p.pid) or 0.0 for p in idle_workers())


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
    ap.add_argument("--cases", default=None, metavar="SHAPE:N:BDF,...")
    ap.add_argument("--material", choices=["default", "twin-ucs"], default="default")
    ap.add_argument("--store", default="out/seed_scatter_store")
    ap.add_argument("--table-only", action="store_true", help="no run: the table of the --json file's runs")
    ap.add_argument("--json", default="out/seed_scatter.json")
    a = ap.parse_args()
    lab = Laboratory(a.store)
    out = []
    t_start = time.perf_counter()
    base = TWIN_UCS_POINT if a.material == "twin-ucs" else {}
    if a.cases:
        cases = [(c.split(":")[0], int(c.split(":")[1]), "default", float(c.split(":")[2]))
                 for c in a.cases.split(",")]
    else:
        cases = [(shape, n, "default", 1.0) for n in map(int, a.sizes.split(",")) for shape in a.shapes.split(",")]
    if a.second_point:
        shape2, n2 = a.second_point.split(",")
        cases += [(shape2, int(n2), "default", 1.0), (shape2, int(n2), "second", 1.0)]
    # a rerun on the same store: cached runs keep the CPU seconds measured when they ran
    out = json.load(open(a.json)) if a.table_only else out
    earlier = {(r["shape"], r["n_particles"], r.get("bdf", 1.0), r["seed"], r["point"]): r
               for r in (json.load(open(a.json)) if Path(a.json).exists() else []) if not r.get("cached")}
    for shape, n, point, bdf in ([] if a.table_only else dict.fromkeys(cases)):
        material = dict(base, **SECOND_POINT) if point == "second" else base
        numerics = {"bond_detection_factor": bdf} if bdf != 1.0 else {}
        for seed in range(1, a.seeds + 1):
            spec = Specimen(shape=shape, n_particles=n, seed=seed)
            cpu0 = child_cpu()
            prepare(spec, lab.store.root, lab.engine)        # the packing (cached per seed), timed apart
            cpu1 = child_cpu()
            r = lab.run(lab.request("ucs", material=material, numerics=numerics, specimen=spec))
            row = {"shape": shape, "n_particles": n, "bdf": bdf, "seed": seed, "point": point, "status": r.status,
                   "wall_s": r.wall_time_s, "cpu_s": child_cpu() - cpu1, "packing_cpu_s": cpu1 - cpu0,
                   "cached": r.cached, "load": os.getloadavg()[0]}
            if r.cached and (shape, n, bdf, seed, point) in earlier:
                row.update({k: earlier[(shape, n, bdf, seed, point)][k]
                            for k in ("wall_s", "cpu_s", "packing_cpu_s", "load", "cached")})
            if r.ok:
                row.update({k: r.properties.get(k) for k in QUANTITIES})
                row.update(n_bonds=r.properties.get("n_bonds"), n_particles_run=r.properties.get("n_particles"))
                if r.curve:
                    row["nu_fit"], row["nu_fit_se"], row["nu_fit_points"] = nu_fit(r.curve, ELASTIC_WINDOW)
                    row["nu_low"], row["nu_low_se"], _ = nu_fit(r.curve, (0.2, 0.4))
            out.append(row)
            print(json.dumps(row), flush=True)
            Path(a.json).parent.mkdir(parents=True, exist_ok=True)
            json.dump(out, open(a.json, "w"), indent=1)
    print(f"\nwall {time.perf_counter() - t_start:.0f} s for {len(out)} runs (one at a time)")
    print(f"{'shape':9s} {'spheres':>7s} {'bdf':>4s} {'seeds':>5s} {'bonds/sph':>9s}  {'UCS MPa':>14s} {'E GPa':>14s} "
          f"{'nu':>14s}  {'nu fit se':>9s} {'nu 20-40%':>9s} {'r(nu,nu20-40)':>13s} {'CPU s/run':>9s} {'packing':>7s}  "
          "seeds for 2/5 % (worst of UCS,E,nu); CPU s for 2 %")
    for shape, n, point, bdf in dict.fromkeys(cases):
        if point != "default":
            continue
        rows = [r for r in out if (r["shape"], r["n_particles"], r["bdf"], r["point"], r["status"])
                == (shape, n, bdf, "default", "ok")]
        if len(rows) < 2:
            continue
        cells, cvs = [], []
        for k, f in zip(QUANTITIES, (1e6, 1e9, 1.0)):
            m, sd, cv = summary([r[k] for r in rows])
            cells.append(f"{m / f:7.3g} ±{100 * cv:4.1f}%")
            cvs.append(cv)
        se = statistics.mean([r.get("nu_fit_se", math.nan) for r in rows])
        nlo = summary([r.get("nu_low", math.nan) for r in rows])
        corr = float(np.corrcoef([r["poissons_ratio"] for r in rows], [r.get("nu_low", math.nan) for r in rows])[0, 1])
        cpu = statistics.mean([r["cpu_s"] for r in rows if not r["cached"]] or [math.nan])
        pack = statistics.mean([r["packing_cpu_s"] for r in rows if r.get("packing_cpu_s", 0) > 0] or [math.nan])
        coord = statistics.mean([2 * r["n_bonds"] / r["n_particles_run"] for r in rows
                                 if r.get("n_bonds") and r.get("n_particles_run")] or [math.nan])
        n2, n5 = (math.ceil((max(cvs) / t) ** 2) for t in (0.02, 0.05))
        print(f"{shape:9s} {n:7d} {bdf:4.2g} {len(rows):5d} {coord:9.2f}  {cells[0]:>14s} {cells[1]:>14s} {cells[2]:>14s}"
              f"  {se:9.4f} {nlo[0]:5.3f}±{100 * nlo[2]:3.0f}% {corr:13.2f} {cpu:9.0f} {pack:7.0f}  {n2} / {n5}; {n2 * cpu:.0f}")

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
