"""Does the Brazilian disc resolve its own test?  Tensile strength over packing seeds against
the number of spheres across the disc, at one sphere size (that of a 500-sphere 50 x 100 mm
prism), for granite-like bonds; optionally with rolling resistance (the granite's 64-sphere
discs stopped splitting with it).  The scatter sets DISC_SPHERES_ACROSS_FOR_CALIBRATION in
yadecal/lab/specimen.py.

    python workflows/disc_resolution.py [--across 5,7,10,14] [--seeds 3] [--store DIR] [--out out/disc_resolution]
"""
import argparse
import json
from pathlib import Path

import numpy as np

from yadecal.lab.laboratory import Laboratory
from yadecal.lab.specimen import Specimen

GRANITE_LIKE = {"bond_tensile_strength": 60e6, "bond_shear_strength": 300e6, "contact_modulus": 250e9,
                "friction_angle": 30.0, "stiffness_ratio": 2.0}
ROLLING = {"rolling_stiffness": 1.0, "rolling_strength": 0.26}


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--across", default="5,7,10,14", help="spheres across the disc diameter")
    ap.add_argument("--rolling-across", default="", help="the same with rolling resistance (empty: none)")
    ap.add_argument("--range-across", default="6,10,14",
                    help="the same with bonds across gaps (bond_detection_factor --range, the interaction_range effect)")
    ap.add_argument("--range", type=float, default=1.3)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--store", default=None)
    ap.add_argument("--out", default="out/disc_resolution")
    a = ap.parse_args()
    lab = Laboratory(a.store)
    prism = Specimen(n_particles=500)
    base_disc = prism.brazilian_disc()
    rows = []
    cases = [("base", GRANITE_LIKE, float(x)) for x in a.across.split(",") if x] + \
            [("rolling", {**GRANITE_LIKE, **ROLLING}, float(x)) for x in a.rolling_across.split(",") if x] + \
            [(f"range {a.range:g}", GRANITE_LIKE, float(x)) for x in a.range_across.split(",") if x]
    for name, material, across in cases:
        numerics = {"bond_detection_factor": a.range} if name.startswith("range") else {}
        k = across / base_disc.spheres_across()
        disc = prism.like("disc", k * prism.width, 0.5 * k * prism.width)
        reqs = [lab.request("brazilian", material=material, specimen=disc.with_seed(s), numerics=numerics) for s in range(1, a.seeds + 1)]
        res = lab.run_many(reqs, workers=1, progress=False)
        t = np.array([r.properties.get("tensile_strength", np.nan) if r.ok else np.nan for r in res]) / 1e6
        ok = t[np.isfinite(t)]
        row = {"material": name, "spheres_across": round(disc.spheres_across(), 2), "disc_spheres": disc.n_particles,
               "diameter_mm": round(1000 * disc.width, 1), "T_MPa": t.tolist(),
               "mean_MPa": float(ok.mean()) if len(ok) else None,
               "cv": float(ok.std(ddof=1) / ok.mean()) if len(ok) > 1 else None,
               "range_over_mean": float(np.ptp(ok) / ok.mean()) if len(ok) > 1 else None,
               "failed": int(len(t) - len(ok))}
        rows.append(row)
        print(json.dumps(row), flush=True)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "disc_resolution.json").write_text(json.dumps(rows, indent=1))
    lines = ["| material | spheres across | disc spheres | diameter mm | T per seed, MPa | mean | cv |",
             "|---|---:|---:|---:|---|---:|---:|"]
    for r in rows:
        lines.append(f"| {r['material']} | {r['spheres_across']:.1f} | {r['disc_spheres']} | {r['diameter_mm']} | "
                     + ", ".join(f"{v:.1f}" for v in r["T_MPa"]) + f" | {r['mean_MPa'] or float('nan'):.1f} | "
                     + (f"{100 * r['cv']:.0f} %" if r["cv"] is not None else "-") + " |")
    (out / "disc_resolution.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
