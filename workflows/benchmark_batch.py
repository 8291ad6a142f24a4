"""Batch benchmark, measured side by side in one run (run it on an otherwise idle machine):
orchestration overhead as a fraction of DEM time, speed-up of 2 local workers over 1, and the
time of a fully cached re-run; with --persistent also the same batches through long-lived YADE
workers (YadeEngine(persistent=True), the default: start-up paid once per worker, not per run)
against one YADE process per run (persistent=False).

    python workflows/benchmark_batch.py [--particles 300] [--runs 6] [--persistent] [--workers 1,2]
                                        [--only-persistent] [--json OUT]

Orchestration + start-up = (sum of the runs' wall times seen by the orchestrator - sum of
their in-scene times) / sum of the in-scene times.  With persistent workers the first run of a
fresh worker also pays YADE's start-up; "warm" leaves that run out (the overhead of every later
run of a batch, or of every run once a worker is up).
"""
import argparse
import json
import os
import tempfile
import time

from yadecal.lab.engines.yade import YadeEngine
from yadecal.lab.laboratory import Laboratory
from yadecal.lab.specimen import Specimen, prepare


def batch(lab, n, particles, tag):
    spec = Specimen(n_particles=particles)
    return [lab.request("ucs", material={"bond_tensile_strength": 20e6 + 1e5 * k + tag,
                                         "bond_shear_strength": 20e6 + 1e5 * k + tag}, specimen=spec)
            for k in range(n)]


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--particles", type=int, default=300)
    ap.add_argument("--runs", type=int, default=6)
    ap.add_argument("--persistent", action="store_true", help="also through long-lived YADE workers")
    ap.add_argument("--workers", default="1,2", help="worker counts to measure (one YADE process each)")
    ap.add_argument("--only-persistent", action="store_true", help="skip the one-process-per-run batches")
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    counts = [int(w) for w in a.workers.split(",")]
    with tempfile.TemporaryDirectory() as store:
        lab = Laboratory(store, YadeEngine(persistent=False))
        prepare(Specimen(n_particles=a.particles), lab.store.root, lab.engine)   # packing outside the timing
        out = {}
        if a.persistent:
            plab = Laboratory(lab.store, YadeEngine(persistent=True))
            for workers, tag in ((1, 3), (2, 4)):
                if workers not in counts:
                    continue
                from yadecal.lab.engines.yade import end_idle_workers
                end_idle_workers()                    # every batch starts its own workers
                reqs = batch(plab, a.runs, a.particles, tag)
                t0 = time.perf_counter()
                res = plab.run_many(reqs, workers=workers, progress=False)
                wall = time.perf_counter() - t0
                assert all(r.ok for r in res), [r.message for r in res if not r.ok]
                dem = sum(r.dem_time_s for r in res)
                run_wall = sum(r.wall_time_s for r in res)
                warm = res[workers:]                  # the first run of each worker paid its start-up
                warm_dem = sum(r.dem_time_s for r in warm)
                out[f"persistent-{workers}"] = {"batch_wall_s": wall, "sum_dem_time_s": dem,
                                                "sum_run_wall_s": run_wall,
                                                "overhead_fraction": (run_wall - dem) / dem,
                                                "warm_overhead_fraction": (sum(r.wall_time_s for r in warm) - warm_dem)
                                                / warm_dem if warm else None,
                                                "per_run_overhead_s": [r.wall_time_s - r.dem_time_s for r in res]}
        for workers, tag in ((1, 1), (2, 2)):
            if workers not in counts or a.only_persistent:
                continue
            reqs = batch(lab, a.runs, a.particles, tag)
            t0 = time.perf_counter()
            res = lab.run_many(reqs, workers=workers, progress=False)
            wall = time.perf_counter() - t0
            assert all(r.ok for r in res), [r.message for r in res if not r.ok]
            dem = sum(r.dem_time_s for r in res)
            run_wall = sum(r.wall_time_s for r in res)
            out[workers] = {"batch_wall_s": wall, "sum_dem_time_s": dem, "sum_run_wall_s": run_wall,
                            "overhead_fraction": (run_wall - dem) / dem}
        tag = 3 if a.only_persistent else (1 if 1 in counts else 2)
        reqs = batch(lab, a.runs, a.particles, tag)
        t0 = time.perf_counter()
        res = lab.run_many(reqs, workers=max(counts), progress=False)
        cached_wall = time.perf_counter() - t0
        assert all(r.cached for r in res)
    speedup = out[1]["batch_wall_s"] / out[2]["batch_wall_s"] if 1 in out and 2 in out else None
    print(f"{a.runs} UCS runs of {a.particles} spheres (load average {os.getloadavg()[0]:.1f} at the end)")
    for w in out:
        o = out[w]
        print(f"  {w} worker(s): batch {o['batch_wall_s']:.1f} s; YADE scene time {o['sum_dem_time_s']:.1f} s; "
              f"orchestration + YADE start-up {100 * o['overhead_fraction']:.1f} % of the scene time"
              + (f" (warm workers {100 * o['warm_overhead_fraction']:.1f} %; per run "
                 + ", ".join(f"{x:.2f}" for x in o["per_run_overhead_s"]) + " s)"
                 if o.get("warm_overhead_fraction") is not None else ""))
    if speedup:
        print(f"  speed-up 2 workers vs 1: {speedup:.2f}x")
    print(f"  fully cached re-run of the batch: {cached_wall:.3f} s")
    if a.json:
        json.dump({"workers": {str(k): v for k, v in out.items()}, "speedup": speedup, "cached_rerun_s": cached_wall}, open(a.json, "w"), indent=1)


if __name__ == "__main__":
    main()
