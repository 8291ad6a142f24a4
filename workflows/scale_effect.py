"""Scale effect and REV of the jointed rock mass: JCFpm cubes of increasing side cut by the
field DFN (yadecal.rockmass.dfn, joint sets of shared/reference/joint_sets_shuichang.csv), UCS and E
against size, several DFN seeds per size, and the REV by a stated criterion.

    python workflows/scale_effect.py [--sizes 0.5,0.7,0.9] [--seeds 3] [--spheres-per-m3 800]
                                     [--json OUT] [--store DIR]

Design (small scale by default):
* the particle size is the same at every size (``--spheres-per-m3``): the intact material is
  the same calibration everywhere; the particle count grows as L^3;
* one packing per size (seed 1); the scatter over ``--seeds`` is that of the DFN realisation;
* the DFN is generated in the cube enlarged by a margin of 2 x the largest mean disc radius
  (discs centred outside still cut it) and only discs that can reach the cube are inserted;
* joints: Table 9 of 001 (friction 0.5, dilation 5 deg, unbonded), the 2.5e7 N/m read as a
  per-contact stiffness and converted to JCFpm's per-area value with the packing's mean radius;
* an unjointed cube per size gives the intact reference.

REV criterion (``--rev-tol``, default 5 %): the smallest size L_i from which on, for UCS and
E alike, the coefficient of variation over DFN seeds is below tol and the mean changes by less
than tol to the next size.  If no size qualifies, the REV is larger than the largest size run.

The cost of the full study (the paper's sizes 1-20 m) is extrapolated from the measured
per-particle-step cost of these runs.
"""
import argparse
import json
import math
import statistics
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from yadecal.rockmass import dfn as dfnlib  # noqa: E402
from yadecal.lab.laboratory import Laboratory  # noqa: E402
from yadecal.lab.specimen import Specimen, load, prepare  # noqa: E402

CSV = Path(__file__).resolve().parent.parent.parent / "shared" / "reference" / "joint_sets_shuichang.csv"
PAPER_SIZES = (1, 2, 6, 10, 14, 16, 20)


def discs_reaching_cube(net: dfnlib.DFN, size: float) -> list[dfnlib.Disc]:
    """Discs that can cut the cube [0, size]^3 (plane within the half diagonal of its centre and
    the disc's rim close enough)."""
    c0 = np.full(3, 0.5 * size)
    half_diag = math.sqrt(3) * 0.5 * size
    out = []
    for d in net.discs:
        n, c = np.asarray(d.normal), np.asarray(d.centre)
        h = n.dot(c0 - c)
        if abs(h) > half_diag:
            continue
        foot = c0 - h * n                    # projection of the cube centre on the disc plane
        if np.linalg.norm(foot - c) > d.radius + half_diag:
            continue
        out.append(d)
    return out


def cv(xs):
    return statistics.pstdev(xs) / statistics.mean(xs) if len(xs) > 1 and statistics.mean(xs) else float("nan")


def rev_size(rows, tol):
    """The REV by the criterion of the module docstring, or None."""
    sizes = [r["size_m"] for r in rows]
    for i, r in enumerate(rows):
        good = True
        for k in ("ucs", "E"):
            if not (r[f"{k}_cv"] < tol):
                good = False
            for nxt in rows[i + 1:]:
                if not abs(nxt[f"{k}_mean"] / r[f"{k}_mean"] - 1) < tol or not nxt[f"{k}_cv"] < tol:
                    good = False
        if good and i < len(rows) - 1:
            return sizes[i]
    return None


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--csv", default=str(CSV))
    ap.add_argument("--sizes", default="0.5,0.7,0.9", help="cube sides, m")
    ap.add_argument("--seeds", type=int, default=3, help="DFN realisations per size")
    ap.add_argument("--spheres-per-m3", type=float, default=800.0)
    ap.add_argument("--rev-tol", type=float, default=0.05)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--store", default=None)
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    sets = dfnlib.read_sets(a.csv)
    margin = 2 * max(s.mean_radius for s in sets)
    lab = Laboratory(a.store)
    sizes = [float(v) for v in a.sizes.split(",")]
    plan = []                                   # (size, seed or None, request, dfn info)
    for size in sizes:
        spec = Specimen(width=size, height=size, n_particles=max(20, int(round(a.spheres_per_m3 * size ** 3))), seed=1)
        data = load(prepare(spec, lab.store.root, lab.engine))
        r_mean, box_min = data["mean_radius"], data["box_min"]
        kn = 2.5e7 / (math.pi * r_mean ** 2)
        mat = {"joint_normal_stiffness": kn, "joint_shear_stiffness": kn,
               "joint_friction_angle": math.degrees(math.atan(0.5)), "joint_dilation_angle": 5.0}
        base = lab.request("ucs", model="jcfpm", specimen=spec, material=mat)
        plan.append((size, None, base, {"discs": 0}))
        for seed in range(a.seeds):
            net = dfnlib.generate(sets, size, seed=1000 * seed + int(round(size * 1000)), margin=margin)
            discs = discs_reaching_cube(net, size)
            joints = [d.scene_joint(origin=box_min) for d in discs]
            plan.append((size, seed, base.with_joints(joints),
                         {"discs": len(discs), "discs_generated": len(net.discs),
                          "disc_area_in_reach_m2": sum(math.pi * d.radius ** 2 for d in discs)}))
    results = lab.run_many([p[2] for p in plan], workers=a.workers, desc="scale effect")
    runs = []
    for (size, seed, req, info), r in zip(plan, results):
        p = r.properties
        runs.append({"size_m": size, "dfn_seed": seed, "status": r.status, "message": r.message,
                     "run_id": r.key, "n_particles": p.get("n_particles"), "steps": p.get("steps"),
                     "ucs_Pa": p.get("peak_stress"), "E_Pa": p.get("youngs_modulus"),
                     "dem_time_s": r.dem_time_s, "wall_time_s": r.wall_time_s, "cached": r.cached, **info})
    rows = []
    for size in sizes:
        intact = [x for x in runs if x["size_m"] == size and x["dfn_seed"] is None and x["status"] == "ok"]
        jr = [x for x in runs if x["size_m"] == size and x["dfn_seed"] is not None and x["status"] == "ok"]
        if not jr:
            continue
        u, e = [x["ucs_Pa"] for x in jr], [x["E_Pa"] for x in jr]
        rows.append({"size_m": size, "n_particles": jr[0]["n_particles"], "seeds_ok": len(jr),
                     "discs_mean": statistics.mean(x["discs"] for x in jr),
                     "ucs_mean": statistics.mean(u), "ucs_cv": cv(u), "E_mean": statistics.mean(e), "E_cv": cv(e),
                     "ucs_intact": intact[0]["ucs_Pa"] if intact else None,
                     "E_intact": intact[0]["E_Pa"] if intact else None})
    rev = rev_size(rows, a.rev_tol)
    # cost: measured per particle-step, extrapolated to the paper's sizes at this particle size
    fresh = [x for x in runs if x["status"] == "ok" and not x["cached"] and x["steps"]]
    costs = [x["dem_time_s"] / (x["n_particles"] * x["steps"]) for x in fresh]
    cost = statistics.median(costs) if costs else None
    steps_ref = statistics.median([x["steps"] for x in runs if x["status"] == "ok" and x["steps"]]) if runs else None
    full = []
    if cost and steps_ref:
        for size in PAPER_SIZES:
            n = a.spheres_per_m3 * size ** 3
            t_const = cost * n * steps_ref
            t_scaled = t_const * size / max(sizes)    # strain rate lowered in proportion to 1/L
            full.append({"size_m": size, "n_particles": n, "core_h_per_run_same_rate": t_const / 3600,
                         "core_h_per_run_rate_1_over_L": t_scaled / 3600})
    print(f"\nparticle size: {a.spheres_per_m3:g} spheres/m3; DFN seeds per size {a.seeds}; margin {margin:.2f} m")
    print(f"{'L m':>5s} {'spheres':>7s} {'discs':>6s} {'UCS MPa':>8s} {'cv %':>5s} {'E GPa':>7s} {'cv %':>5s} "
          f"{'intact UCS':>10s} {'intact E':>9s}")
    for r in rows:
        iu = f"{r['ucs_intact'] / 1e6:10.2f}" if r["ucs_intact"] else f"{'-':>10s}"
        ie = f"{r['E_intact'] / 1e9:9.2f}" if r["E_intact"] else f"{'-':>9s}"
        print(f"{r['size_m']:5.2f} {r['n_particles']:7d} {r['discs_mean']:6.1f} {r['ucs_mean'] / 1e6:8.2f} "
              f"{100 * r['ucs_cv']:5.1f} {r['E_mean'] / 1e9:7.2f} {100 * r['E_cv']:5.1f} {iu} {ie}")
    failed = [x for x in runs if x["status"] != "ok"]
    for x in failed:
        print(f"FAILED L={x['size_m']} seed={x['dfn_seed']}: {x['message']}")
    print(f"REV (cv < {100 * a.rev_tol:g} % over seeds and mean change < {100 * a.rev_tol:g} % to every larger size, "
          f"UCS and E): {'%.2f m' % rev if rev else 'not reached within %.2f m' % max(sizes)}")
    if cost:
        print(f"measured cost {cost * 1e6:.2f} us per particle-step (median of {len(costs)} fresh runs, "
              f"machine shared with other jobs); median steps per UCS {steps_ref:.0f}")
        for f in full:
            print(f"  L = {f['size_m']:4.0f} m: {f['n_particles']:.3g} spheres, {f['core_h_per_run_same_rate']:.3g} core-h "
                  f"per run at this strain rate, {f['core_h_per_run_rate_1_over_L']:.3g} core-h with rate ~ 1/L")
        tot = sum(f["core_h_per_run_rate_1_over_L"] for f in full) * a.seeds
        print(f"  full study ({len(PAPER_SIZES)} sizes x {a.seeds} seeds, rate ~ 1/L): {tot:.3g} core-h")
    out = {"settings": vars(a), "margin_m": margin, "runs": runs, "table": rows, "rev_m": rev,
           "cost_s_per_particle_step": cost, "steps_per_run": steps_ref, "full_study": full}
    if a.json:
        Path(a.json).write_text(json.dumps(out, indent=1, default=str))
    return out


if __name__ == "__main__":
    main()
