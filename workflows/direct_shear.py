"""Direct shear of a single smooth joint (JCFpm) at several normal stresses: shear
stress-displacement curves, peak and residual, and the Mohr-Coulomb envelope (joint cohesion
and friction angle) against the paper's Table 9 / Table 4 numbers.

    python workflows/direct_shear.py [--normal 300e3,500e3,700e3] [--particles 500]
                                     [--stiffness-units per_contact|per_area] [--json OUT]

The paper (001_235eceba908ae238.txt, Table 9) calibrated PFC smooth joints to
kn = ks = 2.5e7 "N/m", friction 0.5, dilation 5 deg, unbonded, and reports the envelope
c = 30.58 kPa, phi = 20.2 deg (numerical) against c = 27.83 kPa, phi = 21.06 deg measured
(Table 4).  YADE's JCFpm joint stiffness is per unit area (kn = jointNormalStiffness x
pi min(R)^2), so the 2.5e7 must be interpreted: ``per_area`` takes it as Pa/m (PFC's sj_kn
unit is stress/displacement), ``per_contact`` as N/m per contact, converted with this
specimen's mean radius (2.5e7 / (pi r^2)).
"""
import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from yadecal.lab import Laboratory  # noqa: E402
from yadecal.specimen import Specimen, load, prepare  # noqa: E402

TABLE9 = {"kn": 2.5e7, "ks": 2.5e7, "friction": 0.5, "dilation_deg": 5.0}
PAPER_NUMERICAL = {"cohesion_Pa": 30.58e3, "friction_angle_deg": 20.2}
PAPER_MEASURED = {"cohesion_Pa": 27.83e3, "friction_angle_deg": 21.06}


def mohr_coulomb(sigma, tau):
    """Least-squares line tau = c + sigma tan(phi): (c, phi_deg, r2)."""
    sigma, tau = np.asarray(sigma, float), np.asarray(tau, float)
    b, a = np.polyfit(sigma, tau, 1)
    pred = a + b * sigma
    ss = float(((tau - tau.mean()) ** 2).sum())
    r2 = 1 - float(((tau - pred) ** 2).sum()) / ss if ss > 0 else float("nan")
    return float(a), math.degrees(math.atan(b)), r2


def requests(lab, spec, normals, units, shear_velocity, max_disp, seed=None):
    r_mean = load(prepare(spec, lab.store.root, lab.engine))["mean_radius"]
    kn = TABLE9["kn"] / (math.pi * r_mean ** 2) if units == "per_contact" else TABLE9["kn"]
    ks = TABLE9["ks"] / (math.pi * r_mean ** 2) if units == "per_contact" else TABLE9["ks"]
    mat = {"joint_normal_stiffness": kn, "joint_shear_stiffness": ks,
           "joint_friction_angle": math.degrees(math.atan(TABLE9["friction"])),
           "joint_dilation_angle": TABLE9["dilation_deg"], "joint_cohesion": 0.0,
           "joint_tensile_strength": 0.0}
    return [lab.request("direct_shear", model="jcfpm", specimen=spec, material=mat, seed=seed,
                        conditions={"joint_dip": 0.0, "confining_pressure": s,
                                    "shear_velocity": shear_velocity, "max_shear_displacement": max_disp})
            for s in normals], kn, r_mean


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--normal", default="300e3,500e3,700e3", help="normal stresses, Pa")
    ap.add_argument("--particles", type=int, default=500)
    ap.add_argument("--width", type=float, default=0.05, help="cube side, m")
    ap.add_argument("--stiffness-units", default="per_contact,per_area")
    ap.add_argument("--shear-velocity", type=float, default=0.05, help="m/s")
    ap.add_argument("--max-disp", type=float, default=0.0005, help="m")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--store", default=None)
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    lab = Laboratory(a.store)
    spec = Specimen(width=a.width, height=a.width, n_particles=a.particles)
    normals = [float(v) for v in a.normal.split(",")]
    plans = {}
    for units in a.stiffness_units.split(","):
        reqs, kn, r_mean = requests(lab, spec, normals, units, a.shear_velocity, a.max_disp)
        plans[units] = (reqs, kn, r_mean)
    batch = [r for reqs, _, _ in plans.values() for r in reqs]
    results = iter(lab.run_many(batch, workers=a.workers, desc="direct shear"))
    out = {"table9": TABLE9, "paper_numerical": PAPER_NUMERICAL, "paper_measured": PAPER_MEASURED,
           "specimen": spec.as_dict(), "series": {}}
    for units, (reqs, kn, r_mean) in plans.items():
        rows = []
        for req in reqs:
            r = next(results)
            p = r.properties
            rows.append({"normal_stress_Pa": req.conditions["confining_pressure"], "status": r.status,
                         "message": r.message, "run_id": r.key, "curve": r.curve,
                         **{k: p.get(k) for k in ("peak_shear_stress", "residual_shear_stress",
                                                  "normal_stress_mean", "normal_stress_error_max",
                                                  "dilation_angle_measured", "peak_friction_angle",
                                                  "joint_contacts", "shear_displacement_at_peak")},
                         "wall_time_s": r.wall_time_s})
        ok = [row for row in rows if row["status"] == "ok"]
        env = {}
        for which in ("peak", "residual"):
            if len(ok) >= 2:
                c, phi, r2 = mohr_coulomb([row["normal_stress_Pa"] for row in ok],
                                          [row[f"{which}_shear_stress"] for row in ok])
                env[which] = {"cohesion_Pa": c, "friction_angle_deg": phi, "r2": r2}
        out["series"][units] = {"joint_normal_stiffness_Pa_per_m": kn, "mean_radius_m": r_mean,
                                "runs": rows, "envelope": env}
        print(f"\n== joint stiffness read as {units}: jointNormalStiffness = {kn:.3g} Pa/m "
              f"(mean radius {r_mean * 1e3:.2f} mm)")
        print(f"{'sigma_n kPa':>11s} {'peak kPa':>9s} {'resid kPa':>9s} {'sn mean kPa':>11s} "
              f"{'dil deg':>7s} {'joint ctc':>9s} {'wall s':>7s}")
        for row in rows:
            if row["status"] != "ok":
                print(f"{row['normal_stress_Pa'] / 1e3:11.0f} failed: {row['message']}")
                continue
            print(f"{row['normal_stress_Pa'] / 1e3:11.0f} {row['peak_shear_stress'] / 1e3:9.1f} "
                  f"{row['residual_shear_stress'] / 1e3:9.1f} {row['normal_stress_mean'] / 1e3:11.1f} "
                  f"{row['dilation_angle_measured']:7.2f} {row['joint_contacts']:9d} {row['wall_time_s']:7.1f}")
        for which, e in env.items():
            print(f"{which:8s} envelope: c = {e['cohesion_Pa'] / 1e3:.2f} kPa, phi = {e['friction_angle_deg']:.2f} deg "
                  f"(R2 {e['r2']:.4f});  paper numerical c = 30.58 kPa, phi = 20.2 deg; "
                  f"measured 27.83 kPa, 21.06 deg")
    if a.json:
        Path(a.json).write_text(json.dumps(out, indent=1))
    return out


if __name__ == "__main__":
    main()
