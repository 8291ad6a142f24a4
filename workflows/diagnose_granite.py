"""A real rock the base model is known not to fit: the Shuichang granite (UCS/T ~ 19,
friction angle 41.5 deg).  Calibrate the fully bonded base model, compare, diagnose.

    python workflows/diagnose_granite.py [--out out/granite] [--budget 600] [--confirm 1] [--confirm-by recalibration] [--store DIR]
"""
import argparse
from pathlib import Path

from yadecal.cli.main import main as cli

HERE = Path(__file__).resolve().parent
DATA = HERE.parent.parent / "shared" / "reference" / "lab_measurements.csv"


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", default="out/granite")
    ap.add_argument("--budget", type=int, default=600)
    ap.add_argument("--confirm", type=int, default=1, help="candidates confirmed with real DEM runs")
    ap.add_argument("--confirm-by", choices=["recalibration", "screened_optimum"], default="recalibration")
    ap.add_argument("--measurements", default=str(DATA))
    ap.add_argument("--store", default=None)
    a = ap.parse_args()
    store = ["--store", a.store] if a.store else []
    common = ["--measurements", a.measurements, "--rock", "shuichang_granite"] + store
    cli(["calibrate", *common, "--project", str(HERE / "granite" / "project.yaml"),
         "--out", f"{a.out}/base", "--quiet"], standalone_mode=False)
    cli(["compare", *common, "--calibration", f"{a.out}/base/calibration.json", "--out", f"{a.out}/compare",
         "--quiet"], standalone_mode=False)
    cli(["diagnose", *common, "--calibration", f"{a.out}/base/calibration.json", "--budget", str(a.budget),
         "--confirm", str(a.confirm), "--confirm-by", a.confirm_by,
         "--out", f"{a.out}/diagnosis", "--quiet"], standalone_mode=False)


if __name__ == "__main__":
    main()
