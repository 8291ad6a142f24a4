"""The main job: calibrate the red sandstone of 000_eedc88b12caea1c7.txt (UCS 102.61 MPa,
E 20.78 GPa, nu 0.258) on YADE, end to end, on a small specimen, and print where the
report is.  `bash setup.sh demo` runs this.

    python workflows/calibrate_red_sandstone.py [--particles 300] [--out out/red_sandstone] [--store DIR]

Full-size version: --particles 2000 (or more) and a budget to match, e.g.
    .venv/bin/yadecal calibrate --measurements yadecal/data/red_sandstone.csv --particles 2000 --out out/rs2000
"""
import argparse
import time
from pathlib import Path

from yadecal.cli.main import main

DATA = Path(__file__).resolve().parent.parent / "yadecal" / "data" / "red_sandstone.csv"


def run():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--particles", type=int, default=300)
    ap.add_argument("--out", default="out/red_sandstone")
    ap.add_argument("--store", default=None)
    ap.add_argument("--budget", type=int, default=120)
    a = ap.parse_args()
    args = ["calibrate", "--measurements", str(DATA), "--particles", str(a.particles),
            "--budget", str(a.budget), "--out", a.out]
    if a.store:
        args += ["--store", a.store]
    t0 = time.perf_counter()
    main(args, standalone_mode=False)
    print(f"wall time {time.perf_counter() - t0:.0f} s")
    print(f"report: {Path(a.out).resolve() / 'report.html'}")


if __name__ == "__main__":
    run()
