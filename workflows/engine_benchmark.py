"""YADE at full speed?  One run, one machine, side by side, one YADE process at a time:

* the previous scene (``git show REV:yadecal/lab/scenes/lab.py``, run through the ``yade``
  launcher as it was),
* the current scene (python3 with YADE imported as a library, the loop inside YADE),
* a plain YADE script of the same model, specimen and test set-up that runs the same number
  of loading steps in one ``O.run(n, True)`` with no Python in the loop,

on the same run file (same seed, same packing).  For each: wall time, % of a core, µs per
particle-step (whole process, and for the loading phase where it is timed inside), and
whether the previous and the current scene give the same properties.  Also the start-up cost
of a YADE process (launcher vs library import) and, with ``--threads``, one run at ``-j2``
against two ``-j1`` runs at once.  Every figure is printed with the load average it was taken
under (the machine may be shared: compare ratios within one run).  On a loaded machine wall
times measure the contention more than the code; the CPU time per particle-step (the
process's, all threads) is the steadier figure for old vs new vs plain.  ``--repeats N`` runs N
rounds of old/new/plain and keeps the fastest of each (the round least disturbed by the load).
"Same" means the same properties and steps, except how the CohFrictMat cracks split by mode
(scenes/cracks.py; the number of broken bonds is the same).

    python workflows/engine_benchmark.py [--sizes 300,1000,4000] [--tests ucs,triaxial_compression]
                                         [--rev 4885bdd] [--repeats 1] [--threads | --only-threads] [--store DIR] [--json OUT]
"""
import argparse
import json
import os
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

from yadecal.lab import resources
from yadecal.lab.engines.yade import YadeEngine
from yadecal.lab.laboratory import Laboratory, scene_conditions
from yadecal.lab.specimen import Specimen, prepare

REPO = Path(__file__).resolve().parent.parent
SCENES = resources.scene("lab.py").parent

# The same set-up as scenes/lab.py (its own modules), then the loading steps in one O.run.
PLAIN = r'''
import json, os, sys, time
sys.path.insert(0, os.environ["YADECAL_SCENES"])
import lab
from yade.wrapper import O
from compression import walled_test
from run_file import Run
ctx = lab.Scene(Run(sys.argv[1]))
lab.build(ctx)
test, cond = ctx.test, ctx.cond
p = float(cond["confining_pressure"]) if test != "ucs" else 0.0
rate = float(cond["strain_rate"])
triax, walls = walled_test(ctx, p)
triax.max_vel = float(ctx.num["loading_wall_velocity"])
if test == "ucs":
    triax.stressMask = 0
    triax.goal1 = triax.goal3 = 0.0
else:
    triax.stressMask = 5
    triax.goal1 = triax.goal3 = -p
triax.goal2 = -rate
O.run(1, True)
it0, t0, c0 = O.iter, time.perf_counter(), time.process_time()
O.run(int(sys.argv[2]), True)
json.dump({"steps": O.iter - it0, "wall_s": time.perf_counter() - t0, "cpu_s": time.process_time() - c0,
           "n_particles": len(ctx.sphere_ids)}, open(os.path.join(ctx.out_dir, "plain.json"), "w"))
'''


def load():
    return os.getloadavg()[0]


def measure(cmd, env, cwd):
    """Run one process; (wall s, cpu s of the process, load average before, after)."""
    l0 = load()
    t0 = time.perf_counter()
    with open(Path(cwd) / "yade.log", "w") as log:
        proc = subprocess.Popen(cmd, env=env, cwd=cwd, stdout=log, stderr=subprocess.STDOUT)
        _, status, ru = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        raise RuntimeError(f"{cmd[:2]} exited {proc.returncode}; see {cwd}/yade.log")
    return wall, ru.ru_utime + ru.ru_stime, l0, load()


def run_file(lab, test, spec, out: Path) -> Path:
    cond = {"confining_pressure": 5e6} if test.startswith("triaxial") else {}
    req = lab.request(test, conditions=cond, specimen=spec)
    path = prepare(spec, lab.store.root, lab.engine)
    out.mkdir(parents=True, exist_ok=True)
    (out / "run.json").write_text(json.dumps({
        "model": req.model, "material": req.material, "test": req.test,
        "conditions": scene_conditions(req.conditions), "specimen": str(path),
        "numerics": dict(req.numerics, seed=req.seed), "joint": req.joint, "out_dir": str(out)}))
    return out / "run.json"


def copy_run(src: Path, out: Path) -> Path:
    out.mkdir(parents=True, exist_ok=True)
    data = json.loads(src.read_text())
    data["out_dir"] = str(out)
    (out / "run.json").write_text(json.dumps(data))
    return out / "run.json"


def startup(work: Path, repeats: int = 3) -> dict:
    """Wall time of a YADE process that does nothing: the launcher vs the library import."""
    (work / "empty.py").write_text("pass\n")
    lib = YadeEngine()
    launcher = YadeEngine(launcher=True)
    out = {}
    for name, eng, script in (("launcher", launcher, work / "empty.py"),
                              ("library", lib, work / "imports.py")):
        (work / "imports.py").write_text(
            f"import sys; sys.path.insert(0, {str(SCENES)!r}); import guard, lab\n")
        cmd, env = eng.command(script, work / "none.json")
        walls = [measure(cmd, env, work) for _ in range(repeats)]
        out[name] = {"wall_s": statistics.median(w[0] for w in walls),
                     "cpu_s": statistics.median(w[1] for w in walls), "load": walls[-1][3]}
    return out


MODES = ("broken_bonds_tensile", "broken_bonds_shear")


def compare(work: Path, lab, test: str, n: int, old_scene: Path, repeats: int = 1) -> dict:
    """old, new and plain on one run file, ``repeats`` rounds of the three one after the other;
    each variant's figures are those of its fastest round (the least disturbed by the load)."""
    spec = Specimen(n_particles=n)
    new_run = run_file(lab, test, spec, work / f"{test}-{n}" / "new")
    old_run = copy_run(new_run, work / f"{test}-{n}" / "old")
    plain_run = copy_run(new_run, work / f"{test}-{n}" / "plain")
    (plain_run.parent / "plain.py").write_text(PLAIN)
    lib, launcher = YadeEngine(), YadeEngine(launcher=True)
    row = {"test": test, "n": n, "repeats": repeats}
    best = {}

    def keep(name, figures, result):
        rec = dict(zip(("wall_s", "cpu_s", "load0", "load1"), figures))
        best.setdefault(name + "_all", []).append(rec)
        if name not in best or rec["wall_s"] < best[name][0]["wall_s"]:
            best[name] = (rec, result)

    for _ in range(repeats):
        cmd, env = lib.command(resources.scene("lab.py"), new_run)
        figures = measure(cmd, env, new_run.parent)
        keep("new", figures, json.loads((new_run.parent / "result.json").read_text()))
        cmd, env = launcher.command(old_scene, old_run)
        figures = measure(cmd, env, old_run.parent)
        keep("old", figures, json.loads((old_run.parent / "result.json").read_text()))
        steps = [p for p in best["new"][1]["loop_phases"] if p["name"] == "loading"][0]["steps"]
        cmd, env = lib.command(plain_run.parent / "plain.py", plain_run)
        cmd.append(str(steps))
        env["YADECAL_SCENES"] = str(SCENES)
        figures = measure(cmd, env, plain_run.parent)
        keep("plain", figures, json.loads((plain_run.parent / "plain.json").read_text()))
    (row["new"], new), (row["old"], old), (row["plain"], plain) = best["new"], best["old"], best["plain"]
    row["rounds"] = {k: best[k + "_all"] for k in ("old", "new", "plain")}
    loading = [p for p in new["loop_phases"] if p["name"] == "loading"][0]
    n_part, steps = new["n_particles"], new["steps"]
    for k in ("old", "new", "plain"):
        r = row[k]
        r["core_pct"] = 100 * r["cpu_s"] / r["wall_s"]
        r["us_per_particle_step"] = 1e6 * r["wall_s"] / (n_part * steps)
        r["cpu_us_per_particle_step"] = 1e6 * r["cpu_s"] / (n_part * steps)
    row["loading"] = {"steps": loading["steps"],
                      "new_us": 1e6 * loading["wall_s"] / (n_part * loading["steps"]),
                      "new_python_s": loading["python_s"], "new_wall_s": loading["wall_s"],
                      "new_cpu_us": 1e6 * loading["cpu_s"] / (n_part * loading["steps"]),
                      "plain_cpu_us": 1e6 * plain["cpu_s"] / (n_part * plain["steps"]),
                      "plain_us": 1e6 * plain["wall_s"] / (n_part * plain["steps"]),
                      "plain_wall_s": plain["wall_s"], "plain_core_pct": 100 * plain["cpu_s"] / plain["wall_s"]}
    row["n_particles"], row["steps"] = n_part, steps
    # the same run but for the modes of the CohFrictMat cracks (scenes/cracks.py samples the
    # load of a bond only near its limits; tests/test_scene_equivalence.py bounds the change)
    strip = lambda props: {k: v for k, v in props.items() if k not in MODES}   # noqa: E731
    row["same_properties"] = (strip(old["properties"]) == strip(new["properties"]) and old["steps"] == new["steps"]
                              and sum(old["properties"].get(m, 0) for m in MODES)
                              == sum(new["properties"].get(m, 0) for m in MODES))
    row["modes_old_new"] = [[old["properties"].get(m) for m in MODES], [new["properties"].get(m) for m in MODES]]
    row["peak_MPa"] = (new["properties"].get("peak_stress") or 0) / 1e6
    row["setup_s"] = new["dem_time_s"] - sum(p["wall_s"] for p in new["loop_phases"])
    return row


def threads(work: Path, lab, n: int) -> dict:
    """One ucs run at -j2 vs one at -j1 alone (latency) and two -j1 runs of it at the same
    time (throughput)."""
    spec = Specimen(n_particles=n)
    base = run_file(lab, "ucs", spec, work / f"threads-{n}" / "j2")
    cmd, env = YadeEngine(threads=2).command(resources.scene("lab.py"), base)
    j2 = measure(cmd, env, base.parent)
    alone = copy_run(base, work / f"threads-{n}" / "j1-alone")
    cmd, env = YadeEngine(threads=1).command(resources.scene("lab.py"), alone)
    j1 = measure(cmd, env, alone.parent)
    runs = [copy_run(base, work / f"threads-{n}" / f"j1-{k}") for k in (0, 1)]
    l0, t0 = load(), time.perf_counter()
    procs = []
    for r in runs:
        cmd, env = YadeEngine(threads=1).command(resources.scene("lab.py"), r)
        procs.append(subprocess.Popen(cmd, env=env, cwd=r.parent, stdout=subprocess.DEVNULL,
                                      stderr=subprocess.DEVNULL))
    for p in procs:
        p.wait()
    both = time.perf_counter() - t0
    return {"n": n, "j2_wall_s": j2[0], "j2_core_pct": 100 * j2[1] / j2[0], "j2_load": j2[3],
            "j1_wall_s": j1[0], "j1_core_pct": 100 * j1[1] / j1[0], "j1_load": j1[3],
            "two_j1_wall_s": both, "two_j1_load": (l0 + load()) / 2,
            # runs per second: two -j1 at once vs -j2 one after the other
            "two_j1_over_j2_throughput": (2 * j2[0]) / both}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", default="300,1000")
    ap.add_argument("--tests", default="ucs")
    ap.add_argument("--rev", default="4885bdd", help="git revision of the previous scene")
    ap.add_argument("--threads", action="store_true", help="also -j2 vs two -j1 runs")
    ap.add_argument("--only-threads", action="store_true", help="only -j2 vs -j1 (no old/new/plain rounds)")
    ap.add_argument("--repeats", type=int, default=1, help="rounds of old/new/plain; the fastest of each is kept")
    ap.add_argument("--store", default=None, help="run store (packings are reused from it)")
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    work = Path(tempfile.mkdtemp(prefix="engine-bench-"))
    old_scene = work / "old_lab.py"
    old_scene.write_text(subprocess.run(["git", "-C", str(REPO), "show", f"{a.rev}:yadecal/lab/scenes/lab.py"],
                                        check=True, capture_output=True, text=True).stdout)
    lab = Laboratory(a.store or work / "store")
    for n in map(int, a.sizes.split(",")):
        prepare(Specimen(n_particles=n), lab.store.root, lab.engine)      # packings outside the timing
    out = {"startup": startup(work), "runs": [], "threads": []}
    s = out["startup"]
    print(f"start-up of a YADE process that does nothing: launcher {s['launcher']['wall_s']:.2f} s, "
          f"library import {s['library']['wall_s']:.2f} s (load {s['library']['load']:.1f})")
    print(f"{'test':21s} {'n':>5s} {'steps':>6s} | {'wall s old/new/plain':>21s} | {'% core old/new/plain':>20s} | "
          f"{'µs/particle-step old/new/plain':>30s} | {'loading µs new/plain':>20s} | same | load")
    for test in ([] if a.only_threads else a.tests.split(",")):
        for n in map(int, a.sizes.split(",")):
            r = compare(work, lab, test, n, old_scene, a.repeats)
            out["runs"].append(r)
            o, w, p, ld = r["old"], r["new"], r["plain"], r["loading"]
            print(f"{test:21s} {r['n_particles']:5d} {r['steps']:6d} | {o['wall_s']:6.1f} {w['wall_s']:6.1f} {p['wall_s']:6.1f}  | "
                  f"{o['core_pct']:5.0f} {w['core_pct']:5.0f} {p['core_pct']:5.0f}     | "
                  f"{o['us_per_particle_step']:8.3f} {w['us_per_particle_step']:8.3f} {p['us_per_particle_step']:8.3f}    | "
                  f"{ld['new_us']:8.3f} {ld['plain_us']:8.3f}   | {'yes' if r['same_properties'] else 'NO '}  | "
                  f"{o['load0']:.1f}-{p['load1']:.1f}", flush=True)
            print(f"{'':21s} loading phase: new/plain wall {ld['new_wall_s'] / ld['plain_wall_s']:.2f}x, "
                  f"CPU µs/particle-step {ld['new_cpu_us']:.3f}/{ld['plain_cpu_us']:.3f} = "
                  f"{ld['new_cpu_us'] / ld['plain_cpu_us']:.2f}x (Python in ticks {ld['new_python_s']:.2f} s of "
                  f"{ld['new_wall_s']:.2f} s); set-up {r['setup_s']:.2f} s", flush=True)
            print(f"{'':21s} whole process CPU µs/particle-step old/new/plain {o['cpu_us_per_particle_step']:.3f}/"
                  f"{w['cpu_us_per_particle_step']:.3f}/{p['cpu_us_per_particle_step']:.3f}; wall new/old "
                  f"{w['wall_s'] / o['wall_s']:.2f}x; whole process wall new/plain {w['wall_s'] / p['wall_s']:.2f}x; "
                  f"crack modes (tensile, shear) old {r['modes_old_new'][0]} new {r['modes_old_new'][1]}", flush=True)
    if a.threads or a.only_threads:
        for n in map(int, a.sizes.split(",")):
            t = threads(work, lab, n)
            out["threads"].append(t)
            print(f"threads, ucs {n} spheres: one -j2 run {t['j2_wall_s']:.1f} s ({t['j2_core_pct']:.0f} % of a core, "
                  f"load {t['j2_load']:.1f}); one -j1 run alone {t['j1_wall_s']:.1f} s ({t['j1_core_pct']:.0f} %, "
                  f"load {t['j1_load']:.1f}); -j1 / -j2 latency {t['j1_wall_s'] / t['j2_wall_s']:.2f}; two -j1 runs at once {t['two_j1_wall_s']:.1f} s (load {t['two_j1_load']:.1f}); "
                  f"throughput two -j1 / -j2 = {t['two_j1_over_j2_throughput']:.2f}", flush=True)
    print(f"(work files in {work})")
    if a.json:
        json.dump(out, open(a.json, "w"), indent=1)


if __name__ == "__main__":
    main()
