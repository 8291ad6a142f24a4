"""The full loop: a full quadratic design in every free parameter at every iteration, its
optimum validated over the validation seeds, the ranges shrunk around it until the tolerance,
the budget or the iteration limit (the loop of the papers; ``Calibrator(method="full")``).

>>> cal = FullLoop(calibrator).run()        # doctest: +SKIP
"""
from __future__ import annotations

import math

import numpy as np

from yadecal.calibration.budget import BudgetExhausted, BudgetPlan
from yadecal.calibration.result import Calibration, Iteration, better, fmt
from yadecal.calibration.uncertainty import parameter_intervals
from yadecal.stats.design import fitting_design, make_design
from yadecal.stats.desirability import optimize
from yadecal.stats.problem import Problem


class FullLoop:
    """One full calibration by quadratic designs over every free parameter; the runs,
    validation and result go through ``calibrator``."""

    def __init__(self, calibrator):            # the Calibrator that runs this loop
        self.calibrator = calibrator

    def run(self) -> Calibration:
        """Calibrate: design, surfaces, optimum, validation; shrink the ranges and repeat."""
        pr = self.calibrator.project
        problem = pr.problem
        iterations: list[Iteration] = []
        best = None
        stop, undone = "iteration limit reached", []
        per_point = len(self.calibrator.conditions)
        for it in range(1, pr.max_iterations + 1):
            before = self.calibrator.dem_runs
            left = pr.budget - self.calibrator.dem_runs
            design = self.design(problem, it, (left - pr.validation_seeds * per_point) // per_point)
            if design is None:
                stop = f"budget exhausted: {left} runs left, not enough for a design and its validation"
                undone.append(f"iteration {it} (design and validation)")
                break
            if it == 1:
                per_it = (design.n + pr.validation_seeds) * per_point
                self.calibrator.plan = BudgetPlan(left).add(
                    "each iteration", per_it, f"design {design.n} points + validation {pr.validation_seeds} seeds, "
                    f"x {per_point} tests; up to {min(pr.max_iterations, left // max(per_it, 1))} iteration(s) fit")
                self.calibrator.log(self.calibrator.plan.describe())
            points = [(dict(zip(problem.names, map(float, row))), int(seed))
                      for row, seed in zip(design.actual, design.seeds)]
            try:
                _, failed = self.calibrator.evaluate(points, f"iteration {it}: design",
                                                     pr.budget - self.calibrator.dem_runs)
                surfaces = self.calibrator.fit_surfaces(problem)
                if not surfaces:
                    stop = "no response surface could be fitted (too many failed runs)"
                    undone.append(f"iteration {it}: optimum and validation")
                    break
                goals = self.calibrator.goals(surfaces)
                opt = optimize(surfaces, goals, problem, seed=it)
                factors = opt.best["factors"]
                rows, vfailed, err, ok, res, resolved = self.calibrator.validate_and_judge(factors)
            except BudgetExhausted as exc:
                stop = f"budget exhausted: {exc}"
                undone.append(f"iteration {it}")
                break
            if not math.isfinite(err):
                stop = "every validation run failed"
                undone.append(f"iteration {it}: validation")
                break
            iterations.append(Iteration(it, problem, design.n, surfaces, goals, opt.best, rows, err, ok,
                                        self.calibrator.dem_runs - before, failed + vfailed, resolved,
                                        runs_used=len(self.calibrator.used_keys)))
            self.calibrator.log(f"iteration {it}: optimum {fmt(factors)}, D = {opt.best['desirability']:.3f}, "
                     f"validation rms error {100 * err:.2f} % over {rows[0]['seeds']} seeds")
            if better(rows, err, best, res):
                best = (err, factors, rows, res)
            if ok:
                stop = (f"every quantity within {100 * pr.tolerance:g} % at iteration {it}" if resolved is not False
                        else f"every quantity within {100 * pr.tolerance:g} % at iteration {it}, but not resolved "
                             "by the seed scatter")
                break
            if len(iterations) >= 3 and err > 0.95 * min(i.error for i in iterations[:-1]) \
                    and iterations[-2].error > 0.95 * min(i.error for i in iterations[:-2]):
                stop = "the validated error did not fall in two iterations"
                break
            problem = problem.shrunk(factors, pr.shrink, limits=pr.problem)
        cal = self.calibrator.finish(best, iterations, stop, undone, method="full")
        if iterations:
            self.surface_intervals(cal, iterations[-1].surfaces, best[1])
        return cal

    def surface_intervals(self, cal: Calibration, surfaces: dict, factors: dict):
        """95 % intervals of the free parameters from the last iteration's surfaces."""
        names = list(self.calibrator.project.free)
        meas = [m for m in self.calibrator.measurements if m.key in surfaces]
        if not meas:
            return
        rows = {r["key"]: r for r in cal.comparison}
        theta0 = np.array([factors[n] for n in names], dtype=float)

        def predict(theta):
            return [float(surfaces[m.key].predict(theta[None, :])[0]) for m in meas]

        var = []
        for m in meas:
            _, lo, hi = surfaces[m.key].predict(theta0[None, :], return_ci=True)
            surf = float(hi[0] - lo[0]) / (2 * 1.96) if np.isfinite(hi[0]) else 0.0
            f = m.to_display(1.0) or 1.0
            seed_se = (rows.get(m.key, {}).get("simulated_se") or 0.0) / f
            var.append((m.std or 0.0) ** 2 + seed_se ** 2 + surf ** 2)
        steps = np.array([1e-3 * (hi - lo) for lo, hi in self.calibrator.project.free.values()])
        try:
            cal.intervals = parameter_intervals(predict, theta0, names, lambda t: dict(zip(names, map(float, t))),
                                                np.array([m.value for m in meas]), np.array(var), steps,
                                                {k: tuple(v) for k, v in self.calibrator.project.free.items()})
        except (ValueError, np.linalg.LinAlgError) as exc:
            cal.warnings.append(f"no confidence intervals: {exc}")

    def design(self, problem: Problem, it: int, max_points: int):
        pr = self.calibrator.project
        if max_points < 1:
            return None
        if pr.design == "latin_hypercube":
            design = make_design(problem, pr.design, samples=min(max(10, 4 * problem.k), max_points),
                                 seed=pr.specimen.seed + it)
        elif pr.design == "box_behnken" and problem.k < 3:
            design = fitting_design(problem, max_points, centre_points=pr.centre_points)
        else:
            options = {"center_points": pr.centre_points} if pr.design in ("box_behnken", "central_composite") else {}
            design = make_design(problem, pr.design, **options)
            if design.n > max_points:      # shrink: fewer centre points, then a smaller design
                self.calibrator.log(f"the {pr.design} design ({design.n} points) does not fit the budget "
                         f"({max_points} points): using a smaller one")
                prefer = {"box_behnken": "box_behnken", "central_composite": "face_centred"}.get(pr.design)
                design = fitting_design(problem, max_points, centre_points=pr.centre_points, prefer=prefer)
        return design.with_seeds(pr.specimen.seed)

