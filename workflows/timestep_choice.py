"""How far can the time step and the loading rate go before the results move?  One batch, one
machine, side by side: the same specimens (same packing seeds) run as UCS, direct tension and a
triaxial compression at ``--confining`` over a grid of ``timestep_safety`` (fraction of
``PWaveTimeStep()``) x ``strain_rate``, plus a density-scaled check and, with
``--confining-velocities``, faster isotropic confinement.

    python workflows/timestep_choice.py [--particles 500] [--seeds 1,2,3]
        [--safeties 0.3,0.5,0.7,0.9] [--rates 0.4,0.8,1.6,3.2] [--tests ucs,direct_tension,triaxial_compression]
        [--confining 10e6] [--density-factor 4] [--confining-velocities 0.02,0.05] [--store DIR] [--json OUT]

Printed per (safety, rate), as means over the seeds of the per-seed change against the
reference point (the smallest safety, the slowest rate, the same seed): UCS peak, E, nu,
tensile strength, triaxial deviatoric peak, and wall time.  Then the quasi-static check: for
each point, how much halving the rate moves each peak (same seed, same safety), worst seed.

Density scaling: with Cundall's local damping (a force-proportional damping with no time scale
of its own), scaling every mass by f scales PWaveTimeStep by sqrt(f); a platen moving at the
same strain rate then moves sqrt(f) times farther per step, and each step's velocity change
F dt / m shrinks by sqrt(f) so each step's displacement change F dt^2 / m is unchanged: the
sequence of positions, step by step, is that of the unscaled specimen loaded sqrt(f) times
faster.  ``--density-factor f`` runs the reference-safety point at density x f and rate r and
prints it beside density x 1 at rate r sqrt(f) (a rate of the grid when f = 4).  The
triaxial's servo speed limits are in m/s, not per step, so there the two differ slightly.
"""
import argparse
import json
import math
import os
import statistics
import subprocess
import time

from yadecal.lab.laboratory import Laboratory
from yadecal.lab.parameters import MATERIAL, NUMERICS
from yadecal.lab.specimen import Specimen

QUANTITIES = {  # name -> (test, property, scale, unit)
    "ucs": ("ucs", "peak_stress", 1e6, "MPa"),
    "E": ("ucs", "youngs_modulus", 1e9, "GPa"),
    "nu": ("ucs", "poissons_ratio", 1.0, "-"),
    "T": ("direct_tension", "tensile_strength", 1e6, "MPa"),
    "triax": ("triaxial_compression", "deviatoric_peak", 1e6, "MPa"),
}
PEAKS = ("ucs", "T", "triax")


def uptime():
    return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()


def result_file(lab, res):
    path = lab.store.run_dir(res.key) / "result.json"
    return json.loads(path.read_text()) if path.exists() else {}


def broken_at_first_point(lab, res):
    """Bonds broken by the first recorded point of the loading (after any confinement)."""
    path = lab.store.run_dir(res.key) / "curve.csv"
    if not path.exists():
        return None
    lines = path.read_text().splitlines()
    if len(lines) < 2:
        return None
    row = dict(zip(lines[0].split(","), map(float, lines[1].split(","))))
    return int(row.get("broken_bonds_tensile", 0) + row.get("broken_bonds_shear", 0))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--particles", type=int, default=500)
    ap.add_argument("--seeds", default="1,2,3")
    ap.add_argument("--safeties", default="0.3,0.5,0.7,0.9")
    ap.add_argument("--rates", default="0.4,0.8,1.6,3.2")
    ap.add_argument("--tests", default="ucs,direct_tension,triaxial_compression")
    ap.add_argument("--confining", type=float, default=10e6)
    ap.add_argument("--density-factor", type=float, default=4.0, help="0: no density check")
    ap.add_argument("--confining-velocities", default="",
                    help="m/s: triaxials confined at other wall speeds, at safety 0.5 (else the smallest) "
                         "and the slowest rate")
    ap.add_argument("--material", default="{}",
                    help='JSON micro-parameters for every run, e.g. a corner of the calibration ranges '
                         '\'{"stiffness_ratio": 1, "rolling_stiffness": 2, "rolling_strength": 0.5}\'')
    ap.add_argument("--store", default=None)
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    seeds = [int(s) for s in a.seeds.split(",")]
    safeties = [float(s) for s in a.safeties.split(",")]
    rates = sorted(float(r) for r in a.rates.split(","))
    tests = a.tests.split(",")
    lab = Laboratory(a.store)
    material = json.loads(a.material)
    print(f"{a.particles} spheres, seeds {seeds}, material {material or 'defaults'}; {os.cpu_count()} CPUs; {uptime()}", flush=True)

    base_material = material

    def request(test, seed, safety, rate, material=None, numerics=None):
        cond = {"strain_rate": rate}
        if test == "triaxial_compression":
            cond["confining_pressure"] = a.confining
        return lab.request(test, material=dict(base_material, **(material or {})), conditions=cond,
                           specimen=Specimen(n_particles=a.particles, seed=seed),
                           numerics=dict(numerics or {}, timestep_safety=safety))

    points = [(s, r) for s in safeties for r in rates]
    ref_s = 0.5 if 0.5 in safeties else safeties[0]      # density and confinement checks run here
    reqs, tags = [], []
    for seed in seeds:           # by seed first: each packing is made once, up front
        for s, r in points:
            for t in tests:
                reqs.append(request(t, seed, s, r))
                tags.append(("grid", t, seed, s, r))
        if a.density_factor:
            for t in tests:
                reqs.append(request(t, seed, ref_s, rates[0],
                                    material={"density": material.get("density", MATERIAL["density"].default) * a.density_factor}))
                tags.append(("density", t, seed, None, rates[0]))
        for v in [float(x) for x in a.confining_velocities.split(",") if x]:
            if "triaxial_compression" in tests:
                reqs.append(request("triaxial_compression", seed, ref_s, rates[0],
                                    numerics={"confining_wall_velocity": v}))
                tags.append(("confine", "triaxial_compression", seed, v, rates[0]))
    t0 = time.perf_counter()
    results = lab.run_many(reqs, workers=1)
    print(f"{len(reqs)} runs in {time.perf_counter() - t0:.0f} s; {uptime()}", flush=True)

    runs = {}
    for tag, res in zip(tags, results):
        info = result_file(lab, res)
        phases = {p["name"]: p for p in info.get("loop_phases", [])}
        runs[tag] = {"status": res.status, "message": res.message, "properties": res.properties,
                     "wall_s": res.wall_time_s, "dem_s": res.dem_time_s, "steps": info.get("steps"),
                     "confining_wall_s": phases.get("confining", {}).get("wall_s"),
                     "confining_steps": phases.get("confining", {}).get("steps"),
                     "loading_wall_s": phases.get("loading", {}).get("wall_s"),
                     "n_bonds": info.get("n_bonds"), "broken_at_first_point": broken_at_first_point(lab, res)}
        if res.status != "ok":
            print(f"FAILED {tag}: {res.message}")

    def value(tag, q):
        test, prop, scale, _ = QUANTITIES[q]
        run = runs.get((tag[0], test) + tag[2:])
        v = run and run["status"] == "ok" and run["properties"].get(prop)
        return v / scale if isinstance(v, (int, float)) and math.isfinite(v) else None

    def change(v, ref):
        return None if v is None or ref in (None, 0) else 100 * (v / ref - 1)

    quantities = [q for q in QUANTITIES if QUANTITIES[q][0] in tests]
    ref_point = (safeties[0], rates[0])
    table = []
    head = "".join(f"{q + ' %':>9s}" for q in quantities)
    print(f"\nchange against safety {ref_point[0]}, rate {ref_point[1]} /s (same seed; mean over seeds, "
          f"max |change| in brackets) and wall time per run (s, mean over seeds)")
    print(f"{'safety':>6s} {'rate':>5s}{head}" + "".join(f"{'wall ' + t[:6]:>12s}" for t in tests))
    for s, r in points:
        row = {"timestep_safety": s, "strain_rate": r, "change_pct": {}, "worst_pct": {}, "wall_s": {}}
        cells = []
        for q in quantities:
            ch = [change(value(("grid", None, seed, s, r), q), value(("grid", None, seed) + ref_point, q))
                  for seed in seeds]
            ch = [c for c in ch if c is not None]
            row["change_pct"][q] = statistics.mean(ch) if ch else None
            row["worst_pct"][q] = max(ch, key=abs) if ch else None
            cells.append(f"{row['change_pct'][q]:+5.1f}({abs(row['worst_pct'][q]):3.1f})" if ch else f"{'-':>9s}")
        for t in tests:
            w = [runs[("grid", t, seed, s, r)]["wall_s"] for seed in seeds]
            row["wall_s"][t] = statistics.mean(w)
        print(f"{s:6.2f} {r:5.2f}" + "".join(f"{c:>9s}" for c in cells)
              + "".join(f"{row['wall_s'][t]:12.1f}" for t in tests))
        table.append(row)

    print("\nquasi-static check: change of each peak when the rate is halved (same seed, same safety), "
          "worst seed, %")
    print(f"{'safety':>6s} {'rate':>5s}" + "".join(f"{q:>8s}" for q in quantities if q in PEAKS + ('E', 'nu')))
    for row in table:
        s, r = row["timestep_safety"], row["strain_rate"]
        if r / 2 not in rates:
            continue
        row["halving_pct"] = {}
        cells = []
        for q in quantities:
            ch = [change(value(("grid", None, seed, s, r / 2), q), value(("grid", None, seed, s, r), q))
                  for seed in seeds]
            ch = [c for c in ch if c is not None]
            row["halving_pct"][q] = max(ch, key=abs) if ch else None
            cells.append(f"{row['halving_pct'][q]:+8.1f}" if ch else f"{'-':>8s}")
        print(f"{s:6.2f} {r:5.2f}" + "".join(cells))

    out = {"particles": a.particles, "seeds": seeds, "table": table, "runs": {repr(k): v for k, v in runs.items()}}
    if a.density_factor:
        f, r = a.density_factor, rates[0]
        s = ref_s
        print(f"\ndensity x {f:g} at rate {r} /s against density x 1 at rate {r * math.sqrt(f):g} /s "
              f"(safety {s}): same seed, % difference; steps")
        out["density"] = []
        for seed in seeds:
            for t in tests:
                d = runs[("density", t, seed, None, r)]
                g = runs.get(("grid", t, seed, s, r * math.sqrt(f)))
                if not g:
                    continue
                qs = [q for q in quantities if QUANTITIES[q][0] == t]
                diffs = {q: change(value(("density", None, seed, None, r), q),
                                   value(("grid", None, seed, s, r * math.sqrt(f)), q)) for q in qs}
                out["density"].append({"seed": seed, "test": t, "diff_pct": diffs,
                                       "steps": [d["steps"], g["steps"]]})
                print(f"  seed {seed} {t:22s} " + "  ".join(
                    f"{q} {v:+.3f}%" if v is not None else f"{q} -" for q, v in diffs.items())
                    + f"   steps {d['steps']} vs {g['steps']}")
    conf = [k for k in runs if k[0] == "confine"]
    if "triaxial_compression" in tests:
        print(f"\ntriaxial confinement (safety {ref_s}, slowest rate): confining share of the wall, bonds broken by "
              "the first recorded point, sigma3 at the peak, deviatoric peak")
        base_v = NUMERICS["confining_wall_velocity"].default
        for seed in seeds:
            for v, key in [(base_v, ("grid", "triaxial_compression", seed, ref_s, rates[0]))] + \
                          [(k[3], k) for k in conf if k[2] == seed]:
                run = runs.get(key)
                if not run or run["status"] != "ok":
                    continue
                p = run["properties"]
                share = (run["confining_wall_s"] or 0) / run["wall_s"]
                print(f"  seed {seed} max_vel {v:6.3f} m/s: confining {run['confining_steps']} steps, "
                      f"{run['confining_wall_s'] or 0:5.1f} s of {run['wall_s']:5.1f} s ({100 * share:3.0f} %), "
                      f"{run['broken_at_first_point']}/{run['n_bonds']} bonds broken, "
                      f"sigma3 {p['confining_pressure'] / 1e6:6.2f} MPa, q_peak {p['deviatoric_peak'] / 1e6:7.2f} MPa")
    print(f"\n{uptime()}")
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(out, fh, indent=1)


if __name__ == "__main__":
    main()
