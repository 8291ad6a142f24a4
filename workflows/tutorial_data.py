"""The measurements of docs/tutorial.md: a twin rock made by YADE itself, with an effect the
base model lacks (default: bonds across gaps, bond_detection_factor 1.3), made unlike the
model that calibrates it (cylinders of H/D 2.5, 2-radius glued ends, packings 101-103 that the
calibration never sees), 2 % noise, std column filled; plus the measured UCS curve (seed 101).

    python workflows/tutorial_data.py --store STORE --out docs/tutorial [--effect rolling_resistance]
"""
import argparse
import csv
from dataclasses import replace
from pathlib import Path

from yadecal.calibration.twin_data import TWIN_NUMERICS
from yadecal.diagnosis.twin import (HIDDEN, TWIN_BASE, UNCONFINED_QUANTITIES, base_project, make_twin,
                                    split_numerics, twin_specimen_like)
from yadecal.lab.laboratory import Laboratory


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--store", default=None)
    ap.add_argument("--out", default="docs/tutorial")
    ap.add_argument("--particles", type=int, default=150)
    ap.add_argument("--effect", default="interaction_range", choices=["interaction_range", "rolling_resistance"],
                    help="the effect the twin hides (its values: yadecal.diagnosis.twin.HIDDEN)")
    a = ap.parse_args()
    out = Path(a.out)
    lab = Laboratory(a.store)
    project = replace(base_project(a.particles), workers=1)
    truth = dict(TWIN_BASE, **HIDDEN[a.effect])
    specimen = twin_specimen_like(project.specimen)
    path = make_twin(lab, project, truth, out / "measurements.csv", quantities=UNCONFINED_QUANTITIES,
                     specimen=specimen, numerics=TWIN_NUMERICS)
    material, numerics = split_numerics(truth, TWIN_NUMERICS)      # the twin's own UCS run on packing 101
    ucs = lab.run(lab.request("ucs", model=project.model, material=material, specimen=specimen.with_seed(101),
                              numerics=numerics))
    with open(ucs.curve, newline="") as fh:
        rows = list(csv.DictReader(fh))
    with open(out / "ucs_curve.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["axial_strain", "axial_stress_MPa", "lateral_strain"])
        for r in rows:
            w.writerow([f"{float(r['axial_strain']):.6g}", f"{float(r['axial_stress']) / 1e6:.6g}",
                        f"{float(r['lateral_strain']):.6g}"])
    with open(path, newline="") as fh:          # the curve belongs to the UCS peak-stress row
        rows = list(csv.DictReader(fh))
    for r in rows:
        r["curve"] = "ucs_curve.csv" if (r["test"], r["property"]) == ("ucs", "peak_stress") else ""
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    print(f"wrote {path} and {out / 'ucs_curve.csv'}")


if __name__ == "__main__":
    main()
