"""A small full-factorial design over a candidate's dimensionless factors, each point's two scales
(bond strength, contact modulus) fitted in closed form: what the candidate can reach at all,
beyond what one linear step from a point sees (issue 15: "a small design per candidate over the
dimensionless factors").

Every grid point is run on the packings ``--seeds`` (every test of the measurements; with
several packings each property is their mean, since one 500-sphere packing can miss a UCS by
40 %); its runs are rescaled by the closed-form scales (``scaled_refit.best_scales``: strengths times f_s, moduli
times f_m, a triaxial peak at s3 read at s3 / f_s) and the rms relative error there is the
point's "scaled" error.  The best ``--confirm`` points are then run at their scales on the
project's validation packings, so the table's prediction is checked by DEM runs.

    python workflows/factor_grid.py --at "bond_tensile_strength=4.08e6,bond_shear_strength=49.4e6,\\
    contact_modulus=72.8e9,friction_angle=23,bond_detection_factor=1.29,clump_aspect=1.75,stiffness_ratio=1.57" \\
        --grid "stiffness_ratio=3,4.5,6;bond_strength_ratio=3,6,12" --store DIR --out out/grid

Defaults: the Shuichang granite (``../shared/reference/lab_measurements.csv``) and its 500-sphere
project (``workflows/granite/project_500.yaml``).  ``bond_strength_ratio`` on the grid sets the
shear bond strength to that multiple of the tensile one; an effect's parameter (e.g.
``bond_detection_factor``) in ``--at`` or ``--grid`` switches that effect on.  ``--budget``
bounds the new DEM runs; the grid is refused before any run if it does not fit.
``--calibration`` takes the project from a calibration instead (a diagnosis's
``base_calibration.json``): e.g. a twin's truth run on the model that diagnosed it.
"""
import argparse
import itertools
import json
import math
import sys
from pathlib import Path

from yadecal.calibration.calibrate import Calibrator, simulated_value
from yadecal.calibration.measurements import MeasurementError, load_measurements
from yadecal.calibration.project import load_project
from yadecal.diagnosis.compare import compare, derived_quantities
from yadecal.diagnosis.effects import EFFECTS, apply_effects, effects_of, parse_point
from yadecal.diagnosis.scaled_refit import (RATIO, best_scales, mean_runs, relative_residuals, rescaled_runs, rms,
                                            scale_bounds, scaled_point)
from yadecal.lab.cluster import BatchInterrupted
from yadecal.lab.laboratory import Laboratory
from yadecal.lab.parameters import MATERIAL, NUMERICS

HERE = Path(__file__).resolve().parent
DATA = HERE.parent.parent / "shared" / "reference" / "lab_measurements.csv"


def parse_at(text: str) -> dict:
    """'name=value,...' -> {name: float} (``effects.parse_point``), or exit with its sentence."""
    try:
        return parse_point(text, "--at")
    except ValueError as err:
        raise SystemExit(str(err))


def parse_grid(text: str) -> dict:
    """'a=1,2;b=3,4' -> {a: [1, 2], b: [3, 4]}."""
    grid = {}
    for part in filter(None, (p.strip() for p in text.split(";"))):
        name, _, values = part.partition("=")
        try:
            grid[name.strip()] = [float(v) for v in values.split(",") if v.strip()]
        except ValueError as err:
            raise SystemExit(f"--grid: '{part}' is not name=v1,v2,... ({err})")
        if not grid[name.strip()]:
            raise SystemExit(f"--grid: '{part}' gives no value")
    return grid


def grid_points(at: dict, grid: dict) -> list[dict]:
    """Every combination of the grid's values on top of ``at``; a bond strength ratio sets the
    shear bond strength from the tensile one."""
    points = []
    for values in itertools.product(*grid.values()):
        p = {**at, **dict(zip(grid, values))}
        ratio = p.pop(RATIO, None)
        if ratio is not None:
            p["bond_shear_strength"] = ratio * p["bond_tensile_strength"]
        points.append(p)
    return points


def derived(meas, runs) -> dict:
    """nu (UCS test), UCS/T and the confinement gain of one point's (rescaled) runs, where
    measured: compare's own derived quantities, not a second copy of them."""
    simulated = {m.key: simulated_value(m, runs) for m in meas}
    rows = {d["name"]: d["model"] for d in derived_quantities(meas, simulated)}
    nu = next((simulated[m.key] for m in meas if m.test == "ucs" and m.property == "poissons_ratio"), None)
    return {"poissons_ratio": nu, "ucs_over_t": rows.get("UCS / tensile strength"),
            "gain": next((v for k, v in rows.items() if k.startswith("σ1 at σ3")), None)}


def base_project(a):
    """The project of ``--calibration`` (the one a diagnosis used) if given, else ``--project``."""
    if not a.calibration:
        return load_project(a.project)
    from yadecal.calibration.result import load_calibration
    try:
        return load_calibration(a.calibration)["project"]
    except (OSError, ValueError, KeyError) as exc:
        raise SystemExit(f"factor_grid: {a.calibration}: cannot read the calibration ({exc})")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--at", required=True, help="the candidate's point, name=value,...")
    ap.add_argument("--grid", required=True, help="name=v1,v2;name=v1,v2 (full factorial)")
    ap.add_argument("--measurements", default=str(DATA))
    ap.add_argument("--rock", default=None, help="the rock's rows (default: shuichang_granite in the default file)")
    ap.add_argument("--project", default=str(HERE / "granite" / "project_500.yaml"))
    ap.add_argument("--calibration", default=None,
                    help="take the project from this calibration (e.g. a diagnosis's base_calibration.json)")
    ap.add_argument("--seeds", default="1", help="the packings every grid point runs on, e.g. 1,2")
    ap.add_argument("--confirm", type=int, default=1, help="best scaled points run on the validation packings")
    ap.add_argument("--rescale", type=int, default=0,
                    help="after a confirmation, fit the two scales again on its own runs and confirm "
                         "that point, this many times (the closed-form scaling is not exact)")
    ap.add_argument("--unseen", default="",
                    help="packings (e.g. 3,4) the grid and its confirmations never ran on: the best confirmed "
                         "point is run there too, so its error is not only that of the packings it was fitted on")
    ap.add_argument("--budget", type=int, default=100, help="new DEM runs at most")
    ap.add_argument("--store", default=None)
    ap.add_argument("--out", default="out/factor_grid")
    a = ap.parse_args(argv)
    rock = a.rock or ("shuichang_granite" if a.measurements == str(DATA) else None)
    try:
        meas = load_measurements(a.measurements, rock=rock)
    except MeasurementError as err:
        raise SystemExit(str(err))
    at, grid = parse_at(a.at), parse_grid(a.grid)
    try:
        grid_seeds = [int(x) for x in a.seeds.split(",") if x.strip()]
    except ValueError:
        raise SystemExit(f"factor_grid: --seeds '{a.seeds}' is not a list of packing numbers (1,2)")
    try:
        unseen = [int(x) for x in a.unseen.split(",") if x.strip()]
    except ValueError:
        raise SystemExit(f"factor_grid: --unseen '{a.unseen}' is not a list of packing numbers (3,4)")
    if a.rescale < 0:
        raise SystemExit(f"factor_grid: --rescale {a.rescale} must be 0 or more")
    known = set(MATERIAL) | set(NUMERICS) | {RATIO} | {k for e in EFFECTS.values() for k in e.free}
    for name in [*at, *grid]:
        if name not in known:
            raise SystemExit(f"factor_grid: '{name}' is not a micro-parameter, an effect's parameter or {RATIO}")
    if RATIO in grid and "bond_tensile_strength" not in at:
        raise SystemExit(f"factor_grid: {RATIO} on the grid needs bond_tensile_strength in --at")
    points = grid_points(at, grid)
    effects = sorted({e for p in points for e in effects_of(p)})
    project = apply_effects(base_project(a), effects)
    for scale in ("bond_tensile_strength", "contact_modulus"):
        if scale not in at:
            raise SystemExit(f"factor_grid: --at must give {scale}: the grid's closed-form scales start from it")
    cal = Calibrator(Laboratory(a.store), project, meas, progress=True, log=print)
    per_point = len(cal.conditions)
    seeds = cal.validation_seeds()
    confirmations = a.confirm * (1 + a.rescale)
    fitted_on = set(grid_seeds) | set(seeds)
    if fitted_on & set(unseen):
        raise SystemExit(f"factor_grid: --unseen {a.unseen} overlaps the packings the grid and its confirmations "
                         f"run on ({', '.join(map(str, sorted(fitted_on)))})")
    need = per_point * (len(points) * len(grid_seeds) + confirmations * len(seeds) + len(unseen))
    if need > a.budget:
        print(f"factor_grid: the grid needs up to {need} DEM runs ({len(points)} points x {per_point} tests "
              f"x {len(grid_seeds)} packing(s), plus {confirmations} confirmation(s)), more than --budget {a.budget}", file=sys.stderr)
        return 2
    print(f"grid: {len(points)} points x {per_point} tests on packing(s) {a.seeds}, "
          f"effects {', '.join(effects) or 'none'}")
    cal.evaluate([(p, seed) for p in points for seed in grid_seeds], "grid", a.budget)
    rows = []
    for p in points:
        runs = mean_runs([cal.runs_of(p, seed) for seed in grid_seeds])
        r_run = relative_residuals(meas, runs)
        fs, fm, r_scaled = best_scales(meas, runs, scale_bounds(project, p))
        rows.append({"point": p, "rms_run": rms(r_run), "strength_factor": fs, "modulus_factor": fm,
                     "rms_scaled": rms(r_scaled), "residuals_scaled": [float(x) for x in r_scaled],
                     **{k: v for k, v in derived(meas, rescaled_runs(runs, fs, fm)).items()}})
    rows.sort(key=lambda r: r["rms_scaled"])
    names = list(grid)
    quantities = [m.label for m in meas]
    print("\n| " + " | ".join(names) + " | rms as run | f_s | f_m | rms scaled | ν | UCS/T | σ1(σ3 low)/UCS | "
          + " | ".join(quantities) + " |")
    print("|" + "---:|" * (len(names) + 7 + len(quantities)))
    for r in rows:
        vals = [r["point"]["bond_shear_strength"] / r["point"]["bond_tensile_strength"] if n == RATIO
                else r["point"].get(n) for n in names]
        fmt = lambda v, f="{:.3g}": "-" if v is None or not math.isfinite(v) else f.format(v)
        print("| " + " | ".join(fmt(v) for v in vals) + f" | {100 * r['rms_run']:.1f} % | {r['strength_factor']:.3g} | "
              f"{r['modulus_factor']:.3g} | {100 * r['rms_scaled']:.1f} % | {fmt(r['poissons_ratio'])} | "
              f"{fmt(r['ucs_over_t'])} | {fmt(r.get('gain'))} | "
              + " | ".join(fmt(100 * x, "{:+.0f} %") for x in r["residuals_scaled"]) + " |")
    confirmed = []
    for r in rows[:a.confirm]:
        point = scaled_point(r["point"], r["strength_factor"], r["modulus_factor"])
        predicted, source = r["rms_scaled"], f"packing(s) {a.seeds}"
        for step in range(1 + a.rescale):
            mean, std, _ = cal.seed_statistics(point, "confirm", a.budget - cal.dem_runs)
            comp = compare(meas, mean, std, by_packing=cal.responses_by_packing(point, seeds))
            confirmed.append({"point": point, "predicted": predicted, "error": comp.error, "rescale_step": step,
                              "failing": len(comp.failing), "seeds": seeds})
            print(f"\nconfirmed at its scales on packings {seeds}{f' (rescale {step})' if step else ''}: "
                  f"rms error {100 * comp.error:.1f} % (predicted {100 * predicted:.1f} % from {source}), "
                  f"{len(comp.failing)} of {len(meas)} fail")
            print("\n".join(comp.markdown()))
            if step < a.rescale:
                runs = mean_runs([cal.runs_of(point, seed) for seed in seeds])
                fs, fm, r_scaled = best_scales(meas, runs, scale_bounds(project, point))
                point, predicted = scaled_point(point, fs, fm), rms(r_scaled)
                source = f"the confirmation's own runs (f_s {fs:.3g}, f_m {fm:.3g})"
    unseen_check = None
    if unseen and confirmed:
        best = min(confirmed, key=lambda c: c["error"])
        mean, std, _ = cal.seed_statistics(best["point"], "unseen packings", a.budget - cal.dem_runs,
                                           plan=cal.plan_on(unseen))
        comp = compare(meas, mean, std, by_packing=cal.responses_by_packing(best["point"], unseen))
        unseen_check = {"point": best["point"], "seeds": unseen, "error": comp.error, "failing": len(comp.failing),
                        "fitted_error": best["error"]}
        print(f"\nthe best confirmed point ({100 * best['error']:.1f} % on packings {seeds}) on unseen packings "
              f"{unseen}: rms error {100 * comp.error:.1f} %, {len(comp.failing)} of {len(meas)} fail")
        print("\n".join(comp.markdown()))
    Path(a.out).mkdir(parents=True, exist_ok=True)
    (Path(a.out) / "grid.json").write_text(json.dumps({"at": at, "grid": grid, "rows": rows, "confirmed": confirmed,
                                                       "unseen": unseen_check,
                                                       "new_dem_runs": cal.dem_runs}, indent=1, default=float))
    print(f"\n{cal.dem_runs} new DEM runs, {cal.cached_runs} from the store; wrote {a.out}/grid.json")
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except BatchInterrupted as stop:          # Ctrl-C: one sentence; the same command resumes
        print(stop, file=sys.stderr)
        sys.exit(130)
