"""How far a finite-difference Jacobian on one packing can be trusted: until session 17 the
diagnosis's check differenced every parameter on the screen packing alone
(``gauss_newton.jacobian``, steps of 10 % of each range) and stepped from the averaged
residuals of two packings; now it differences on both and holds a parameter that two packings'
Jacobians step opposite ways (``gauss_newton.agreed_jacobian``; the base's re-fit too, since
session 18).  This runs the same
differences at one point on several packings and says, per parameter, whether the packings'
columns agree (their cosine, each one's size), and whether the bounded Gauss-Newton step each
packing's Jacobian gives from the packings' mean residual points the same way (issue 15: grain
shape's check at 500 spheres stepped away from the twin's truth; is the Jacobian of one clump
packing the reason?).

    python workflows/jacobian_scatter.py --calibration DIR/base_calibration.json \\
        --measurements DIR/measurements.csv --at "clump_aspect=1.3" --seeds 1,2 --store STORE --out out/jac

``--at`` sets values on top of the calibration's optimum (an effect's parameter switches it on);
``--names`` the parameters differenced (default: every free one but a sampled effect's, which
builds another packing at every value, as the check does).  Every point runs every test of the
measurements on every packing; ``--budget`` bounds the new DEM runs and the command is refused
before any run if it does not fit.
"""
import argparse
import json
import sys
from pathlib import Path

import numpy as np

from yadecal.calibration.calibrate import Calibrator
from yadecal.calibration.measurements import MeasurementError, load_measurements
from yadecal.calibration.result import load_calibration
from yadecal.diagnosis.effects import EFFECTS, apply_effects, effects_of, parse_point
from yadecal.diagnosis.gauss_newton import STEP, TRUST, agreed_jacobian, bounded_step, coordinates, jacobian
from yadecal.diagnosis.linear_screen import boxed_around, rescaled_jacobian, scale_step
from yadecal.diagnosis.scaled_refit import mean_runs, relative_residuals, rms
from yadecal.lab.cluster import BatchInterrupted
from yadecal.lab.laboratory import Laboratory


def cosine(a, b) -> float:
    """The cosine between two vectors (NaN when either is zero)."""
    na, nb = np.linalg.norm(a), np.linalg.norm(b)
    return float(a @ b / (na * nb)) if na > 0 and nb > 0 else float("nan")


def mean_or_nan(values) -> float:
    """The mean of the finite values, NaN when there is none."""
    finite = [v for v in values if np.isfinite(v)]
    return float(np.mean(finite)) if finite else float("nan")


def agreement(r0s: list, Js: list, u0, r_from=None) -> dict:
    """Pure: what several packings' Jacobians at one point agree on.  ``r0s`` the residual on each
    packing, ``Js`` the Jacobian on each (quantities x parameters), ``u0`` the coordinates in
    [0, 1] the step starts from.  Per parameter the columns' size on each packing and their
    mean pairwise cosine; the bounded Gauss-Newton step (trust ``TRUST``) from ``r_from`` (by
    default the packings' mean residual) with each packing's Jacobian and with their mean, and
    each step's cosine with the mean Jacobian's step; and the step the check takes (since session
    17): the mean Jacobian's with the parameters that two packings step opposite ways held
    (``gauss_newton.agreed_jacobian``)."""
    r0s, Js = [np.asarray(r, float) for r in r0s], [np.asarray(J, float) for J in Js]
    ok = np.all([np.isfinite(r) for r in r0s], axis=0)
    r_mean = np.mean(r0s, axis=0) if r_from is None else np.asarray(r_from, float)
    ok &= np.isfinite(r_mean)
    pairs = [(i, j) for i in range(len(Js)) for j in range(i + 1, len(Js))]
    columns = []
    for k in range(Js[0].shape[1]):
        cols = [J[ok, k] for J in Js]
        columns.append({"size": [float(np.linalg.norm(c)) for c in cols],
                        "cosine": mean_or_nan([cosine(cols[i], cols[j]) for i, j in pairs])})
    J_mean = np.mean(Js, axis=0)
    r_in = np.where(ok, r_mean, np.nan)
    step_mean = bounded_step(r_in, J_mean, u0)
    steps = [bounded_step(r_in, J, u0) for J in Js]
    _, held, _ = agreed_jacobian([J[ok] for J in Js], r_in[ok], u0)
    return {"columns": columns, "step_mean": step_mean.tolist(), "steps": [s.tolist() for s in steps],
            "held": held, "step_held": bounded_step(r_in, J_mean, u0, held=held).tolist(),
            "step_cosines": [cosine(s, step_mean) for s in steps],
            "packing_spread": float(rms(r0s[0][ok] - r0s[1][ok])) if len(r0s) > 1 else float("nan")}


def steps_at_scales(meas, base_project, project, point: dict, names: list, seeds: list, cal, r0s: list, Js: list):
    """The steps as the check takes them (``LinearScreen.check``): from the closed-form scale
    step of the packings' mean runs (``linear_screen.scale_step``, not run), in the box widened
    to hold it (``boxed_around``), each packing's Jacobian carried there with its elasticities
    held (``rescaled_jacobian``).  None when the scale step gains too little (the check then
    steps from the point)."""
    scaled = scale_step(meas, base_project, point, mean_runs([cal.runs_of(point, s) for s in seeds]))
    if scaled is None:
        return None
    anchor, r_anchor, scales = scaled
    boxed = boxed_around(project, [point, anchor])
    widen = np.array([(boxed.free[n][1] - boxed.free[n][0]) / (project.free[n][1] - project.free[n][0])
                      for n in names])
    carried = [rescaled_jacobian(J, names, r0, point, r_anchor, anchor) * widen for J, r0 in zip(Js, r0s)]
    out = agreement(r0s, carried, coordinates(boxed, anchor, names), r_from=r_anchor)
    return {"anchor": anchor, "scales": list(scales), "predicted": float(rms(r_anchor)),
            "step_mean": out["step_mean"], "steps": out["steps"], "step_cosines": out["step_cosines"],
            "held": out["held"], "step_held": out["step_held"]}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--calibration", required=True, help="the project and its optimum (a diagnosis's base_calibration.json)")
    ap.add_argument("--measurements", required=True)
    ap.add_argument("--rock", default=None)
    ap.add_argument("--at", default="", help="values on top of the optimum, name=value,...")
    ap.add_argument("--names", default="", help="the parameters differenced, comma-separated (default: the free ones)")
    ap.add_argument("--seeds", default="1,2", help="the packings, at least two")
    ap.add_argument("--step", type=float, default=STEP,
                    help=f"the differences' step, a fraction of each range (the check's: {STEP})")
    ap.add_argument("--budget", type=int, default=80, help="new DEM runs at most")
    ap.add_argument("--store", default=None)
    ap.add_argument("--out", default="out/jacobian_scatter")
    a = ap.parse_args(argv)
    try:
        at = parse_point(a.at, "--at") if a.at else {}
    except ValueError as err:
        raise SystemExit(f"jacobian_scatter: {err}")
    try:
        seeds = [int(x) for x in a.seeds.split(",") if x.strip()]
    except ValueError:
        seeds = []
    if not 0 < a.step <= 0.5:
        raise SystemExit(f"jacobian_scatter: --step {a.step} must be a fraction of each range in (0, 0.5]")
    if len(seeds) < 2 or len(set(seeds)) != len(seeds):
        raise SystemExit(f"jacobian_scatter: --seeds '{a.seeds}' must name at least two different packings (1,2)")
    try:
        meas = load_measurements(a.measurements, rock=a.rock)
    except MeasurementError as err:
        raise SystemExit(str(err))
    try:
        cal_json = load_calibration(a.calibration)
    except (OSError, ValueError, KeyError) as exc:
        raise SystemExit(f"jacobian_scatter: {a.calibration}: cannot read the calibration ({exc})")
    point = {**cal_json["factors"], **at}
    effects = effects_of(point)
    project = apply_effects(cal_json["project"], effects)
    sampled = {k for e in effects if EFFECTS[e].sampled for k in EFFECTS[e].free}
    names = [n.strip() for n in a.names.split(",") if n.strip()] or [n for n in project.free if n not in sampled]
    for n in names:
        if n not in project.free or n not in point:
            raise SystemExit(f"jacobian_scatter: --names: '{n}' is not a free parameter of this project "
                             f"({', '.join(project.free)})")
    cal = Calibrator(Laboratory(a.store), project, meas, progress=True, log=print)
    need = len(cal.conditions) * (1 + len(names)) * len(seeds)
    if need > a.budget:
        print(f"jacobian_scatter: {1 + len(names)} points x {len(cal.conditions)} tests x {len(seeds)} packings "
              f"= {need} DEM runs, more than --budget {a.budget}", file=sys.stderr)
        return 2
    print(f"the point ({', '.join(effects) or 'no effect'}) and one difference per parameter "
          f"({', '.join(names)}) on packings {a.seeds}: up to {need} DEM runs")
    r0s, Js = [], []
    for seed in seeds:
        def rel(proj, pts, desc, seed=seed):
            cal.evaluate([(p, seed) for p in pts], desc, a.budget - cal.dem_runs)
            return [relative_residuals(meas, cal.runs_of(p, seed)) for p in pts]
        r0 = rel(project, [point], f"packing {seed}: the point")[0]
        r0s.append(r0)
        Js.append(jacobian(rel, project, point, names, r0, f"packing {seed}: differences", step=a.step))
    u0 = coordinates(project, point, names)
    out = agreement(r0s, Js, u0)
    at_scales = steps_at_scales(meas, cal_json["project"], project, point, names, seeds, cal, r0s, Js)
    labels = [m.label for m in meas]
    print(f"\nrms error at the point: " + ", ".join(f"packing {s} {100 * rms(r):.1f} %" for s, r in zip(seeds, r0s))
          + f"; the packings differ by {100 * out['packing_spread']:.1f} % rms")
    print("\n| parameter | " + " | ".join(f"column size, packing {s}" for s in seeds)
          + " | cosine between packings | step, mean Jacobian | " + " | ".join(f"step, packing {s}" for s in seeds) + " |")
    print("|---|" + "---:|" * (2 * len(seeds) + 2))
    for k, n in enumerate(names):
        col = out["columns"][k]
        print(f"| {n} | " + " | ".join(f"{x:.3f}" for x in col["size"]) + f" | {col['cosine']:+.2f} | "
              f"{out['step_mean'][k]:+.3f} | " + " | ".join(f"{s[k]:+.3f}" for s in out["steps"]) + " |")
    print("\nthe check's step (the mean Jacobian, a parameter that two packings' Jacobians step opposite ways "
          "held): " + ", ".join(f"{n} {out['step_held'][k]:+.3f}" + (" (held)" if k in out["held"] else "")
                                        for k, n in enumerate(names)))
    print("\nsteps in fractions of each range (trust region " + f"{TRUST}); cosine of each packing's step with the "
          "mean Jacobian's: " + ", ".join(f"packing {s} {c:+.2f}" for s, c in zip(seeds, out["step_cosines"])))
    if at_scales is None:
        print("\nthe closed-form scale step from the point gains too little: the check steps from the point itself")
    else:
        print(f"\nas the check steps: from the point's closed-form scales (bond strengths x {at_scales['scales'][0]:.3g}, "
              f"contact modulus x {at_scales['scales'][1]:.3g}, predicted {100 * at_scales['predicted']:.1f} %), "
              "each packing's Jacobian carried there (linear_screen.rescaled_jacobian):")
        print("| parameter | step, mean Jacobian | " + " | ".join(f"step, packing {s}" for s in seeds) + " |")
        print("|---|" + "---:|" * (1 + len(seeds)))
        for k, n in enumerate(names):
            print(f"| {n} | {at_scales['step_mean'][k]:+.3f} | "
                  + " | ".join(f"{st[k]:+.3f}" for st in at_scales["steps"]) + " |")
        print("cosine of each packing's step with the mean Jacobian's: "
              + ", ".join(f"packing {s} {c:+.2f}" for s, c in zip(seeds, at_scales["step_cosines"])))
        print("the check's step from there: " + ", ".join(
            f"{n} {at_scales['step_held'][k]:+.3f}" + (" (held)" if k in at_scales["held"] else "")
            for k, n in enumerate(names)))
    print("\ncolumns (d residual / d range fraction), per quantity:")
    print("| quantity | " + " | ".join(f"{n} p{s}" for n in names for s in seeds) + " |")
    print("|---|" + "---:|" * (len(names) * len(seeds)))
    for q, label in enumerate(labels):
        print(f"| {label} | " + " | ".join(f"{Js[i][q, k]:+.2f}" for k in range(len(names))
                                        for i in range(len(seeds))) + " |")
    Path(a.out).mkdir(parents=True, exist_ok=True)
    (Path(a.out) / "jacobians.json").write_text(json.dumps(
        {"point": point, "names": names, "step": a.step, "seeds": seeds, "quantities": labels,
         "residuals": [r.tolist() for r in r0s], "jacobians": [J.tolist() for J in Js], **out,
         "at_scales": at_scales,
         "new_dem_runs": cal.dem_runs}, indent=1, default=float))
    print(f"\n{cal.dem_runs} new DEM runs, {cal.cached_runs} from the store; wrote {a.out}/jacobians.json")
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except BatchInterrupted as stop:          # Ctrl-C: one sentence; the same command resumes
        print(stop, file=sys.stderr)
        sys.exit(130)
