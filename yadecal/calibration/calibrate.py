"""Calibration loop: design -> batch of DEM runs -> response surfaces -> desirability optimum
-> validation by real DEM runs over several packing seeds -> refine until tolerance or budget.

>>> cal = Calibrator(lab, project, measurements).run()        # doctest: +SKIP
>>> cal.parameters, cal.error, cal.dem_runs
>>> print(cal.summary())

Every DEM run goes through the laboratory's run store, so a repeated calibration performs no
new runs and a killed one resumes where it stopped.  Responses are the measured quantities
themselves (one per row of the measurements file), keyed by ``Measurement.key``.

A test the project assigns to LIGGGHTS (``engines: {triaxial_compression: liggghts}``) is
requested from a ``yadecal.lab.granular.GranularLab`` on the same run store; everything else
(keys, budget, caching, failures) is the same for both engines.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from yadecal.stats.desirability import Goal, optimize
from yadecal.stats.design import make_design
from yadecal.lab.laboratory import Laboratory, LabRequest, RunResult
from yadecal.calibration.measurements import Measurement, Measurements
from yadecal.lab.parameters import MATERIAL
from yadecal.stats.problem import Problem
from yadecal.calibration.project import Project
from yadecal.stats.rsm import ResponseSurface, model_terms
from yadecal.stats.strength import mohr_coulomb_shear, mohr_coulomb_triaxial

Condition = tuple   # (test, confining_pressure Pa, joint_dip deg | None)


class BudgetExhausted(RuntimeError):
    pass


# ------------------------------------------------------------------------------------------
# From DEM runs to the measured quantities
# ------------------------------------------------------------------------------------------
def simulated_value(m: Measurement, runs: dict[Condition, RunResult]) -> float:
    """The model's value of one measured quantity from the runs of one parameter point."""
    if hasattr(m, "simulated"):                 # a curve feature (yadecal.calibration.curves)
        return m.simulated(runs.get(m.condition))
    if not m.is_envelope:
        r = runs.get(m.condition)
        if r is None or not r.ok:
            return float("nan")
        return float(r.properties.get(m.property, float("nan")))
    lo, hi = m.confining_range or (m.confining_pressure, m.confining_pressure)
    same = [(c, r) for c, r in runs.items() if c[0] == m.test and c[2] == m.joint_dip
            and (lo - 1 <= c[1] <= hi + 1 or not m.confining_range) and r.ok]
    try:
        if m.test == "direct_shear":
            fit = mohr_coulomb_shear([c[1] for c, _ in same], [r.properties["peak_shear_stress"] for _, r in same])
        else:
            fit = mohr_coulomb_triaxial([r.properties.get("confining_pressure", c[1]) for c, r in same],
                                        [r.properties["peak_stress"] for _, r in same])
    except (ValueError, KeyError):
        return float("nan")
    return float(fit[m.property])


def relative_error(simulated: float, measured: float) -> float:
    return (simulated - measured) / abs(measured) if measured else simulated - measured


def rms(values) -> float:
    v = [x for x in values if x is not None and math.isfinite(x)]
    return math.sqrt(sum(x * x for x in v) / len(v)) if v else float("nan")


# ------------------------------------------------------------------------------------------
# Results
# ------------------------------------------------------------------------------------------
@dataclass
class Iteration:
    number: int
    problem: Problem
    design_points: int
    surfaces: dict            # response -> RSMResult
    goals: dict               # response -> Goal (target-is-best at the measured value)
    optimum: dict             # desirability optimum (factors, desirability, predicted, individual)
    validation: list          # comparison rows at the optimum
    error: float              # rms relative error of the validation runs
    within_tolerance: bool
    dem_runs: int             # new runs in this iteration
    failed_runs: list         # (key, test, message)


@dataclass
class Calibration:
    project: Project
    measurements: Measurements
    parameters: dict
    comparison: list
    error: float
    dem_runs: int
    cached_runs: int
    iterations: list = field(default_factory=list)
    stop_reason: str = ""
    validation_curves: dict = field(default_factory=dict)   # measurement condition label -> curve path
    points: list = field(default_factory=list)               # every evaluated (factors, seed, responses)
    validation_seed_curves: dict = field(default_factory=dict)   # condition label -> curve paths, by seed

    @property
    def converged(self) -> bool:
        return bool(self.iterations) and self.iterations[-1].within_tolerance

    def to_json(self) -> dict:
        return {"parameters": self.parameters, "comparison": self.comparison, "error": self.error,
                "dem_runs": self.dem_runs, "cached_runs": self.cached_runs,
                "iterations": [{"iteration": it.number, "error": it.error,
                                "within_tolerance": it.within_tolerance,
                                "bounds": {f.name: [f.low, f.high] for f in it.problem.factors},
                                "optimum": it.optimum, "design_points": it.design_points,
                                "dem_runs": it.dem_runs,
                                "surfaces": {k: {"r2": s.r2, "adj_r2": s.adj_r2, "pred_r2": s.pred_r2}
                                             for k, s in it.surfaces.items()},
                                "failed_runs": it.failed_runs}
                               for it in self.iterations],
                "converged": self.converged, "stop_reason": self.stop_reason,
                "project": self.project.to_dict(), "measurements": self.measurements.path}

    def summary(self) -> str:
        engines = {self.project.engine_of(c[0]) for c in self.measurements.conditions()}
        model = "the LIGGGHTS granular model" if engines == {"liggghts"} else self.project.model
        lines = [f"calibration of {model} ({', '.join(self.project.free)}), "
                 f"{len(self.iterations)} iteration(s), {self.dem_runs} new DEM runs, "
                 f"{self.cached_runs} from the store; {self.stop_reason}",
                 f"rms relative error of the validation runs: {100 * self.error:.2f} %", "parameters:"]
        for k in self.project.free:
            lines.append(f"  {k:24s} {self.parameters[k]:.6g}")
        lines.append(f"{'measured quantity':52s} {'measured':>10s} {'simulated':>10s} {'± seeds':>8s} {'error':>8s}")
        for row in self.comparison:
            sim, err = row["simulated"], row["relative_error"]
            sim_text = "-" if sim is None else f"{sim:.4g}"
            err_text = "-" if err is None else f"{100 * err:+.2f}%"
            lines.append(f"{row['label']:52s} {row['measured']:10.4g} {sim_text:>10s} "
                         f"{(row['simulated_std'] or 0):8.3g} {err_text:>8s}")
        return "\n".join(lines)


def load_calibration(path) -> dict:
    """calibration.json -> {"project": Project, "parameters": ..., "factors": free values, ...}."""
    from yadecal.calibration.project import project_from_mapping
    with open(path) as fh:
        data = json.load(fh)
    for k in ("parameters", "project"):
        if k not in data:
            raise ValueError(f"{path}: not a yadecal calibration (no {k!r})")
    project = project_from_mapping(data["project"], str(path))
    data["project"] = project
    data["factors"] = {k: data["parameters"][k] for k in project.free}
    return data


def save_calibration(cal: Calibration, path) -> None:
    with open(path, "w") as fh:
        json.dump(cal.to_json(), fh, indent=1, default=float)


# ------------------------------------------------------------------------------------------
# The loop
# ------------------------------------------------------------------------------------------
class Calibrator:
    def __init__(self, lab: Laboratory, project: Project, measurements: Measurements,
                 client=None, progress: bool = True, log: Callable[[str], None] = print,
                 granular_lab=None, curve_targets: bool = False):
        if curve_targets:               # measured curves' shape, strain at peak, post-peak drop
            from yadecal.calibration.curves import with_curve_targets
            measurements = with_curve_targets(measurements)
        self.lab, self.project, self.measurements = lab, project, measurements
        self.granular = granular_lab          # the LIGGGHTS laboratory, if a test runs there
        if self.granular is None and project.uses_liggghts:
            from yadecal.lab.engines.liggghts import LiggghtsEngine
            from yadecal.lab.granular import GranularLab
            self.granular = GranularLab(lab.store, LiggghtsEngine(timeout=project.timeout))
        self.client, self.progress, self.log = client, progress, log
        self.conditions = measurements.conditions()
        self.dem_runs = self.cached_runs = 0
        self.points: list[dict] = []     # every evaluated point: factors, seed, responses

    # -- DEM evaluation ---------------------------------------------------------------
    def lab_for(self, test: str):
        """The laboratory that runs a measured test: YADE, or LIGGGHTS if the project says so."""
        return self.granular if self.project.engine_of(test) == "liggghts" else self.lab

    def requests(self, factors: dict, seed: int) -> dict[Condition, LabRequest]:
        pr = self.project
        material = pr.material(factors)
        spec = pr.specimen_for(factors, seed)
        out = {}
        for cond in self.conditions:
            test, cp, dip = cond
            conditions = {}
            if test not in ("ucs", "direct_tension", "brazilian"):
                conditions["confining_pressure"] = cp
            if dip is not None:
                conditions["joint_dip"] = dip
            if pr.engine_of(test) == "liggghts":
                out[cond] = self.granular.request(test, material=pr.granular_material(factors),
                                                  conditions=pr.granular_conditions(conditions),
                                                  specimen=pr.granular_specimen_for(factors, seed))
            else:
                out[cond] = self.lab.request(test, model=pr.model, material=material,
                                             conditions=conditions, specimen=spec)
        return out

    def run_many(self, labs: list, requests: list, desc: str) -> list[RunResult]:
        """Each request on its laboratory (one batch per laboratory); results in request order."""
        results: list = [None] * len(requests)
        for lab in dict.fromkeys(labs):
            idx = [n for n, lb in enumerate(labs) if lb is lab]
            cluster = {"client": self.client} if lab is self.lab else {}     # Dask: YADE runs only
            out = lab.run_many([requests[n] for n in idx], workers=self.project.workers,
                               progress=self.progress, desc=desc, **cluster)
            for n, r in zip(idx, out):
                results[n] = r
        return results

    def evaluate(self, points: list[tuple[dict, int]], desc: str, budget_left: int | None = None):
        """Run every test at every (factors, seed) point; return responses per point and the
        failed runs.  Raises BudgetExhausted before starting if the new runs would exceed it."""
        per_point = [self.requests(f, s) for f, s in points]
        labs = {c: self.lab_for(c[0]) for c in self.conditions}
        keys = [{c: q.key(labs[c].engine.version) for c, q in reqs.items()} for reqs in per_point]
        unique: dict[str, tuple] = {}       # the same run asked twice is run once
        for reqs, ks in zip(per_point, keys):
            for c, q in reqs.items():
                unique.setdefault(ks[c], (labs[c], q))
        new = sum(1 for k in unique if self.lab.store.get(k) is None)
        if budget_left is not None and new > budget_left:
            raise BudgetExhausted(f"{desc} needs {new} new DEM runs, {budget_left} left in the budget")
        results = self.run_many([lb for lb, _ in unique.values()], [q for _, q in unique.values()], desc)
        by_key = dict(zip(unique, results))
        self.dem_runs += sum(not r.cached for r in results)
        self.cached_runs += sum(r.cached for r in results)
        failed = [(r.key, r.request.test if r.request else "", r.message) for r in results if not r.ok]
        out = []
        for (factors, seed), ks in zip(points, keys):
            runs = {c: by_key[k] for c, k in ks.items()}
            resp = {m.key: simulated_value(m, runs) for m in self.measurements}
            self.points.append({"factors": factors, "seed": seed, "responses": resp, "runs": runs})
            out.append(resp)
        return out, failed

    # -- surfaces and optimum ---------------------------------------------------------
    def fit_surfaces(self, problem: Problem) -> dict:
        names = problem.names
        inside = [p for p in self.points if problem.contains([p["factors"][n] for n in names], tol=1e-6)]
        surfaces = {}
        for m in self.measurements:
            pts = [p for p in inside if math.isfinite(p["responses"][m.key])]
            if len(pts) < problem.k + 2:
                continue
            X = np.array([[p["factors"][n] for n in names] for p in pts])
            y = np.array([p["responses"][m.key] for p in pts])
            order = "quadratic"
            if len(pts) < len(model_terms(problem.k, "quadratic")) + 2:
                order = "2fi" if len(pts) >= len(model_terms(problem.k, "2fi")) + 2 else "linear"
            surfaces[m.key] = ResponseSurface(order).fit(X, y, problem, response=m.key)
        return surfaces

    def goals(self, surfaces: dict) -> dict:
        """Target-is-best at each measured value; limits symmetric about the target, wide
        enough to cover the responses seen in the design (so the desirability has a slope
        everywhere in the region), at least +-5 %."""
        goals = {}
        for m in self.measurements:
            if m.key not in surfaces:
                continue
            y = surfaces[m.key].y
            half = max(abs(m.value - float(np.min(y))), abs(float(np.max(y)) - m.value), 0.05 * abs(m.value))
            goals[m.key] = Goal.target_is_best(m.value, low=m.value - half, high=m.value + half,
                                               importance=self.project.importance.get(m.key, 5))
        return goals

    # -- validation ---------------------------------------------------------------------
    def seed_statistics(self, factors: dict, desc: str, budget_left: int | None = None):
        """Mean and sd over the validation seeds of every measured quantity at one point."""
        seeds = [self.project.specimen.seed + j for j in range(self.project.validation_seeds)]
        responses, failed = self.evaluate([(factors, s) for s in seeds], desc, budget_left)
        mean, std = {}, {}
        for m in self.measurements:
            vals = [r[m.key] for r in responses if math.isfinite(r[m.key])]
            mean[m.key] = float(np.mean(vals)) if vals else None
            std[m.key] = float(np.std(vals, ddof=1)) if len(vals) > 1 else None
        return mean, std, failed

    def validate(self, factors: dict, budget_left: int):
        means, stds, failed = self.seed_statistics(factors, "validation", budget_left)
        rows = []
        for m in self.measurements:
            mean, std = means[m.key], stds[m.key]
            rel = relative_error(mean, m.value) if mean is not None else None
            rows.append({"test": m.test, "confining_pressure_MPa": m.confining_pressure / 1e6,
                         "joint_dip_deg": m.joint_dip, "property": m.property, "unit": m.unit,
                         "measured": m.to_display(m.value), "simulated": m.to_display(mean),
                         "simulated_std": m.to_display(std), "relative_error": rel,
                         "measured_std": m.to_display(m.std) if m.std is not None else None,
                         "key": m.key, "label": m.label})
        return rows, failed

    # -- loop ----------------------------------------------------------------------------
    def run(self) -> Calibration:
        pr = self.project
        problem = pr.problem
        iterations: list[Iteration] = []
        best: tuple[float, dict, list] | None = None
        stop = "iteration limit reached"
        for it in range(1, pr.max_iterations + 1):
            before = self.dem_runs
            options = {"center_points": pr.centre_points} if pr.design in ("box_behnken", "central_composite") else {}
            if pr.design == "latin_hypercube":
                options = {"samples": max(10, 4 * problem.k), "seed": pr.specimen.seed + it}
            design = make_design(problem, pr.design, **options).with_seeds(pr.specimen.seed)
            points = [(dict(zip(problem.names, map(float, row))), int(seed))
                      for row, seed in zip(design.actual, design.seeds)]
            try:
                _, failed = self.evaluate(points, f"iteration {it}: design", pr.budget - self.dem_runs)
                surfaces = self.fit_surfaces(problem)
                if not surfaces:
                    stop = "no response surface could be fitted (too many failed runs)"
                    break
                goals = self.goals(surfaces)
                opt = optimize(surfaces, goals, problem, seed=it)
                factors = opt.best["factors"]
                rows, vfailed = self.validate(factors, pr.budget - self.dem_runs)
            except BudgetExhausted as exc:
                stop = f"budget exhausted: {exc}"
                break
            err = rms(r["relative_error"] for r in rows)
            ok = all(r["relative_error"] is not None and abs(r["relative_error"]) <= pr.tolerance for r in rows)
            iterations.append(Iteration(it, problem, design.n, surfaces, goals, opt.best, rows, err, ok,
                                        self.dem_runs - before, failed + vfailed))
            self.log(f"iteration {it}: optimum {fmt(factors)}, D = {opt.best['desirability']:.3f}, "
                     f"validation rms error {100 * err:.2f} % over {pr.validation_seeds} seeds")
            if best is None or (math.isfinite(err) and err < best[0]):
                best = (err, factors, rows)
            if ok:
                stop = f"every quantity within {100 * pr.tolerance:g} % at iteration {it}"
                break
            problem = problem.shrunk(factors, pr.shrink, limits=pr.problem)
        if best is None:
            raise RuntimeError(f"calibration produced no validated optimum: {stop}")
        err, factors, rows = best
        curves, seed_curves = {}, {}
        seed = pr.specimen.seed
        seeds = [seed + j for j in range(pr.validation_seeds)]
        for p in self.points:
            if p["factors"] == factors and p["seed"] == seed:
                curves = {condition_label(c): r.curve for c, r in p["runs"].items() if r.curve}
            if p["factors"] == factors and p["seed"] in seeds:
                for c, r in p["runs"].items():
                    if r.curve:
                        seed_curves.setdefault(condition_label(c), {})[p["seed"]] = r.curve
        material = pr.material(factors)
        if all(pr.engine_of(c[0]) == "liggghts" for c in self.conditions):   # no YADE test: the
            material = {k: v for k, v in pr.granular_material(factors).items() if k in MATERIAL}  # shared names
        parameters = {**material, **{k: v for k, v in factors.items() if k not in material}}   # + packing factors
        return Calibration(pr, self.measurements, parameters, rows, err, self.dem_runs,
                           self.cached_runs, iterations, stop, curves,
                           [{k: v for k, v in p.items() if k != "runs"} for p in self.points],
                           {k: [v[s] for s in sorted(v)] for k, v in seed_curves.items()})


def condition_label(c: Condition) -> str:
    """'ucs 0 MPa', 'triaxial_compression 5 MPa dip 30': how a run's condition is named."""
    return f"{c[0]} {c[1] / 1e6:g} MPa" + (f" dip {c[2]:g}" if c[2] is not None else "")


def fmt(factors: dict) -> str:
    return ", ".join(f"{k}={v:.4g}" for k, v in factors.items())
