"""Virtual-lab figures: wall time per test against particle count (YADE's scene time vs the
rest: process start-up, specimen file, parsing) and the seed-to-seed scatter of UCS and E.

    python workflows/lab_benchmark.py [--sizes 500,1000,2000] [--tests ucs,direct_tension,triaxial_compression]
                                      [--seeds 5] [--scatter-size 1000] [--json OUT]
Runs one test at a time (workers=1) so the times are not shared between processes.
"""
import argparse
import json
import statistics
import tempfile
import time

from yadecal.lab.laboratory import Laboratory
from yadecal.lab.specimen import Specimen, prepare


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--sizes", default="500,1000,2000")
    ap.add_argument("--tests", default="ucs,direct_tension,triaxial_compression")
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--scatter-size", type=int, default=1000)
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    out = {"timing": [], "scatter": {}}
    with tempfile.TemporaryDirectory() as store:
        lab = Laboratory(store)
        print(f"{'test':22s} {'spheres':>7s} {'packing s':>9s} {'wall s':>7s} {'YADE scene s':>12s} {'other s':>7s}")
        for n in map(int, a.sizes.split(",")):
            spec = Specimen(n_particles=n)
            t0 = time.perf_counter()
            prepare(spec, lab.store.root, lab.engine)
            t_pack = time.perf_counter() - t0
            for test in a.tests.split(","):
                cond = {"confining_pressure": 5e6} if test.startswith("triaxial") else {}
                r = lab.run(lab.request(test, conditions=cond, specimen=spec))
                row = {"test": test, "n_particles": n, "packing_s": t_pack, "wall_s": r.wall_time_s,
                       "dem_s": r.dem_time_s, "status": r.status}
                out["timing"].append(row)
                print(f"{test:22s} {n:7d} {t_pack:9.1f} {r.wall_time_s:7.1f} {r.dem_time_s:12.1f} "
                      f"{r.wall_time_s - r.dem_time_s:7.1f}")
        vals = {"peak_stress": [], "youngs_modulus": []}
        for s in range(1, a.seeds + 1):
            r = lab.run(lab.request("ucs", specimen=Specimen(n_particles=a.scatter_size, seed=s)))
            for k in vals:
                vals[k].append(r.properties[k])
        for k, v in vals.items():
            m, sd = statistics.mean(v), statistics.stdev(v)
            out["scatter"][k] = {"mean": m, "std": sd, "cv": sd / m, "values": v}
        print(f"\nUCS over {a.seeds} packing seeds at {a.scatter_size} spheres: "
              f"{out['scatter']['peak_stress']['mean'] / 1e6:.2f} MPa ± {100 * out['scatter']['peak_stress']['cv']:.1f} %; "
              f"E {out['scatter']['youngs_modulus']['mean'] / 1e9:.2f} GPa ± {100 * out['scatter']['youngs_modulus']['cv']:.1f} %")
    if a.json:
        json.dump(out, open(a.json, "w"), indent=1)


if __name__ == "__main__":
    main()
