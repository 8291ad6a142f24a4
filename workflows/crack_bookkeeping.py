"""The CohFrictMat crack bookkeeping of this scene against the previous one (every intact bond
looked up and its load read at every sample), both watching ONE run side by side (they only
read the simulation), so that their counts, modes and Python time compare on the same cracks.

    python workflows/crack_bookkeeping.py [--sizes 1000] [--tests ucs,triaxial_compression]
                                          [--rev c2e8bea] [--full 10] [--near 0.3] [--store DIR]

``--rev``: the commit whose scenes/cracks.py is the previous bookkeeping; ``--full`` and
``--near`` override scenes/cracks.py's FULL_SAMPLE_EVERY and NEAR_LIMIT for the run.
Prints, per run: samples, samples where the broken-bond counts differ (must be 0), cracks,
cracks whose mode differs, the modes, and the seconds each bookkeeping took.
"""
import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import engine_benchmark as eb  # noqa: E402  (run files made as the engine benchmark makes them)

from yadecal.lab import resources  # noqa: E402
from yadecal.lab.engines.yade import YadeEngine  # noqa: E402
from yadecal.lab.laboratory import Laboratory  # noqa: E402
from yadecal.lab.specimen import Specimen  # noqa: E402

DRIVER = r'''
import json, os, sys, time
sys.path.insert(0, os.environ["YADECAL_SCENES"])
sys.path.insert(0, os.path.dirname(os.path.abspath(sys.argv[0])))
import lab, cracks, cracks_previous
cracks.FULL_SAMPLE_EVERY = int(os.environ["FULL"])
cracks.NEAR_LIMIT = float(os.environ["NEAR"])
stats = {"previous_s": 0.0, "current_s": 0.0, "samples": 0, "count_mismatch": 0}


class Both:
    """The scene's CrackCounter: the current one, with the previous one beside it."""
    def __init__(self, ctx):
        self.new = cracks.CrackCounter(ctx)
        self.old = cracks_previous.CrackCounter(ctx)

    def __getattr__(self, k):
        return getattr(self.new, k)

    @property
    def broken(self):
        return self.new.broken

    def update(self, it, n):
        t0 = time.perf_counter()
        self.old.update(it, n)
        t1 = time.perf_counter()
        self.new.update(it, n)
        stats["previous_s"] += t1 - t0
        stats["current_s"] += time.perf_counter() - t1
        stats["samples"] += 1
        stats["count_mismatch"] += (self.old.tensile + self.old.shear) != self.new.broken

    def write(self, path, rows):
        self.new.write(path, rows)
        eo, en = sorted(self.old.events), sorted(self.new.events)
        stats.update(modes_previous=[self.old.tensile, self.old.shear], modes_current=[self.new.tensile, self.new.shear],
                     same_places=[e[:4] for e in eo] == [e[:4] for e in en], cracks=len(eo),
                     mode_differs=sum(a[4] != b[4] for a, b in zip(eo, en)))
        json.dump(stats, open(os.path.join(os.path.dirname(path), "bookkeeping.json"), "w"))


lab.CrackCounter = Both
lab.main(sys.argv[1])
'''


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", default="1000")
    ap.add_argument("--tests", default="ucs,triaxial_compression")
    ap.add_argument("--rev", default="c2e8bea", help="commit of the previous scenes/cracks.py")
    ap.add_argument("--full", type=int, default=None)
    ap.add_argument("--near", type=float, default=None)
    ap.add_argument("--store", default=None)
    a = ap.parse_args()
    work = Path(tempfile.mkdtemp(prefix="crack-bookkeeping-"))
    (work / "cracks_previous.py").write_text(subprocess.run(
        ["git", "-C", str(eb.REPO), "show", f"{a.rev}:yadecal/lab/scenes/cracks.py"],
        check=True, capture_output=True, text=True).stdout)
    (work / "driver.py").write_text(DRIVER)
    scenes = resources.scene("lab.py").parent
    sys.path.insert(0, str(scenes))
    defaults = {}
    for line in (scenes / "cracks.py").read_text().splitlines():    # the scene's own values
        if line.startswith(("FULL_SAMPLE_EVERY", "NEAR_LIMIT")):
            name, value = line.split("=")
            defaults[name.strip()] = value.strip()
    full = a.full if a.full is not None else int(defaults["FULL_SAMPLE_EVERY"])
    near = a.near if a.near is not None else float(defaults["NEAR_LIMIT"])
    lab = Laboratory(a.store or work / "store")
    print(f"full sample every {full} samples, near limit {near}; previous bookkeeping from {a.rev}")
    for test in a.tests.split(","):
        for n in map(int, a.sizes.split(",")):
            run = eb.run_file(lab, test, Specimen(n_particles=n), work / f"{test}-{n}")
            cmd, env = YadeEngine().command(work / "driver.py", run)
            env.update(YADECAL_SCENES=str(scenes), FULL=str(full), NEAR=str(near))
            wall, _, l0, l1 = eb.measure(cmd, env, run.parent)
            s = json.loads((run.parent / "bookkeeping.json").read_text())
            print(f"{test} {n} spheres: {s['samples']} samples, counts differ at {s['count_mismatch']}; "
                  f"{s['cracks']} cracks at the same places: {s['same_places']}; mode differs for "
                  f"{s['mode_differs']}; (tensile, shear) previous {s['modes_previous']} current "
                  f"{s['modes_current']}; bookkeeping {s['previous_s']:.2f} s previous, {s['current_s']:.2f} s "
                  f"current ({s['previous_s'] / max(s['current_s'], 1e-9):.1f}x); load {l0:.1f}-{l1:.1f}", flush=True)


if __name__ == "__main__":
    main()
