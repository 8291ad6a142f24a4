"""Calibration: design -> batch of DEM runs -> response surfaces -> desirability optimum
-> validation by real DEM runs over several packing seeds -> refine until tolerance or budget.

This module holds what both loops share - the DEM evaluation of design points, the response
surfaces and goals, the validation over packing seeds and its judgement (the ``Calibration``
result it returns is in ``result.py``); the loops that choose the runs are ``full_loop.FullLoop`` (a full quadratic design in
every free parameter at every iteration) and ``scaled_loop.ScaledLoop`` (a design over the
dimensionless factors only, scales in closed form, probes and a trust region).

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

import math
from typing import Callable

import numpy as np

from yadecal.stats.desirability import Goal
from yadecal.calibration.packings import packing_offsets, paired_error
from yadecal.calibration.scaling import ScaledSpace
from yadecal.calibration.uncertainty import (MAX_EXTRA_SEEDS, resolution,
                                             resolution_warning)
from yadecal.lab.laboratory import Laboratory, LabRequest, RunResult
from yadecal.calibration.measurements import Measurement, Measurements
from yadecal.lab.parameters import MATERIAL
from yadecal.stats.problem import Problem
from yadecal.calibration.project import Project
from yadecal.calibration.result import Calibration, packings_words
from yadecal.lab.specimen import disc_resolution
from yadecal.stats.rsm import ResponseSurface, model_terms
from yadecal.stats.strength import mohr_coulomb_shear, mohr_coulomb_triaxial

Condition = tuple   # (test, confining_pressure Pa, joint_dip deg | None)
# when a validated point is within tolerance: "each" quantity within the tolerance, or the
# "rms" error within the tolerance with every quantity within its uncertainty (|z| <= 2)
CRITERIA = ("each", "rms")


from yadecal.calibration.budget import BudgetExhausted, CalibrationStopped  # noqa: E402,F401  (re-exported)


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


def conditions_of(m: Measurement, conditions) -> list:
    """The runs (conditions) one measured quantity is computed from."""
    if not m.is_envelope:
        return [m.condition] if m.condition in conditions else []
    return [c for c in conditions if c[0] == m.test and c[2] == m.joint_dip]


def relative_error(simulated: float, measured: float) -> float:
    return (simulated - measured) / abs(measured) if measured else simulated - measured


def rms(values) -> float:
    v = [x for x in values if x is not None and math.isfinite(x)]
    return math.sqrt(sum(x * x for x in v) / len(v)) if v else float("nan")


# ------------------------------------------------------------------------------------------
# The loop
# ------------------------------------------------------------------------------------------
class Calibrator:
    def __init__(self, lab: Laboratory, project: Project, measurements: Measurements,
                 client=None, progress: bool = True, log: Callable[[str], None] = print,
                 granular_lab=None, method: str = "auto", curve_targets: bool = False,
                 criterion: str = "each"):
        if method not in ("auto", "scaled", "full"):
            raise ValueError(f"method = {method!r}; choose auto, scaled or full")
        if criterion not in CRITERIA:
            raise ValueError(f"criterion = {criterion!r}; choose one of {', '.join(CRITERIA)}")
        self.criterion = criterion
        self.method = method      # auto: scaled where the dimensional analysis applies, else full
        self.plan = None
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
        if any(c[0] == "brazilian" for c in self.conditions):
            warning = disc_resolution(project.specimen)[1]
            if warning:
                log(f"warning: {warning}")
        self.dem_runs = self.cached_runs = 0
        self.used_keys: set = set()      # every DEM run this calibration used (new or from the store)
        self.seeds_by_condition: dict = {}   # condition -> validation seeds, where the scatter asked for more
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
            else:                  # a Brazilian disc too coarse to resolve its test is enlarged
                out[cond] = self.lab.request(test, model=pr.model, material=material, conditions=conditions,
                                             specimen=disc_resolution(spec)[0] if test == "brazilian" else spec,
                                             numerics=pr.numerics_for(factors))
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

    def evaluate(self, points: list[tuple], desc: str, budget_left: int | None = None):
        """Run the tests at every (factors, seed) point - or (factors, seed, conditions) for a
        subset of the tests - and return responses per point and the failed runs.  A point
        already evaluated (same factors and seed) gains the new runs instead of being counted
        twice.  Raises BudgetExhausted before starting if the new runs would exceed it."""
        points = [(p[0], p[1], tuple(p[2]) if len(p) > 2 else tuple(self.conditions)) for p in points]
        per_point = [{c: q for c, q in self.requests(f, s).items() if c in conds} for f, s, conds in points]
        labs = {c: self.lab_for(c[0]) for c in self.conditions}
        keys = [{c: q.key(labs[c].engine.version) for c, q in reqs.items()} for reqs in per_point]
        unique: dict[str, tuple] = {}       # the same run asked twice is run once
        for reqs, ks in zip(per_point, keys):
            for c, q in reqs.items():
                unique.setdefault(ks[c], (labs[c], q))
        new = sum(1 for k in unique if self.lab.store.reusable(k) is None)   # retried failures count
        if budget_left is not None and new > budget_left:
            raise BudgetExhausted(f"{desc} needs {new} new DEM runs, {budget_left} left in the budget")
        results = self.run_many([lb for lb, _ in unique.values()], [q for _, q in unique.values()], desc)
        by_key = dict(zip(unique, results))
        fresh = [r for k, r in by_key.items() if k not in self.used_keys]
        self.used_keys.update(by_key)
        self.dem_runs += sum(not r.cached for r in results)
        self.cached_runs += sum(r.cached for r in fresh)
        failed = [(r.key, r.request.test if r.request else "", r.message) for r in results if not r.ok]
        out = []
        for (factors, seed, _), ks in zip(points, keys):
            runs = {c: by_key[k] for c, k in ks.items()}
            known = next((p for p in self.points if p["seed"] == seed and p["factors"] == factors), None)
            if known is not None:
                known["runs"].update(runs)
                runs = known["runs"]
            resp = {m.key: simulated_value(m, runs) for m in self.measurements}
            if known is not None:
                known["responses"] = resp
            else:
                self.points.append({"factors": factors, "seed": seed, "responses": resp, "runs": runs})
            out.append(resp)
        return out, failed

    def runs_of(self, factors: dict, seed: int) -> dict:
        """The runs ({condition: RunResult}) of one point on one packing, once ``evaluate`` has
        run it."""
        return next(p["runs"] for p in self.points if p["factors"] == factors and p["seed"] == seed)

    def responses_by_packing(self, factors: dict, seeds=None) -> dict:
        """packing (seed) -> the responses (measurement key -> SI value) of one point on every
        packing it has run on (or on ``seeds`` only)."""
        return {p["seed"]: p["responses"] for p in self.points
                if p["factors"] == factors and (seeds is None or p["seed"] in seeds)}

    # -- surfaces and optimum ---------------------------------------------------------
    def fit_surfaces(self, problem: Problem) -> dict:
        """Surfaces over ``problem`` from every point inside it, each run taken to the mean
        packing first (the packings' offsets from the points run on several, ``packings.py``)."""
        names = problem.names
        inside = [p for p in self.points if problem.contains([p["factors"][n] for n in names], tol=1e-6)]
        offsets = packing_offsets(self.points, [m.key for m in self.measurements])
        surfaces = {}
        for m in self.measurements:
            pts = [p for p in inside if math.isfinite(p["responses"][m.key])]
            if len(pts) < problem.k + 2:
                continue
            X = np.array([[p["factors"][n] for n in names] for p in pts])
            y = np.array([p["responses"][m.key] * offsets[m.key].correction(p["seed"]) for p in pts])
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
    def validation_seeds(self, n: int | None = None) -> list[int]:
        """Seeds of a validation: the project's count, or more where the seed scatter asked
        for more (the largest count of any test)."""
        n = n or max(self.seeds_of(c) for c in self.conditions)
        return [self.project.specimen.seed + j for j in range(n)]

    def seeds_of(self, condition) -> int:
        """Validation seeds of one test: the project's count until a validation measured its
        scatter, then what that scatter asks for (``_reseed``)."""
        return self.seeds_by_condition.get(condition, self.project.validation_seeds)

    def _reseed(self, rows) -> None:
        """After a validation: a test whose every quantity is resolved with room to spare
        needs fewer seeds in later rounds - n = 2 (sd / tolerance)^2, at least 2 and never
        more than it had (the factor 2 for an sd measured on few seeds); more seeds are only
        added by ``_more_seeds``."""
        tol = self.project.tolerance
        need: dict = {}
        for m in self.measurements:
            r = next((r for r in rows if r["key"] == m.key), None)
            if r is None or r.get("simulated_std") is None or not r.get("measured"):
                continue
            n = max(2, math.ceil(2 * (r["simulated_std"] / (tol * abs(r["measured"]))) ** 2))
            for c in conditions_of(m, self.conditions):
                need[c] = max(need.get(c, 0), n)
        for c, n in need.items():
            if n < self.seeds_of(c):
                self.seeds_by_condition[c] = n

    def plan_on(self, seeds) -> list[tuple]:
        """(seed, conditions) with every test on each of ``seeds``: a plan for ``validate`` or
        ``seed_statistics`` on given packings (a hold-out's)."""
        return [(s, tuple(self.conditions)) for s in seeds]

    def validation_plan(self, seeds: int | None = None) -> list[tuple]:
        """(seed, conditions) of a validation: every test on the project's seeds, and the
        tests whose scatter asked for more on as many more seeds (replicates only where needed).
        ``seeds``: one count for every test instead (1: a probe on the design's packing)."""
        base = self.project.specimen.seed
        plan = []
        for j in range(seeds or max(self.seeds_of(c) for c in self.conditions)):
            conds = tuple(c for c in self.conditions if seeds or
                          j < self.seeds_of(c))
            if conds:
                plan.append((base + j, conds))
        return plan

    def seed_statistics(self, factors: dict, desc: str, budget_left: int | None = None, plan=None,
                        offsets: dict | None = None):
        """Mean and sd over the validation seeds of every measured quantity at one point;
        ``offsets`` (key -> ``packings.PackingOffsets``): each run taken to the mean packing first."""
        plan = plan or self.validation_plan()
        responses, failed = self.evaluate([(factors, s, c) for s, c in plan], desc, budget_left)
        offsets = offsets or {}
        mean, std, count = {}, {}, {}
        for m in self.measurements:
            vals = [r[m.key] * (offsets[m.key].correction(s) if m.key in offsets else 1.0)
                    for r, (s, _) in zip(responses, plan) if math.isfinite(r[m.key])]
            mean[m.key] = float(np.mean(vals)) if vals else None
            std[m.key] = float(np.std(vals, ddof=1)) if len(vals) > 1 else None
            count[m.key] = len(vals)
        self._last_counts = count
        return mean, std, failed

    def validate(self, factors: dict, budget_left: int | None, plan=None, desc: str = "validation",
                 offsets: dict | None = None, paired: bool = False):
        """Rows of measured vs simulated at ``factors``.  ``offsets``: runs taken to the mean
        packing; ``paired`` (offsets from other points): the standard error of the mean is
        that of the corrected runs and of the packings' reference (``packings.py``)."""
        means, stds, failed = self.seed_statistics(factors, desc, budget_left, plan, offsets)
        rows = []
        for m in self.measurements:
            mean, std, n = means[m.key], stds[m.key], self._last_counts[m.key]
            rel = relative_error(mean, m.value) if mean is not None else None
            se = std / math.sqrt(n) if std is not None and n > 1 else None
            pair = paired_error(mean, std, n, offsets[m.key]) if paired and m.key in (offsets or {}) else None
            pairing = {}
            if pair is not None:             # std: the packings' scatter, as for a plain validation
                pairing = {"paired_seeds": pair["paired_seeds"], "effective_seeds": pair["effective_seeds"],
                           "packing_sd": m.to_display(pair["packing_sd"]), "corrected_std": m.to_display(std)}
                se, std = pair["se"], pair["packing_sd"]
            unc = math.hypot(m.std or 0.0, se or 0.0)
            z = (mean - m.value) / unc if mean is not None and unc > 0 else None
            rows.append({"test": m.test, "confining_pressure_MPa": m.confining_pressure / 1e6,
                         "joint_dip_deg": m.joint_dip, "property": m.property, "unit": m.unit,
                         "measured": m.to_display(m.value), "simulated": m.to_display(mean),
                         "simulated_std": m.to_display(std), "simulated_se": m.to_display(se),
                         "seeds": n, "z": z, "relative_error": rel,
                         "measured_std": m.to_display(m.std) if m.std is not None else None,
                         "key": m.key, "label": m.label, **pairing})
        return rows, failed

    def _judge(self, rows) -> tuple[float, bool, dict, bool | None]:
        """rms error, within tolerance (``criterion``), resolution, resolved."""
        pr = self.project
        err = rms(r["relative_error"] for r in rows)
        each = [r["relative_error"] is not None and abs(r["relative_error"]) <= pr.tolerance for r in rows]
        if self.criterion == "each":
            ok = all(each)
        else:                   # rms within tolerance and every quantity within its uncertainty
            ok = math.isfinite(err) and err <= pr.tolerance and all(
                (abs(r["z"]) <= 2 if r.get("z") is not None else e) for r, e in zip(rows, each))
        res = resolution(rows, pr.tolerance, pr.specimen.n_particles)
        flags = [v["resolved"] for v in res.values() if v["resolved"] is not None]
        return err, ok, res, (all(flags) if flags else None)

    def _more_seeds(self, factors: dict, rows, res: dict):
        """Extra validation seeds at the same point, for the tests whose seed scatter alone
        stands between the match and the tolerance (within the budget and MAX_EXTRA_SEEDS);
        those tests keep the larger count in later rounds.  None if nothing to add."""
        pr = self.project
        want = {}
        for m in self.measurements:
            v = res.get(m.key, {})
            if v.get("resolved") is False:
                target = min(v["seeds_needed"] or 0, pr.validation_seeds + MAX_EXTRA_SEEDS)
                for c in conditions_of(m, self.conditions):
                    want[c] = max(want.get(c, 0), target)
        have = {c: self.seeds_of(c) for c in want}
        want = {c: n for c, n in want.items() if n > have[c]}
        if not want:
            return None
        left = pr.budget - self.dem_runs
        while sum(n - have[c] for c, n in want.items()) > left and any(n > have[c] for c, n in want.items()):
            want = {c: n - 1 for c, n in want.items() if n - 1 > have[c]}      # shrink to the budget
        if not want:
            return None
        base = pr.specimen.seed
        plan = [(base + j, tuple(c for c, n in want.items() if have[c] <= j < n))
                for j in range(max(want.values()))]
        plan = [(s, c) for s, c in plan if c]
        self.log(f"seed scatter above the tolerance: {sum(len(c) for _, c in plan)} more runs at the same point "
                 "(" + "; ".join(f"{condition_label(c)}: {n} seeds" for c, n in want.items())
                 + ", kept in later rounds)")
        self.seeds_by_condition.update(want)
        self.seed_statistics(factors, "more validation seeds", pr.budget - self.dem_runs, plan)
        return self.validate(factors, pr.budget - self.dem_runs)      # every seed so far: no new run

    def _miss_within_noise(self, rows) -> bool:
        """Could every miss of the tolerance be seed noise (within 2 standard errors of the
        validated mean)?  Then more seeds, not another point, is what the match needs."""
        tol = self.project.tolerance
        for r in rows:
            e = r.get("relative_error")
            if e is None or abs(e) <= tol:
                continue
            se, meas = r.get("simulated_se"), r.get("measured")
            if se is None or not meas or abs(e) - tol > 2 * se / abs(meas):
                return False
        return True

    def validate_and_judge(self, factors: dict, plan=None, desc: str = "validation", offsets: dict | None = None,
                           paired: bool = False):
        """Validation runs at ``factors``, judged; more seeds at the same point when the match
        is not resolved and every miss is within the seed noise (not for a probe, ``plan``
        given; ``offsets``: runs taken to the mean packing, ``seed_statistics``; ``paired``:
        see ``validate``).  Returns (rows, failed runs, rms error, ok, resolution, resolved)."""
        rows, failed = self.validate(factors, self.project.budget - self.dem_runs, plan, desc, offsets, paired)
        err, ok, res, resolved = self._judge(rows)
        if resolved is False and plan is None and (ok or self._miss_within_noise(rows)):
            more = self._more_seeds(factors, rows, res)
            if more:
                rows, more_failed = more
                failed = failed + more_failed
                err, ok, res, resolved = self._judge(rows)
        if plan is None:
            self._reseed(rows)
        return rows, failed, err, ok, res, resolved

    # -- loop ----------------------------------------------------------------------------
    def run(self) -> Calibration:
        """Calibrate.  Returns a Calibration (``complete`` False when the budget or a failure
        stopped it after at least one validated point); raises CalibrationStopped with what
        was computed when no point could be validated."""
        space, why = (None, "method full") if self.method == "full" else ScaledSpace.of(self.project, self.measurements)
        if self.method == "scaled" and space is None:
            raise ValueError(f"the scaled method does not apply: {why}")
        self.space = space
        if space is None:
            from yadecal.calibration.full_loop import FullLoop
            return self.hold_out(FullLoop(self).run())
        from yadecal.calibration.scaled_loop import ScaledLoop
        return self.hold_out(ScaledLoop(self).run(space))

    def unseen_seeds(self) -> list[int]:
        """The hold-out's packings (``unseen_packings`` of them): after every seed a point ran on."""
        first = max([p["seed"] for p in self.points] + [self.project.specimen.seed]) + 1
        return [first + j for j in range(int(self.project.unseen_packings))]

    def hold_out(self, cal: Calibration) -> Calibration:
        """The validated answer run once more, every test on each of the packings no step ran on,
        within the budget; a match fitted on a few small packings can be theirs (granite, session
        12: 21.6 % on packings 1-2, 29.8 % on 3-4).  Not run without a validated answer, or when
        the budget cannot pay for it (the note says so); an interrupt keeps the answer.  Only
        for an answer whose validation met the tolerance: that match is what could be luck."""
        if not self.project.unseen_packings or not cal.validated:
            return cal
        seeds = self.unseen_seeds()
        if not self._judge(cal.comparison)[1]:          # the answer's own validation
            cal.unseen = {"packings": seeds, "note": "not run: the answer is not within the tolerance on its own "
                                                     "validation packings"}
            return cal
        factors = {k: cal.parameters[k] for k in self.project.free}
        plan = self.plan_on(seeds)
        where, need = packings_words(seeds), self.new_runs_for(factors, plan)
        left = self.project.budget - self.dem_runs
        if need > left:
            cal.unseen = {"packings": seeds, "note": f"not run: the answer on {where} needs {need} new DEM runs, "
                                                     f"{left} left in the budget"}
            self.log(f"unseen packings: {cal.unseen['note']}")
            return cal
        validation = [(p["seed"], tuple(p["runs"])) for p in self.points      # the packings the answer ran on
                      if p["factors"] == factors and p["seed"] not in seeds]
        try:
            rows, failed = self.validate(factors, left, plan=plan, desc=f"unseen packings ({where})")
            # from the store: the validation packings with these
            pooled, _ = self.validate(factors, self.project.budget - self.dem_runs, plan=validation + plan,
                                      desc="every packing")
        except BudgetExhausted as exc:            # a validation run that had failed, run again
            cal.unseen = {"packings": seeds, "note": f"not finished: {exc}"}
            return cal
        except KeyboardInterrupt as exc:          # Ctrl-C or SIGTERM: the answer is kept
            cal.interrupted = True
            cal.unseen = {"packings": seeds, "note": "interrupted" + (f" ({exc})" if str(exc) else "")
                          + "; every finished run is in the run store, and the same command resumes from it"}
            return cal
        finally:
            cal.dem_runs, cal.cached_runs = self.dem_runs, self.cached_runs     # runs_used: the answer's own
            cal.points = self.points_record()                                  # the hold-out's runs too
        err, ok, _, _ = self._judge(rows)
        pooled_err, pooled_ok, _, _ = self._judge(pooled)
        # what holds is the answer's mean over every packing (with its standard error); the
        # unseen ones alone carry the scatter of two or three packings
        cal.unseen = {"packings": seeds, "rows": rows, "error": err, "unseen_within_tolerance": ok,
                      "pooled_rows": pooled, "pooled_error": pooled_err, "within_tolerance": pooled_ok,
                      "pooled_packings": len({s for s, _ in validation + plan}), "failed_runs": failed}
        self.log(cal.unseen_lines()[0])
        return cal

    def criterion_words(self) -> str:
        tol = f"{100 * self.project.tolerance:g} %"
        return tol if self.criterion == "each" else f"its uncertainty (|z| <= 2), rms error within {tol}"

    def measured(self, key):
        return next(m.value for m in self.measurements if m.key == key)

    def points_record(self) -> list[dict]:
        """Every evaluated point (factors, seed, responses) as a Calibration keeps it."""
        return [{k: v for k, v in p.items() if k != "runs"} for p in self.points]

    def new_runs_for(self, factors: dict, plan=None) -> int:
        """New DEM runs a validation (or a probe, ``plan``) at ``factors`` would need."""
        n = 0
        for seed, conds in plan or self.validation_plan():
            for c, q in self.requests(factors, seed).items():
                if c in conds and self.lab.store.reusable(q.key(self.lab_for(c[0]).engine.version)) is None:
                    n += 1
        return n

    def finish(self, best, iterations, stop, undone, method) -> Calibration:
        """The Calibration of the best validated point; CalibrationStopped without one."""
        pr = self.project
        plan = self.plan.to_json() if getattr(self, "plan", None) else {}
        pts = self.points_record()
        complete = not undone
        if best is None:
            sentence = ("calibration stopped before any validated point: " + stop
                        + (f" (left undone: {'; '.join(undone)})" if undone else ""))
            guess = self._best_design_guess()
            cal = Calibration(pr, self.measurements, guess, [], float("nan"), self.dem_runs, self.cached_runs,
                              iterations, stop, {}, pts, method, False, undone or ["validation"], plan,
                              validated=False)
            cal.runs_used = len(self.used_keys)
            raise CalibrationStopped(sentence, cal)
        err, factors, rows, res = best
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
        cal = Calibration(pr, self.measurements, self._parameters(factors), rows, err, self.dem_runs,
                          self.cached_runs, iterations, stop, curves, pts, method, complete, undone, plan, res,
                          validation_seed_curves={k: [v[s] for s in sorted(v)] for k, v in seed_curves.items()})
        cal.runs_used = len(self.used_keys)
        warning = resolution_warning(res, rows, pr.tolerance, pr.specimen.n_particles)
        if warning:
            cal.warnings.append(warning)
        return cal

    def _parameters(self, factors: dict) -> dict:
        pr = self.project
        material = pr.material(factors)
        if all(pr.engine_of(c[0]) == "liggghts" for c in self.conditions):   # no YADE test: the
            material = {k: v for k, v in pr.granular_material(factors).items() if k in MATERIAL}  # shared names
        return {**material, **{k: v for k, v in factors.items() if k not in material}}   # + packing factors

    def _best_design_guess(self) -> dict:
        """Free values of the evaluated point closest to the measurements (unvalidated), or
        the centre of the ranges."""
        best, score = None, math.inf
        for p in self.points:
            e = rms(relative_error(p["responses"][m.key], m.value) for m in self.measurements)
            if math.isfinite(e) and e < score:
                best, score = p["factors"], e
        if best is None:
            best = {n: 0.5 * (lo + hi) for n, (lo, hi) in self.project.free.items()}
        try:
            return self._parameters(best)
        except Exception:       # noqa: BLE001 - a guess is only informative
            return dict(best)


def condition_label(c: Condition) -> str:
    """'ucs 0 MPa', 'triaxial_compression 5 MPa dip 30': how a run's condition is named."""
    return f"{c[0]} {c[1] / 1e6:g} MPa" + (f" dip {c[2]:g}" if c[2] is not None else "")
