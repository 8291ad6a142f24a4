"""This checkout against an earlier commit, side by side in one run on one machine: the demo
calibration and the tests both commits have.

    python workflows/speed_vs_base.py [--base-rev 0a806b3] [--base DIR] [--what demo,suite]
                                      [--demo-defaults own|same] [--particles 300] [--budget 40] [--tests FILE,FILE] [--json OUT]

* The base is a git worktree of ``--base-rev`` with its own ``.venv`` (made here when missing,
  in ``--base``: a venv that reads the dependencies this checkout's venv reads, plus
  ``pip install -e . --no-deps``), so each commit runs its own code.
* ``demo``: what ``bash setup.sh demo`` runs (``yadecal calibrate`` on the red sandstone of
  yadecal/data), with ``--workers 1`` (one YADE process at a time), each in a fresh run store:
  wall time, CPU of the whole process tree, number of DEM runs and wall time per DEM run (the
  commits' calibration loops may choose different numbers of runs).  ``--demo-defaults own``
  (the default) gives each commit the ``--particles`` and ``--budget`` defaults of its own
  ``workflows/calibrate_red_sandstone.py`` (the job ``bash setup.sh demo`` runs on it; only
  the workers are forced to 1, 0a806b3's default was 2); ``--demo-defaults same`` gives both
  ``--particles`` and ``--budget`` (the same job on both).
* ``suite``: the test ids both commits collect (``--tests`` narrows them to some files), run
  serially (``-n 0``) by each commit's own pytest and code.
The base runs first, then this checkout; each figure is printed with the load average before
and after (on a shared machine the ratios of one run are what counts).
"""
import argparse
import json
import os
import re
import subprocess
import sys
import sysconfig
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent.parent


def load() -> float:
    return os.getloadavg()[0]


def timed(cmd, cwd, log: Path, env=None) -> dict:
    """Run a command; wall s, CPU s of it and its children, exit code, load before/after."""
    l0, t0 = load(), time.perf_counter()
    with open(log, "w") as fh:
        proc = subprocess.Popen(cmd, cwd=cwd, stdout=fh, stderr=subprocess.STDOUT, env=env)
        _, status, ru = os.wait4(proc.pid, 0)
    return {"wall_s": time.perf_counter() - t0, "cpu_s": ru.ru_utime + ru.ru_stime,
            "returncode": os.waitstatus_to_exitcode(status), "load0": l0, "load1": load(), "log": str(log)}


def dependency_folder() -> str:
    """Where this checkout's venv finds its dependencies (its deps.pth, or its site-packages)."""
    site = Path(sysconfig.get_paths()["purelib"])
    pth = site / "deps.pth"
    return pth.read_text().strip().splitlines()[0] if pth.exists() else str(site)


def base_tree(rev: str, where: Path) -> Path:
    if not (where / ".venv" / "bin" / "python").exists():
        if not where.exists():
            subprocess.run(["git", "-C", str(HERE), "worktree", "add", "--detach", str(where), rev], check=True)
        subprocess.run([sys.executable, "-m", "venv", str(where / ".venv")], check=True)
        site = subprocess.run([str(where / ".venv/bin/python"), "-c",
                               "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                              check=True, capture_output=True, text=True).stdout.strip()
        Path(site, "deps.pth").write_text(dependency_folder() + "\n")
        subprocess.run([str(where / ".venv/bin/pip"), "install", "-q", "-e", ".", "--no-deps"], cwd=where, check=True)
    def commit(tree, rev):
        return subprocess.run(["git", "-C", str(tree), "rev-parse", f"{rev}^{{commit}}"],
                              capture_output=True, text=True).stdout.strip()
    if commit(where, "HEAD") != commit(HERE, rev):
        raise SystemExit(f"{where} is not a checkout of {rev}")
    return where


def store_runs(store: Path) -> dict:
    """DEM runs in a run store: how many, how many ok, their summed in-scene time."""
    results = [json.loads(p.read_text()) for p in Path(store).glob("runs/*/*/result.json")]
    return {"dem_runs": len(results), "ok": sum(r.get("status") == "ok" for r in results),
            "dem_time_s": sum(r.get("dem_time_s", 0.0) for r in results)}


def demo_defaults(tree: Path) -> dict:
    """--particles and --budget defaults of a commit's demo script (what `setup.sh demo` runs)."""
    text = (tree / "workflows/calibrate_red_sandstone.py").read_text()
    out = {}
    for name in ("particles", "budget"):
        m = re.search(r'add_argument\("--%s",[^)]*default=(\d+)' % name, text)
        if not m:
            raise SystemExit(f"{tree}: no --{name} default in workflows/calibrate_red_sandstone.py")
        out[name] = int(m.group(1))
    return out


def demo(trees: dict, work: Path, particles: int | None, budget: int | None) -> dict:
    """particles/budget None: each commit's own demo defaults."""
    out = {}
    for name, tree in trees.items():
        d = work / f"demo-{name}"
        d.mkdir()
        own = demo_defaults(tree)
        n, b = particles or own["particles"], budget or own["budget"]
        cmd = [str(tree / ".venv/bin/yadecal"), "calibrate", "--measurements",
               str(tree / "yadecal/data/red_sandstone.csv"), "--particles", str(n),
               "--budget", str(b), "--workers", "1", "--out", str(d / "out"), "--store", str(d / "store")]
        r = timed(cmd, tree, d / "log.txt")
        r.update(store_runs(d / "store"), particles=n, budget=b)
        r["wall_per_dem_run_s"] = r["wall_s"] / max(r["dem_runs"], 1)
        out[name] = r
        print(f"demo {name:5s} ({n} spheres, budget {b}): {r['wall_s']:7.1f} s wall, {100 * r['cpu_s'] / r['wall_s']:3.0f} % of a core, "
              f"{r['dem_runs']} DEM runs ({r['ok']} ok), {r['wall_per_dem_run_s']:.1f} s wall per run, "
              f"exit {r['returncode']}, load {r['load0']:.1f}-{r['load1']:.1f}", flush=True)
    return out


def collect(tree: Path, files) -> set:
    cmd = [str(tree / ".venv/bin/python"), "-m", "pytest", "--collect-only", "-q", "-p", "no:cacheprovider",
           "-o", "addopts="] + (list(files) or ["tests"])
    text = subprocess.run(cmd, cwd=tree, capture_output=True, text=True).stdout
    return {line.strip() for line in text.splitlines() if "::" in line}


def suite(trees: dict, work: Path, files) -> dict:
    common = set.intersection(*(collect(t, [f for f in files if (t / f).exists()]) for t in trees.values()))
    if not common:
        raise SystemExit("no test is collected by both commits")
    ids = sorted(common)
    out = {"common_tests": len(ids)}
    print(f"suite: {len(ids)} tests collected by both commits" + (f" in {', '.join(files)}" if files else ""),
          flush=True)
    for name, tree in trees.items():
        cmd = [str(tree / ".venv/bin/python"), "-m", "pytest", "-q", "-p", "no:cacheprovider",
               "-o", "addopts=", "-n", "0", "--durations", "25"] + ids
        r = timed(cmd, tree, work / f"suite-{name}.txt")
        tail = [line for line in Path(r["log"]).read_text(errors="replace").strip().splitlines()
                if " in " in line and ("passed" in line or "failed" in line)][-1:]
        r["summary"] = tail[0] if tail else ""
        out[name] = r
        print(f"suite {name:5s}: {r['wall_s']:7.1f} s wall, {100 * r['cpu_s'] / r['wall_s']:3.0f} % of a core, "
              f"{r['summary']}, load {r['load0']:.1f}-{r['load1']:.1f}", flush=True)
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--base-rev", default="0a806b3", help="the commit before the engine-speed work")
    ap.add_argument("--base", default=None, help="its worktree (default: beside this checkout)")
    ap.add_argument("--what", default="demo,suite")
    ap.add_argument("--demo-defaults", choices=["own", "same"], default="own")
    ap.add_argument("--particles", type=int, default=300, help="demo with --demo-defaults same")
    ap.add_argument("--budget", type=int, default=40, help="demo with --demo-defaults same")
    ap.add_argument("--tests", default="", help="comma-separated test files (default: every common test)")
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    base = base_tree(a.base_rev, Path(a.base or HERE.parent / f"{HERE.name}-base").resolve())
    head = subprocess.run(["git", "-C", str(HERE), "rev-parse", "--short", "HEAD"], capture_output=True,
                          text=True).stdout.strip()
    trees = {"base": base, "head": HERE}
    print(f"base = {a.base_rev} ({base}), head = {head} (+ working tree) ({HERE}); {os.cpu_count()} CPUs; "
          f"uptime: {subprocess.run(['uptime'], capture_output=True, text=True).stdout.strip()}", flush=True)
    work = Path(tempfile.mkdtemp(prefix="speed-vs-base-"))
    out = {"base_rev": a.base_rev, "head": head}
    files = [f for f in a.tests.split(",") if f]
    for what in a.what.split(","):
        if what == "demo":
            same = a.demo_defaults == "same"
            out[what] = demo(trees, work, a.particles if same else None, a.budget if same else None)
        else:
            out[what] = suite(trees, work, files)
        b, h = out[what]["base"], out[what]["head"]
        print(f"{what}: head / base wall {h['wall_s'] / b['wall_s']:.2f}x "
              f"({b['wall_s'] / h['wall_s']:.2f}x faster)" + (
                  f"; per DEM run {h['wall_per_dem_run_s'] / b['wall_per_dem_run_s']:.2f}x" if what == "demo" else ""),
              flush=True)
    print(f"(logs in {work}; uptime: {subprocess.run(['uptime'], capture_output=True, text=True).stdout.strip()})")
    if a.json:
        Path(a.json).write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
