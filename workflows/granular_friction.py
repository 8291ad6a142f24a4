"""Peak and critical-state friction angles of a non-bonded (granular) DEM material with
LIGGGHTS, from a set of confining stresses, and the friction angle against porosity
(Schöpfer et al., 003_da92f10f9c887c06.txt, Fig. 10c: the friction angle of non-bonded
materials falls almost linearly with porosity, independent of the PSD).

The porosity is varied as in the paper's packing methods, by the friction used while the
sample settles and is consolidated (compaction_friction_deg: 0 -> dense, higher -> loose);
the test itself always uses the material's friction angle.  Each point is a Mohr-Coulomb
fit (s1 = N s3 + 2 c sqrt N) through the peak (or critical, last 20 % of the strain range)
states of triaxial runs at the given confining pressures.  The table is data for the
frictional part of a calibration: friction_angle_peak(porosity) at fixed micro-parameters.

    python workflows/granular_friction.py --particles 500 --pressures 5e4 1e5 2e5 \\
        --compaction 0 15 26.57 --json out/granular_friction.json
"""
from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from yadecal.lab.granular import GranularLab, GranularSpecimen, friction_envelope


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--particles", type=int, default=500)
    ap.add_argument("--pressures", type=float, nargs="+", default=[5e4, 1e5, 2e5], help="confining pressures, Pa")
    ap.add_argument("--compaction", type=float, nargs="+", default=[0.0, 15.0, 26.57],
                    help="compaction friction angles (deg): set the porosity")
    ap.add_argument("--friction-angle", type=float, default=26.57, help="grain friction angle, deg (0.5 = tan 26.57)")
    ap.add_argument("--rolling-model", default="off")
    ap.add_argument("--rolling-strength", type=float, default=0.1)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--store", default=None)
    ap.add_argument("--json", dest="json_out", default=None)
    a = ap.parse_args(argv)

    lab = GranularLab(a.store)
    material = {"friction_angle": a.friction_angle, "rolling_model": a.rolling_model,
                "rolling_strength": a.rolling_strength}
    reqs = []
    for cf in a.compaction:
        spec = GranularSpecimen(n_particles=a.particles, seed=a.seed, compaction_friction_deg=cf)
        for p in a.pressures:
            reqs.append(lab.request("triaxial_compression", material=material, specimen=spec,
                                    conditions={"confining_pressure": p}))
    results = lab.run_many(reqs, workers=min(2, a.workers))
    rows, points = [], []
    for req, res in zip(reqs, results):
        p = res.properties
        rows.append({"compaction_friction_deg": req.specimen.compaction_friction_deg,
                     "confining_pressure": req.conditions["confining_pressure"], "status": res.status,
                     "message": res.message, "porosity": p.get("porosity"),
                     "peak_stress": p.get("peak_stress"), "sigma3_at_peak": p.get("confining_pressure"),
                     "friction_angle_peak": p.get("friction_angle_peak"),
                     "friction_angle_critical": p.get("friction_angle_critical"),
                     "servo_deviation_lateral_mean_max": p.get("servo_deviation_lateral_mean_max"),
                     "wall_time_s": res.wall_time_s, "run_id": res.key})
    print(f"{'comp.fric':>9} {'s3 kPa':>8} {'porosity':>8} {'s1 kPa':>8} {'phi_pk':>7} {'phi_cs':>7} {'servo%':>7} status")
    for r in rows:
        ok = r["status"] == "ok"
        print(f"{r['compaction_friction_deg']:9.2f} {r['confining_pressure'] / 1e3:8.0f} "
              + (f"{r['porosity']:8.3f} {r['peak_stress'] / 1e3:8.1f} {r['friction_angle_peak']:7.2f} "
                 f"{r['friction_angle_critical']:7.2f} {100 * r['servo_deviation_lateral_mean_max']:7.2f} ok"
                 if ok else f"{'':43s} failed: {r['message']}"))
    print("\nMohr-Coulomb fits per packing (friction angle vs porosity, Fig. 10c):")
    print(f"{'comp.fric':>9} {'porosity':>8} {'phi_peak':>8} {'c_peak kPa':>10} {'phi_crit':>8} {'c_crit kPa':>10}")
    for cf in a.compaction:
        sel = [r for r in rows if r["compaction_friction_deg"] == cf and r["status"] == "ok"]
        if not sel:
            continue
        s3 = [r["sigma3_at_peak"] for r in sel]
        pk = friction_envelope(s3, [r["peak_stress"] for r in sel])
        # critical state: s1 from the mobilised critical angle at each s3
        s1c = [r["sigma3_at_peak"] * (1 + np.sin(np.radians(r["friction_angle_critical"])))
               / (1 - np.sin(np.radians(r["friction_angle_critical"]))) for r in sel]
        cs = friction_envelope(s3, s1c)
        por = float(np.mean([r["porosity"] for r in sel]))
        points.append({"compaction_friction_deg": cf, "porosity": por,
                       "friction_angle_peak": pk["friction_angle"], "cohesion_peak": pk["cohesion"],
                       "friction_angle_critical": cs["friction_angle"], "cohesion_critical": cs["cohesion"],
                       "n_pressures": len(sel)})
        print(f"{cf:9.2f} {por:8.3f} {pk['friction_angle']:8.2f} {pk['cohesion'] / 1e3:10.2f} "
              f"{cs['friction_angle']:8.2f} {cs['cohesion'] / 1e3:10.2f}")
    trend = None
    if len(points) >= 2:
        x = np.array([p["porosity"] for p in points])
        y = np.array([p["friction_angle_peak"] for p in points])
        slope, icpt = np.polyfit(x, y, 1)
        trend = {"slope_deg_per_porosity": float(slope), "intercept_deg": float(icpt)}
        print(f"\nlinear trend: friction_angle_peak = {icpt:.1f} {slope:+.1f} x porosity (deg)"
              " -- the paper's Fig. 10c trend is a near-linear decrease")
    if a.json_out:
        with open(a.json_out, "w") as f:
            json.dump({"material": material, "particles": a.particles, "runs": rows,
                       "envelopes": points, "trend": trend,
                       "source": "003_da92f10f9c887c06.txt Fig. 10c (trend only; no tabulated values in the text)"},
                      f, indent=1)
    return 0 if all(r["status"] == "ok" for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
