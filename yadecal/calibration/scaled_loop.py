"""The scaled loop: a design over the dimensionless factors only, the bond-strength and
contact-modulus scales in closed form (``scaling.py``, ``sequential.py``), probes on the
design's packing, validations over the validation seeds, a trust region around the best
point so far, and a verdict when quantities are out of the model's reach
(``Calibrator(method="scaled")``, the default where the dimensional analysis applies).

>>> cal = ScaledLoop(calibrator).run(space)        # doctest: +SKIP
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from yadecal.calibration import packings
from yadecal.calibration.budget import BudgetExhausted, BudgetPlan, calibration_plan
from yadecal.calibration.result import Calibration, Iteration, better, fmt, row_seeds, seeds_behind
from yadecal.calibration.scaling import ScaledSpace
from yadecal.calibration.sequential import ScaledModel, describe_reach, design_points, star_points
from yadecal.calibration.uncertainty import parameter_intervals

MIN_ROUNDS = 3      # validation rounds of the scaled loop at least, whatever max_iterations says
MAX_PROBES = 4      # one-packing probe rounds of the scaled loop before its first validation
TRUST_RADIUS = 0.5  # first half-width (coded units) of the scaled loop's trust region

# ------------------------------------------------------------------------------------------
# The scaled loop's state between rounds
# ------------------------------------------------------------------------------------------
@dataclass
class TrustRegion:
    """Where the scaled loop searches its next optimum: within ``radius`` (coded units) of
    the anchor, the best validated point so far - more seeds first, then a lower rms error."""
    anchor: tuple | None = None     # (shape, observed normalised means) of the anchor point
    rank: tuple | None = None       # (seeds, -rms error) of the anchor
    radius: float = TRUST_RADIUS

    def update(self, rank: tuple, anchor: Callable[[], tuple]) -> None:
        """A point that ranks above the anchor becomes the anchor (``anchor()`` gives it), and
        the region grows when it wins on error at the same seed count; a worse point shrinks
        the region."""
        if self.rank is None or rank > self.rank:
            if self.rank is not None and rank[0] == self.rank[0]:
                self.radius = min(1.0, 1.5 * self.radius)
            self.rank, self.anchor = rank, anchor()
        else:
            self.radius = max(0.05, 0.5 * self.radius)

    def centre(self, model: ScaledModel, weights: dict):
        """The region's centre in coded units: the anchor, at first the best design point;
        None when there is no design to search."""
        if model.problem is None or not model.rows:
            return None
        return model.coded(self.anchor[0] if self.anchor is not None else model.best_sampled(weights))


@dataclass
class Probing:
    """The scaled loop's probe rounds: the optimum run on the design's packing only, before
    the first validation over the validation seeds (at most MAX_PROBES probes)."""
    active: bool
    count: int = 0
    last: dict | None = None        # free values of the last probe
    best: tuple | None = None       # (rms error, optimum) of the best probe so far
    pending: dict | None = None     # an optimum to validate next round without searching

    def settled(self, factors: dict) -> bool:
        """Has the optimum stopped moving (every free value within 1 % of the last probe's)?"""
        return self.last is not None and all(abs(factors[k] - self.last[k]) <= 0.01 * abs(self.last[k])
                                             for k in factors)

    def record(self, err: float, factors: dict, opt: dict) -> None:
        self.count, self.last = self.count + 1, dict(factors)
        if self.best is None or err < self.best[0]:
            self.best = (err, opt)

    def worth_validating(self, ok: bool, opt: dict) -> bool:
        """Validate this probe's point now: within the tolerance, or the best of the last probes."""
        return ok or (self.count >= MAX_PROBES and self.best[1] is opt)

    def validate_best_next(self, opt: dict) -> None:
        """Stop probing; the best probe, unless it is ``opt`` (just run), is validated next round."""
        self.active = False
        self.pending = self.best[1] if self.best[1] is not opt else None

    def take_pending(self):
        opt, self.pending = self.pending, None
        return opt



# ------------------------------------------------------------------------------------------
# The loop
# ------------------------------------------------------------------------------------------
class ScaledLoop:
    """One calibration by the scaled loop; the runs, validation and result go through
    ``calibrator``."""

    def __init__(self, calibrator):            # the Calibrator that runs this loop
        self.calibrator = calibrator

    def budget_plan(self, design_points: int, probes: int = 0) -> BudgetPlan:
        pr = self.calibrator.project
        plan = calibration_plan(pr.budget - self.calibrator.dem_runs, len(self.calibrator.conditions), design_points,
                                pr.validation_seeds, rounds=max(pr.max_iterations, MIN_ROUNDS), probes=probes)
        self.calibrator.plan = plan
        self.calibrator.log(plan.describe())
        return plan

    def run(self, space: ScaledSpace) -> Calibration:
        """Design over the dimensionless factors only; scales in closed form (sequential.py).

        Rounds: *probes* first - the optimum run on the design's own packing only (one run
        per test), the cheap steps that move the optimum while it is still far - then, once a
        probe is within tolerance (or after MAX_PROBES), *validations* over the validation
        seeds at the same point, and at every later optimum.  Each optimum is searched within
        a trust region around the best validated point (TrustRegion); a validation round
        without a fall of the error adds design points around the optimum, a second one in a
        row stops the loop."""
        pr = self.calibrator.project
        per_point = len(self.calibrator.conditions)
        s_ref, e_ref = space.reference_scales()
        weights = {m.key: pr.importance.get(m.key, 5) for m in self.calibrator.measurements}
        probing = Probing(active=pr.validation_seeds > 1 and space.shape_names != ())
        probe_rounds = MAX_PROBES if probing.active else 0
        # the centre replicated on the next packings (pr.centre_points in all, by default as many
        # as the validation seeds): the packings' offsets are known before the first probe, so
        # every probe is taken to the mean packing the validation will judge
        points, design = design_points(space, pr.budget - self.calibrator.dem_runs, per_point, pr.validation_seeds,
                                       pr.centre_points, s_ref, e_ref, pr.specimen.seed, probes=probe_rounds)
        self.budget_plan(len(points), probes=probe_rounds)
        self.calibrator.log("design over the dimensionless factors "
                 + (", ".join(space.shape_names) if space.shape_names else "(none: every free parameter is a scale)")
                 + f"; scales in closed form: {', '.join(space.scale_names)}")
        iterations: list[Iteration] = []
        best = None
        stop, undone = "iteration limit reached", []
        failed: list = []
        n_design = len(points)
        before = self.calibrator.dem_runs
        try:
            if points:
                _, failed = self.calibrator.evaluate(points, "design (dimensionless factors)",
                                                     pr.budget - self.calibrator.dem_runs)
        except BudgetExhausted as exc:
            return self.calibrator.finish(None, [], f"budget exhausted: {exc}", ["the design", "every validation"],
                                method="scaled")
        region = TrustRegion()
        centre = self.replicated_centre(space, points)
        if centre is not None:          # the trust region starts at the centre, exact there
            region.anchor = (space.shape_of(centre), self.observed_q(space, centre, s_ref, None))
        stalls = 0              # rounds in a row without a fall of the error
        reach_reasons: list = []
        for it in range(1, max(pr.max_iterations, MIN_ROUNDS) + probe_rounds + 1):
            model = ScaledModel(space, self.calibrator.measurements, self.calibrator.points, s_ref, weights,
                                self.offsets())
            if model.problem is not None and not model.surfaces and not model.rows:
                stop = "every design run failed"
                undone.append("every validation")
                break
            opt = self.next_optimum(model, region, probing, weights, it)
            factors = space.free_values(opt["shape"], opt["strength"], opt["modulus"])
            reach_reasons = model.pinned(opt)
            beyond = model.beyond_span(opt)
            left = pr.budget - self.calibrator.dem_runs
            # no room for a probe and its validation, or the optimum no longer moves: validate now
            if probing.active and (left < self.calibrator.new_runs_for(factors) + per_point
                                   or probing.settled(factors)):
                probing.active = False
            plan = self.calibrator.validation_plan(1) if probing.active else None
            pairing = None if probing.active else self.pairing(factors)
            need = self.calibrator.new_runs_for(factors, plan or (pairing and pairing[0]))
            if need > left:
                stop = f"budget exhausted: {left} runs left, a validation round needs {need}"
                undone.append(f"validation round {it}")
                break
            try:
                rows, vfailed, err, ok, res, resolved, kind = self.probe_or_validate(it, factors, opt, plan,
                                                                                     probing, pairing)
            except BudgetExhausted as exc:
                stop = f"budget exhausted: {exc}"
                undone.append(f"validation round {it}")
                break
            if plan is not None and kind == "validation":
                stalls = 0                  # a probe promoted to a validation: the stall count starts afresh
            if not math.isfinite(err):
                stop = "every validation run failed"
                undone.append(f"validation round {it}")
                break
            iterations.append(Iteration(it, model.problem or pr.problem, n_design if it == 1 else 0, model.surfaces,
                                        model.report_goals(opt), self.scaled_optimum(model, opt, factors), rows,
                                        err, ok and kind == "validation", self.calibrator.dem_runs - before,
                                        (failed if it == 1 else []) + vfailed,
                                        resolved if kind == "validation" else None, kind,
                                        len(self.calibrator.used_keys)))
            before = self.calibrator.dem_runs
            pr_row = next((r for r in rows if r.get("paired_seeds")), None)
            paired = f", paired with {pr_row['paired_seeds']} packings" if pr_row else ""
            self.calibrator.log(f"round {it} ({kind}): {fmt(factors)}, D = {opt['desirability']:.3f}, rms error "
                                f"{100 * err:.2f} % over {rows[0]['seeds']} seed(s){paired}")
            improved = best is None or err < 0.95 * best[0] or row_seeds(rows[0]) > row_seeds(best[2][0])
            if better(rows, err, best, res):
                best = (err, factors, rows, res)
            region.update((seeds_behind(rows), -err),
                          lambda: (dict(opt["shape"]), self.observed_q(space, factors, s_ref, rows)))
            reason = self.scaled_stop(it, kind, ok, resolved, rows, opt, reach_reasons, beyond)
            if reason:
                stop = reason
                break
            stalls = 0 if improved else stalls + 1
            if kind == "probe":
                if stalls >= 2:             # probes no longer help: validate the best one next
                    probing.validate_best_next(opt)
                    stalls = 0
                continue
            if stalls >= 2:
                stop = "the validated error did not fall in two rounds"
                break
            if stalls == 1 and model.problem is not None:
                failed += self.refine(it, space, model, opt, factors)
        cal = self.calibrator.finish(best, iterations, stop, undone, method="scaled")
        if stop in ("out of reach", "the validated error did not fall in two rounds") \
                and best is not None and not cal.converged:
            cal.out_of_reach, cal.verdict = describe_reach(self.calibrator.measurements, best[2], pr.tolerance,
                                                           reach_reasons, {})
            if stop == "out of reach":
                cal.stop_reason = "stopped refining: " + (cal.verdict or "quantities out of reach")
        cal.scaling = space.to_json()
        if best is not None:
            self.intervals(cal, space, s_ref, weights, region.anchor)
        return cal

    def next_optimum(self, model: ScaledModel, region: TrustRegion, probing: Probing, weights: dict,
                      it: int) -> dict:
        """This round's optimum: the best probe waiting for its validation, else the
        desirability optimum within the trust region (the model biased to the anchor's runs)."""
        if region.anchor is not None:
            model.set_bias(*region.anchor)
        centre = region.centre(model, weights)
        pending = probing.take_pending()
        if pending is not None:
            return pending
        return model.optimum(weights, seed=it, centre=centre, radius=region.radius)

    def probe_or_validate(self, it: int, factors: dict, opt: dict, plan, probing: Probing, pairing=None):
        """The round's runs at ``factors``: a probe on the design's packing (``plan``) while
        probing - promoted at once to a validation over the validation seeds when it is worth
        it - else a validation, paired with the earlier packings when ``pairing`` (plan,
        offsets) is given.  Returns (rows, failed runs, rms error, ok, resolution, resolved,
        kind), kind "probe" or "validation"."""
        if plan is None and pairing is not None:
            return (*self.calibrator.validate_and_judge(factors, pairing[0], "validation (paired)", pairing[1],
                                                        paired=True), "validation")
        if plan is None:
            return (*self.calibrator.validate_and_judge(factors, None, "validation"), "validation")
        offsets = self.offsets()
        seed = plan[0][0]
        known = packings.describe(offsets, seed, {m.key: m.label for m in self.calibrator.measurements})
        if known:
            self.calibrator.log(f"round {it}: the probe is taken to the mean packing ({known}, from the "
                                "runs on several packings)")
        rows, failed, err, ok, res, resolved = self.calibrator.validate_and_judge(factors, plan,
                                                                                  "probe (design packing)", offsets)
        probing.record(err, factors, opt)
        # within the tolerance plus the mean packing's own standard error: more probes on one
        # packing cannot tell a better point from this one; the validation seeds can
        as_known = not ok and packings.within_reference(rows, offsets, self.calibrator.project.tolerance)
        if probing.worth_validating(ok or as_known, opt):
            why = (" (within the tolerance plus the standard error of the mean packing it is judged at)"
                   if as_known else "")
            self.calibrator.log(f"round {it}: probe rms error {100 * err:.2f} % on packing "
                                f"{self.calibrator.project.specimen.seed}{why}: "
                                "validating this point over the validation seeds")
            probing.active = False
            rows, more_failed, err, ok, res, resolved = self.calibrator.validate_and_judge(factors)
            return rows, failed + more_failed, err, ok, res, resolved, "validation"
        if probing.count >= MAX_PROBES:         # validate the best probe next round
            probing.validate_best_next(opt)
            self.calibrator.log(f"round {it}: probe rms error {100 * err:.2f} %; the best probe "
                     f"({100 * probing.best[0]:.2f} %) is validated next")
        return rows, failed, err, ok, res, resolved, "probe"

    @staticmethod
    def scaled_optimum(model: ScaledModel, opt: dict, factors: dict) -> dict:
        """The optimum as an Iteration records it: the dimensionless factors (every free value
        when nothing is designed), the closed-form scales and the free parameter values."""
        return {"factors": dict(opt["shape"]) if model.problem is not None else dict(factors),
                "desirability": opt["desirability"], "predicted": opt["predicted"],
                "individual": opt["individual"],
                "scales": {"bond_tensile_strength": opt["strength"], "contact_modulus": opt["modulus"]},
                "parameters": factors}

    def out_of_reach(self, rows, opt: dict, reach_reasons: list, beyond) -> list:
        """The round's quantities confirmed out of reach: outside the tolerance and beyond their
        uncertainty (|z| > 2), with the optimum pinned at a range limit or the quantity beyond
        the design's span, and the surface itself predicting the miss."""
        tol = self.calibrator.project.tolerance
        return [r for r in rows if r["relative_error"] is not None and abs(r["relative_error"]) > tol
                and (r.get("z") is None or abs(r["z"]) > 2)
                and (reach_reasons or r["key"] in beyond)
                and abs(opt["predicted"][r["key"]] / self.calibrator.measured(r["key"]) - 1) > tol]

    def scaled_stop(self, it: int, kind: str, ok: bool, resolved, rows, opt: dict, reach_reasons: list,
                     beyond) -> str | None:
        """Why the loop stops after a validation round, or None: every quantity within the
        tolerance, or quantities confirmed out of reach.  A probe never stops it."""
        if ok and kind == "validation":
            return (f"every quantity within {self.calibrator.criterion_words()} at round {it}" if resolved is not False
                    else f"every quantity within {self.calibrator.criterion_words()} at round {it}, but not resolved "
                         "by the seed scatter")
        if self.out_of_reach(rows, opt, reach_reasons, beyond) and kind == "validation":
            return "out of reach"
        return None

    def refine(self, it: int, space: ScaledSpace, model: ScaledModel, opt: dict, factors: dict) -> list:
        """Star points around the optimum (half the shrink factor), as many as the budget left
        after the next validation allows; returns their failed runs."""
        pr = self.calibrator.project
        existing = [r["shape"] for r in model.rows]
        star = star_points(space, opt["shape"], pr.shrink * 0.5, opt["strength"], opt["modulus"], pr.specimen.seed,
                           existing)
        left = pr.budget - self.calibrator.dem_runs - self.calibrator.new_runs_for(factors)
        room = left // len(self.calibrator.conditions)
        star = star[:max(0, room)]
        if not star:
            return []
        self.calibrator.log(f"round {it}: error not falling, {len(star)} new points around the optimum")
        try:
            _, failed = self.calibrator.evaluate(star, f"round {it}: refinement", pr.budget - self.calibrator.dem_runs)
        except BudgetExhausted:
            return []
        return failed

    def pairing(self, factors: dict):
        """(plan, offsets) of a validation at ``factors`` paired with the earlier packings: the
        project's validation seeds for every test; the quantities whose offsets from the
        other points' runs cover those seeds and rest on more packings than that are paired
        (each run taken to the mean packing), the others validated as usual.  None when no
        quantity can be paired (a plain validation)."""
        cal = self.calibrator
        k = cal.project.validation_seeds
        if k < 2:
            return None
        offsets = packings.packing_offsets(packings.elsewhere(cal.points, factors),
                                           [m.key for m in cal.measurements])
        plan = cal.validation_plan(k)
        seeds = [s for s, _ in plan]
        offsets = {key: o for key, o in offsets.items()
                   if len(o.log_offset) > k and all(s in o.log_offset for s in seeds)}
        return (plan, offsets) if offsets else None

    def offsets(self) -> dict:
        """Each packing's offset per measured quantity, from every run so far made on two or
        more packings at the same point (``packings.py``)."""
        return packings.packing_offsets(self.calibrator.points, [m.key for m in self.calibrator.measurements])

    def replicated_centre(self, space: ScaledSpace, points: list):
        """Free values of the design's centre when it was run on two or more packings (the
        first design point run more than once), else None."""
        seen: dict = {}
        for factors, _ in points:
            key = tuple(sorted(factors.items()))
            seen[key] = seen.get(key, 0) + 1
        reps = [dict(k) for k, n in seen.items() if n >= 2]
        done = [f for f in reps if sum(p["factors"] == f for p in self.calibrator.points) >= 2]
        return done[0] if done else None

    def observed_q(self, space: ScaledSpace, factors: dict, s_ref: float, rows) -> dict:
        """Mean normalised responses of the validation runs at ``factors`` (at the mean packing)."""
        pts = [p for p in self.calibrator.points if p["factors"] == factors]
        model = ScaledModel(space, self.calibrator.measurements, pts, s_ref, {}, self.offsets())
        out = {}
        for m in self.calibrator.measurements:
            vals = [r["q"][m.key] for r in model.rows if m.key in r["q"]]
            out[m.key] = float(np.mean(vals)) if vals else float("nan")
        return out

    def intervals(self, cal: Calibration, space: ScaledSpace, s_ref: float, weights: dict, last_valid):
        """95 % intervals of the free parameters at the best validated point."""
        pr = self.calibrator.project
        model = ScaledModel(space, self.calibrator.measurements, self.calibrator.points, s_ref, weights,
                            self.offsets())
        if last_valid is not None:
            model.set_bias(*last_valid)
        free = {k: cal.parameters[k] for k in pr.free}
        shape0 = space.shape_of(free)
        names = list(shape0)
        theta0 = np.array([shape0[n] for n in names] + [math.log(space.strength_of(free)),
                                                        math.log(space.modulus_of(free))])
        meas = list(self.calibrator.measurements)

        def split(theta):
            return dict(zip(names, theta[:len(names)])), math.exp(theta[-2]), math.exp(theta[-1])

        def predict(theta):
            shape, st, mo = split(theta)
            q, _ = model.q(shape)
            slope = model.slopes(q)
            return [space.predict(m, q[m.key], slope, st, mo, s_ref) for m in meas]

        def to_free(theta):
            shape, st, mo = split(theta)
            return space.free_values(shape, st, mo)

        keep = [j for j, n in enumerate(names)] + [len(names) + i for i, f in
                                                   enumerate((space.strength_free, space.modulus_free)) if f]
        _, se = model.q(shape0)
        rows = {r["key"]: r for r in cal.comparison}
        var = []
        for m in meas:
            r = rows.get(m.key, {})
            f = m.to_display(1.0) or 1.0
            seed_se = (r.get("simulated_se") or 0.0) / f
            surf = abs(space.scaled(m, se.get(m.key, 0.0), space.strength_of(free), space.modulus_of(free)))
            surf = surf if math.isfinite(surf) else 0.0
            var.append((m.std or 0.0) ** 2 + seed_se ** 2 + surf ** 2)
        var = np.array(var)
        steps_all = np.array([1e-3 * (model.problem[n].high - model.problem[n].low) for n in names] + [1e-3, 1e-3])

        def predict_sub(t):
            full = theta0.copy()
            full[keep] = t
            return predict(full)

        def free_sub(t):
            full = theta0.copy()
            full[keep] = t
            return to_free(full)

        try:
            cal.intervals = parameter_intervals(predict_sub, theta0[keep], [], free_sub,
                                                np.array([m.value for m in meas]), var, steps_all[keep],
                                                {k: tuple(v) for k, v in pr.free.items()})
        except (ValueError, np.linalg.LinAlgError, KeyError) as exc:
            cal.warnings.append(f"no confidence intervals: {exc}")

