"""The main job: calibrate the red sandstone of 000_eedc88b12caea1c7.txt (UCS 102.61 MPa,
E 20.78 GPa, nu 0.258) on YADE, end to end, and say plainly whether the validated match is
resolved by the seed scatter and whether it holds on packings no step ran on.  `bash setup.sh demo` runs this.

    python workflows/calibrate_red_sandstone.py [--particles 1000] [--budget 40] [--out out/red_sandstone] [--store DIR]

Why 1000 spheres: the validated mean of n seeds has a standard error sd / sqrt(n), and a
calibration is resolved only when that is inside the 5 % tolerance.  Measured here
(README, lab_benchmark.py and the issue-13 demo runs): UCS seed scatter about +-28 % at 300
spheres (would need about 30 seeds), +-8.7 % at 1000 spheres (3-4 seeds).  The calibration
adds seeds itself when only the scatter stands between the match and the tolerance, and
otherwise says that the resolution is too coarse and how many spheres or seeds it would take.
"""
import argparse
import json
import time
from pathlib import Path

from yadecal.cli.main import main

DATA = Path(__file__).resolve().parent.parent / "yadecal" / "data" / "red_sandstone.csv"


def run():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--particles", type=int, default=1000)
    ap.add_argument("--out", default="out/red_sandstone")
    ap.add_argument("--store", default=None)
    ap.add_argument("--budget", type=int, default=40)
    ap.add_argument("--workers", type=int, default=None)
    a = ap.parse_args()
    args = ["calibrate", "--measurements", str(DATA), "--particles", str(a.particles),
            "--budget", str(a.budget), "--out", a.out]
    if a.store:
        args += ["--store", str(Path(a.store).resolve())]
    if a.workers:
        args += ["--workers", str(a.workers)]
    t0 = time.perf_counter()
    code = 0
    try:
        main(args, standalone_mode=False)
    except Exception as exc:      # noqa: BLE001 - click's one-sentence errors
        print(f"calibration stopped: {exc}")
        code = 1
    print(f"wall time {time.perf_counter() - t0:.0f} s")
    path = Path(a.out) / "calibration.json"
    if path.exists():
        cal = json.loads(path.read_text())
        tol = cal["project"]["tolerance"]
        res = cal.get("resolution", {})
        worst = max(((v["se"] or 0) / v["tolerance"], k) for k, v in res.items()) if res else None
        if cal.get("resolved"):
            print(f"RESOLVED: every validated mean's seed standard error is inside the {100 * tol:g} % tolerance "
                  f"(worst {worst[1]}: {100 * worst[0]:.0f} % of it)")
        else:
            print(f"NOT RESOLVED: the seed scatter is too large for the {100 * tol:g} % tolerance"
                  + (f" (worst {worst[1]}: standard error {worst[0]:.1f} x the tolerance)" if worst else "")
                  + "; the match is not a calibration — see the warning above")
        u = cal.get("unseen_packings") or {}
        if "pooled_error" in u:
            print(f"{'HOLDS' if u['within_tolerance'] else 'DOES NOT HOLD'} on packings no step ran on "
                  f"({', '.join(str(s) for s in u['packings'])}): rms {100 * u['error']:.2f} % there, "
                  f"{100 * u['pooled_error']:.2f} % over all {u['pooled_packings']} packings")
        elif u.get("note"):
            print(f"packings no step ran on: {u['note']}")
    print(f"report: {Path(a.out).resolve() / 'report.html'}")
    return code


if __name__ == "__main__":
    raise SystemExit(run())
