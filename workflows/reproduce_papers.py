"""Reproduce the statistics of two calibration papers (BB-DFO red sandstone, L25 Shuichang
granite) with yadecal's statistics core, every printed number beside the reproduced one.
The checks live in :mod:`yadecal.stats.reproduction`.

    python workflows/reproduce_papers.py [--out DIR] [--reference DIR] [--mc N] [--no-plots]
"""
from __future__ import annotations

import argparse
from pathlib import Path

from yadecal.stats.reproduction import REFERENCE, run, side_by_side


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("out/reproduction"), help="report directory")
    ap.add_argument("--reference", type=Path, default=REFERENCE, help="directory of the reference CSVs")
    ap.add_argument("--mc", type=int, default=1000, help="Monte Carlo draws for the y3 rounding check")
    ap.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    args = ap.parse_args(argv)
    if not (args.reference / "bbdfo_sandstone_design.csv").is_file():
        ap.error(f"--reference {args.reference}: no bbdfo_sandstone_design.csv there")
    result = run(args.out, args.reference, n_mc=args.mc, plots=not args.no_plots)
    for title, rows in result["sections"].items():
        print(f"\n== {title} ==")
        print(side_by_side(rows))
    print("\n== Why the mismatches ==")
    for n in result["notes"]:
        print("\n- " + n.replace("**", ""))
    print(f"\nreport: {result['report']}")


if __name__ == "__main__":
    main()
