"""Direct shear of a single smooth joint (JCFpm) at several normal stresses: shear
stress-displacement curves, peak and residual, the Mohr-Coulomb envelopes (joint cohesion and
friction angle), and a calibration of the joint law against the measured envelope.

    python workflows/direct_shear.py [--normal 300e3,500e3,700e3] [--particles 500]
                                     [--laws table9,unbonded_fit,calibrated] [--max-iter 4]
                                     [--stiffness-units per_contact]
                                     [--bond-detection 1.3] [--workers 1] [--json OUT]

Joint laws (``--laws``):
* ``table9``: the paper's (001_235eceba908ae238.txt, Table 9) unbonded smooth joint,
  kn = ks = 2.5e7 "N/m", friction 0.5, dilation 5 deg, no bond;
* ``calibrated``: the same stiffness and dilation; the joint friction and a bonded-joint
  cohesion (JCFpm's jointCohesion: a joint contact holds jointCohesion x crossSection + Fn tan(phi)
  until it breaks, then only friction) are iterated until the peak envelope through the two ends
  of the measured normal-stress range meets the measured c_j and phi_j (Table 4, also
  shared/reference/lab_measurements.csv, shuichang_granite_joint); the residual envelope then
  has c = 0.  First guess: every bond breaking at once, c_j = jointCohesion x (sum of the joint
  contacts' cross-sections / plan area), with the area ratio measured in the ``table9`` runs;
  then secant steps on the measured peak intercept; without convergence within ``--max-iter``
  the best law tried is kept.  (The intercept is a steep, non-linear function of jointCohesion:
  the bonds break one after another at low cohesion and nearly all at once above a threshold,
  and the peak's excess over friction falls with the normal stress, so the peak envelope's slope
  drops as its intercept rises: measured numbers in docs/jointed_rock.md);
* ``unbonded_fit``: Table 9 with the friction coefficient of the unbonded joint closest (least
  squares over ``--normal``) to the measured line (c = 0 is this law's structure);
* ``custom``: ``--friction``, ``--dilation``, ``--joint-cohesion`` as given.

The measured c_j and phi_j do not constrain the joint stiffness or the dilation angle under
constant normal stress (the stiffness only sets the pre-peak slope, the dilation only the
normal displacement); those stay at Table 9.

YADE's JCFpm joint stiffness is per unit area (kn = jointNormalStiffness x pi min(R)^2), so the
2.5e7 must be interpreted: ``per_contact`` takes it as N/m per contact, converted with this
specimen's mean radius (2.5e7 / (pi r^2)); ``per_area`` as Pa/m (PFC's sj_kn unit), which closes
the joint by 20 mm at 500 kPa and is not physical for the paper's 10 mm sample.

Numerics: the rock halves are bonded with ``--bond-detection`` (default 1.3 x (R1 + R2), the usual
JCFpm interaction range) instead of the project default 1.0 (contacts only): with 1.0 the loose
packing has spheres hanging on one bond next to the joint; one of them was caught between the
halves, carried the whole normal load and the upper block rode over it (tau/sigma_n fell from
0.49 to 0.38 and the "dilation" reached 22 deg with a 5 deg joint).  See docs/jointed_rock.md.
"""
import argparse
import csv
import json
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from yadecal.lab.laboratory import Laboratory  # noqa: E402
from yadecal.calibration.measurements import load_measurements  # noqa: E402
from yadecal.lab.specimen import Specimen, load, prepare  # noqa: E402

TABLE9 = {"kn": 2.5e7, "ks": 2.5e7, "friction": 0.5, "dilation_deg": 5.0, "cohesion_Pa": 0.0}
PAPER_NUMERICAL = {"cohesion_Pa": 30.58e3, "friction_angle_deg": 20.2}
MEASURED_ROCK = "shuichang_granite_joint"
MEASUREMENTS = Path(__file__).resolve().parent.parent.parent / "shared" / "reference" / "lab_measurements.csv"


def measured_envelope(path=MEASUREMENTS):
    """The joint's measured c_j (Pa) and phi_j (deg), with the normal-stress range (Pa)."""
    got = {m.property: m for m in load_measurements(path, rock=MEASURED_ROCK) if m.test == "direct_shear"}
    return {"cohesion_Pa": got["cohesion"].value, "friction_angle_deg": got["friction_angle"].value,
            "normal_stress_range_Pa": list(got["cohesion"].confining_range)}


def mohr_coulomb(sigma, tau):
    """Least-squares line tau = c + sigma tan(phi): (c, phi_deg, r2)."""
    sigma, tau = np.asarray(sigma, float), np.asarray(tau, float)
    b, a = np.polyfit(sigma, tau, 1)
    pred = a + b * sigma
    ss = float(((tau - tau.mean()) ** 2).sum())
    r2 = 1 - float(((tau - pred) ** 2).sum()) / ss if ss > 0 else float("nan")
    return float(a), math.degrees(math.atan(b)), r2


def joint_material(law, kn):
    """JCFpm micro-parameters of a joint law {friction, dilation_deg, cohesion_Pa}."""
    return {"joint_normal_stiffness": kn, "joint_shear_stiffness": kn,
            "joint_friction_angle": math.degrees(math.atan(law["friction"])),
            "joint_dilation_angle": law["dilation_deg"], "joint_cohesion": law["cohesion_Pa"],
            "joint_tensile_strength": 0.0}


def joint_stiffness(r_mean, units):
    return TABLE9["kn"] / (math.pi * r_mean ** 2) if units == "per_contact" else TABLE9["kn"]


def shear_requests(lab, spec, normals, mat, args):
    return [lab.request("direct_shear", model="jcfpm", specimen=spec, material=mat,
                        numerics={"bond_detection_factor": args.bond_detection,
                                  "clamp_thickness_radii": args.clamp_radii},
                        conditions={"joint_dip": 0.0, "confining_pressure": s,
                                    "shear_velocity": args.shear_velocity,
                                    "max_shear_displacement": args.max_disp})
            for s in normals]


def summarise(req, r, area):
    p = r.properties
    row = {"normal_stress_Pa": req.conditions["confining_pressure"], "status": r.status,
           "message": r.message, "run_id": r.key, "curve": r.curve, "wall_time_s": r.wall_time_s,
           "dem_time_s": r.dem_time_s, "cached": r.cached,
           **{k: p.get(k) for k in ("peak_shear_stress", "residual_shear_stress", "normal_stress_mean",
                                    "normal_stress_at_peak", "normal_stress_error_max",
                                    "dilation_angle_measured", "peak_friction_angle", "joint_contacts",
                                    "joint_contacts_final", "joint_contact_area",
                                    "shear_displacement_at_peak", "broken_bonds_shear",
                                    "broken_bonds_tensile")}}
    if r.ok:
        row["contact_area_ratio"] = p["joint_contact_area"] / area
        row["residual_ratio"] = p["residual_shear_stress"] / row["normal_stress_Pa"]
        row["steps"] = r.properties.get("steps")
        # the peak's normal stress and the residual window's, from the curve itself
        with open(r.curve) as f:
            curve = [{k: float(v) for k, v in c.items()} for c in csv.DictReader(f)]
        tail = curve[int(0.8 * len(curve)):]
        row["normal_stress_residual"] = sum(c["normal_stress"] for c in tail) / len(tail)
    return row


def envelopes(rows):
    ok = [row for row in rows if row["status"] == "ok"]
    env = {}
    if len(ok) >= 2:
        for which in ("peak", "residual"):
            c, phi, r2 = mohr_coulomb([row["normal_stress_Pa"] for row in ok],
                                      [row[f"{which}_shear_stress"] for row in ok])
            env[which] = {"cohesion_Pa": c, "friction_angle_deg": phi, "r2": r2}
    return env


def print_series(name, law, kn, r_mean, rows, env, measured):
    print(f"\n== joint law {name}: friction {law['friction']:.4f} ({math.degrees(math.atan(law['friction'])):.2f} deg), "
          f"dilation {law['dilation_deg']:g} deg, jointCohesion {law['cohesion_Pa'] / 1e3:.2f} kPa; "
          f"jointNormalStiffness = jointShearStiffness = {kn:.3g} Pa/m (mean radius {r_mean * 1e3:.2f} mm)")
    print(f"{'sn kPa':>7s} {'peak kPa':>8s} {'sn@pk':>6s} {'resid kPa':>9s} {'res/sn':>6s} {'sn err%':>7s} "
          f"{'dil deg':>7s} {'ctc':>4s} {'area/A':>6s} {'broken':>6s} {'wall s':>6s}")
    for row in rows:
        if row["status"] != "ok":
            print(f"{row['normal_stress_Pa'] / 1e3:7.0f} failed: {row['message']}")
            continue
        print(f"{row['normal_stress_Pa'] / 1e3:7.0f} {row['peak_shear_stress'] / 1e3:8.1f} "
              f"{row['normal_stress_at_peak'] / 1e3:6.0f} {row['residual_shear_stress'] / 1e3:9.1f} "
              f"{row['residual_ratio']:6.3f} {100 * row['normal_stress_error_max']:7.1f} "
              f"{row['dilation_angle_measured']:7.2f} {row['joint_contacts']:4d} {row['contact_area_ratio']:6.2f} "
              f"{row['broken_bonds_shear'] + row['broken_bonds_tensile']:6d} {row['wall_time_s']:6.1f}")
    for which, e in env.items():
        print(f"{which:8s} envelope: c = {e['cohesion_Pa'] / 1e3:6.2f} kPa, phi = {e['friction_angle_deg']:5.2f} deg "
              f"(R2 {e['r2']:.4f});  measured c = {measured['cohesion_Pa'] / 1e3:.2f} kPa, "
              f"phi = {measured['friction_angle_deg']:.2f} deg; paper PFC 30.58 kPa, 20.2 deg")


def calibrate(lab, spec, kn, area, measured, a, area_ratio=None):
    """Joint friction and jointCohesion for which the peak envelope through the two ends of the
    measured normal-stress range has the measured c_j and phi_j (see the module docstring).
    Returns (law, history)."""
    ends = measured["normal_stress_range_Pa"]
    table9 = {k: TABLE9[k] for k in ("friction", "dilation_deg", "cohesion_Pa")}
    if area_ratio is None:               # the contact area is a property of the specimen: measure it
        res = lab.run_many(shear_requests(lab, spec, ends[:1], joint_material(table9, kn), a),
                           workers=1, desc="direct shear (contact area)")[0]
        if not res.ok:
            raise SystemExit(f"contact-area run failed: {res.message}")
        area_ratio = res.properties["joint_contact_area"] / area
    c_target, phi_target = measured["cohesion_Pa"], measured["friction_angle_deg"]
    law = {"friction": math.tan(math.radians(phi_target)), "dilation_deg": TABLE9["dilation_deg"],
           "cohesion_Pa": c_target / area_ratio}
    points, history = [(0.0, 0.0)], []          # (jointCohesion, peak intercept); no bond: no intercept
    for it in range(a.max_iter):
        reqs = shear_requests(lab, spec, ends, joint_material(law, kn), a)
        rows = [summarise(q, r, area) for q, r in zip(reqs, lab.run_many(reqs, workers=a.workers,
                                                                          desc=f"calibration {it + 1}"))]
        env = envelopes(rows).get("peak")
        if env is None:
            raise SystemExit(f"calibration run failed: {[r['message'] for r in rows if r['status'] != 'ok']}")
        history.append({"iteration": it + 1, "law": dict(law), "peak_envelope": env})
        print(f"calibration {it + 1}: friction {law['friction']:.4f}, jointCohesion {law['cohesion_Pa'] / 1e3:.2f} kPa "
              f"-> peak c = {env['cohesion_Pa'] / 1e3:.2f} kPa, phi = {env['friction_angle_deg']:.2f} deg")
        dc, dphi = env["cohesion_Pa"] - c_target, env["friction_angle_deg"] - phi_target
        if abs(dc) < a.tol * c_target and abs(dphi) < 0.25:
            break
        if it == a.max_iter - 1:
            break
        points.append((law["cohesion_Pa"], env["cohesion_Pa"]))
        (x0, y0), (x1, y1) = points[-2], points[-1]
        slope = (y1 - y0) / (x1 - x0) if x1 != x0 and y1 != y0 else None
        step = (c_target - y1) / slope if slope and slope > 0 else law["cohesion_Pa"]
        # the slope of the peak envelope is only trusted near the target intercept: far above
        # it the bonds dominate at low normal stress and the slope falls (13 deg seen)
        friction = math.tan(math.atan(law["friction"]) - math.radians(dphi)) if abs(dc) < 0.3 * c_target \
            else law["friction"]
        law = dict(law, cohesion_Pa=min(max(x1 + step, 0.1 * x1), 10 * x1), friction=friction)
    # not converged within max_iter: the best law tried (relative misfit of c_j plus phi_j)
    best = min(history, key=lambda h: abs(h["peak_envelope"]["cohesion_Pa"] / c_target - 1)
               + abs(h["peak_envelope"]["friction_angle_deg"] / phi_target - 1))
    return best["law"], history


def unbonded_fit(measured, normals):
    """Friction coefficient of the unbonded joint (c = 0) closest, in least squares over the
    given normal stresses, to the measured line c_j + sigma tan(phi_j)."""
    sig = np.asarray(normals, float)
    tau = measured["cohesion_Pa"] + sig * math.tan(math.radians(measured["friction_angle_deg"]))
    return float((sig * tau).sum() / (sig * sig).sum())


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--normal", default="300e3,500e3,700e3", help="normal stresses, Pa")
    ap.add_argument("--particles", type=int, default=500)
    ap.add_argument("--width", type=float, default=0.05, help="cube side, m")
    ap.add_argument("--laws", default="table9,unbonded_fit,calibrated",
                    help="table9, unbonded_fit, calibrated, custom (comma list)")
    ap.add_argument("--friction", type=float, default=0.5, help="custom law: friction coefficient")
    ap.add_argument("--dilation", type=float, default=5.0, help="custom law: dilation angle, deg")
    ap.add_argument("--joint-cohesion", type=float, default=0.0, help="custom law: jointCohesion, Pa")
    ap.add_argument("--stiffness-units", default="per_contact", choices=("per_contact", "per_area"))
    ap.add_argument("--bond-detection", type=float, default=1.3, help="bonding range, x (R1 + R2)")
    ap.add_argument("--clamp-radii", type=float, default=3.0, help="free layer each side of the joint, mean radii")
    ap.add_argument("--shear-velocity", type=float, default=0.05, help="m/s")
    ap.add_argument("--max-disp", type=float, default=0.0005, help="m")
    ap.add_argument("--max-iter", type=int, default=4, help="calibration iterations (2 runs each)")
    ap.add_argument("--tol", type=float, default=0.05, help="calibration tolerance on c_j (relative)")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--store", default=None)
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    lab = Laboratory(a.store)
    spec = Specimen(width=a.width, height=a.width, n_particles=a.particles)
    data = load(prepare(spec, lab.store.root, lab.engine))
    r_mean = data["mean_radius"]
    area = (data["box_max"][0] - data["box_min"][0]) * (data["box_max"][2] - data["box_min"][2])
    kn = joint_stiffness(r_mean, a.stiffness_units)
    normals = [float(v) for v in a.normal.split(",")]
    measured = measured_envelope()
    laws = a.laws.split(",")
    out = {"table9": TABLE9, "paper_numerical": PAPER_NUMERICAL, "measured": measured,
           "specimen": spec.as_dict(), "settings": vars(a), "joint_stiffness_Pa_per_m": kn,
           "mean_radius_m": r_mean, "plan_area_m2": area, "series": {}}
    table9 = {k: TABLE9[k] for k in ("friction", "dilation_deg", "cohesion_Pa")}
    area_ratio = None
    for name in laws:
        if name == "table9":
            law = dict(table9)
        elif name == "unbonded_fit":
            law = {"friction": unbonded_fit(measured, normals), "dilation_deg": TABLE9["dilation_deg"],
                   "cohesion_Pa": 0.0}
        elif name == "custom":
            law = {"friction": a.friction, "dilation_deg": a.dilation, "cohesion_Pa": a.joint_cohesion}
        elif name == "calibrated":
            law, history = calibrate(lab, spec, kn, area, measured, a, area_ratio)
            out["calibration_history"] = history
        else:
            raise SystemExit(f"unknown joint law {name!r}")
        reqs = shear_requests(lab, spec, normals, joint_material(law, kn), a)
        results = lab.run_many(reqs, workers=a.workers, desc=f"direct shear ({name})")
        rows = [summarise(q, r, area) for q, r in zip(reqs, results)]
        if name == "table9" and rows[0]["status"] == "ok":
            area_ratio = rows[0]["contact_area_ratio"]
        env = envelopes(rows)
        out["series"][name] = {"law": law, "runs": rows, "envelope": env}
        print_series(name, law, kn, r_mean, rows, env, measured)
    if a.json:
        Path(a.json).write_text(json.dumps(out, indent=1))
    return out


if __name__ == "__main__":
    main()
