"""What a calibration returns and how validated points are ranked.

``Calibration`` is the result object (statsmodels-style: it knows its own ``summary()`` and
JSON), ``Iteration`` one round of a loop; ``better`` and ``trusted_error`` decide which
validated point a loop keeps.  Both loops (``full_loop``, ``scaled_loop``) and the
``Calibrator`` (``calibrate``) use them; nothing here runs a DEM.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field

from yadecal.calibration.measurements import Measurements
from yadecal.calibration.project import Project
from yadecal.stats.problem import Problem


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
    resolved: bool | None = None   # every validated mean's seed standard error within tolerance
    kind: str = "validation"       # or "probe": the optimum run on the design's packing only
    runs_used: int = 0             # distinct DEM runs the calibration had used by the end of it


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
    points: list = field(default_factory=list)               # every evaluated (factors, seed, responses), hold-out's too
    method: str = "full"                 # "scaled" (dimensionless design) or "full" (every factor)
    complete: bool = True                # False: stopped by the budget or a failure before the end
    left_undone: list = field(default_factory=list)          # what the stop left undone
    plan: dict = field(default_factory=dict)                 # BudgetPlan.to_json()
    resolution: dict = field(default_factory=dict)           # key -> seed scatter vs tolerance
    intervals: dict = field(default_factory=dict)            # parameter_intervals() output
    out_of_reach: list = field(default_factory=list)         # quantities the model cannot reach
    verdict: str = ""                                        # the out-of-reach sentence
    warnings: list = field(default_factory=list)
    scaling: dict = field(default_factory=dict)              # ScaledSpace.to_json()
    validated: bool = True               # False: no validation run succeeded (parameters = a guess)
    validation_seed_curves: dict = field(default_factory=dict)   # condition label -> curve paths, by seed
    runs_used: int = 0                   # distinct DEM runs behind the answer (new or from the store)
    # the answer on packings no step ran on (Calibrator.hold_out): packings, rows, error,
    # within_tolerance, or a note why it was not run
    unseen: dict = field(default_factory=dict)
    interrupted: bool = False            # Ctrl-C or SIGTERM during the hold-out (the answer is kept)

    @property
    def converged(self) -> bool:
        return bool(self.iterations) and self.iterations[-1].within_tolerance and \
            self.iterations[-1].resolved is not False

    @property
    def packings_used(self) -> list[int]:
        """Every packing a run of this calibration used (its points, the hold-out's included).
        A later step's "packings no step ran on" come after these."""
        return sorted({p["seed"] for p in self.points})

    @property
    def resolved(self) -> bool | None:
        vals = [v.get("resolved") for v in self.resolution.values() if v.get("resolved") is not None]
        return all(vals) if vals else None

    def to_json(self) -> dict:
        return {"parameters": self.parameters, "comparison": self.comparison, "error": self.error,
                "dem_runs": self.dem_runs, "cached_runs": self.cached_runs,
                "iterations": [{"iteration": it.number, "kind": it.kind, "error": it.error,
                                "within_tolerance": it.within_tolerance, "resolved": it.resolved,
                                "bounds": {f.name: [f.low, f.high] for f in it.problem.factors},
                                "optimum": it.optimum, "design_points": it.design_points,
                                "dem_runs": it.dem_runs, "runs_used": it.runs_used,
                                "surfaces": {k: {"r2": s.r2, "adj_r2": s.adj_r2, "pred_r2": s.pred_r2}
                                             for k, s in it.surfaces.items()},
                                "failed_runs": it.failed_runs}
                               for it in self.iterations],
                "converged": self.converged, "stop_reason": self.stop_reason,
                "runs_used": self.runs_used, "method": self.method, "complete": self.complete,
                "incomplete": not self.complete,
                "left_undone": self.left_undone, "validated": self.validated,
                "plan": self.plan, "resolution": self.resolution, "resolved": self.resolved,
                "parameter_intervals": self.intervals.get("intervals", {}),
                "identifiability": {k: v for k, v in self.intervals.items() if k != "intervals"},
                "out_of_reach": self.out_of_reach, "verdict": self.verdict, "warnings": self.warnings,
                "scaling": self.scaling, "unseen_packings": self.unseen, "interrupted": self.interrupted,
                "packings_used": self.packings_used,
                "project": self.project.to_dict(), "measurements": self.measurements.path}

    def summary(self) -> str:
        engines = {self.project.engine_of(c[0]) for c in self.measurements.conditions()}
        model = "the LIGGGHTS granular model" if engines == {"liggghts"} else self.project.model
        state = "" if self.complete else " (INCOMPLETE)"
        lines = [f"calibration of {model} ({', '.join(self.project.free)}){state}, "
                 f"{len(self.iterations)} iteration(s), {self.dem_runs} new DEM runs, "
                 f"{self.cached_runs} from the store; {self.stop_reason}",
                 f"rms relative error of the validation runs: {100 * self.error:.2f} %", "parameters:"]
        ints = self.intervals.get("intervals", {})
        for k in self.project.free:
            ci = ints.get(k)
            ci_text = "" if not ci else (f"  95 % interval [{ci['low']:.4g}, {ci['high']:.4g}]"
                                         + ("" if ci["identified"] else "  (not identified by these measurements)"))
            lines.append(f"  {k:24s} {self.parameters[k]:.6g}{ci_text}")
        lines.append(f"{'measured quantity':52s} {'measured':>10s} {'simulated':>10s} {'± seeds':>8s} "
                     f"{'± mean':>8s} {'error':>8s} {'z':>6s}")
        for row in self.comparison:
            sim, err = row["simulated"], row["relative_error"]
            sim_text = "-" if sim is None else f"{sim:.4g}"
            err_text = "-" if err is None else f"{100 * err:+.2f}%"
            se = row.get("simulated_se")
            z = row.get("z")
            lines.append(f"{row['label']:52s} {row['measured']:10.4g} {sim_text:>10s} "
                         f"{(row['simulated_std'] or 0):8.3g} {('-' if se is None else f'{se:.3g}'):>8s} "
                         f"{err_text:>8s} {('-' if z is None else f'{z:+.1f}'):>6s}")
        paired = [r for r in self.comparison if r.get("paired_seeds")]
        if paired:
            lines.append(f"paired validation of {', '.join(r['label'] for r in paired)}: {paired[0]['seeds']} "
                         f"packings at this point, each run taken to the mean of {paired[0]['paired_seeds']} "
                         "packings by their offsets at other points (± seeds: the packings' scatter; ± mean: the "
                         "corrected runs' and the reference's)")
        lines += self.unseen_lines()
        lines += [f"warning: {w}" for w in self.warnings]
        if self.verdict:
            lines.append(self.verdict)
        if not self.complete:
            lines.append("left undone: " + "; ".join(self.left_undone))
        return "\n".join(lines)

    def unseen_lines(self) -> list[str]:
        """What the hold-out read: the answer's rms error on packings no step ran on, and each
        quantity's error there."""
        u = self.unseen
        if not u:
            return []
        if "rows" not in u:
            return [f"unseen packings: {u.get('note', 'not run')}"]
        where = packings_words(u["packings"])
        lines = [f"the answer on {where}, which no step ran on: rms error {100 * u['error']:.2f} % "
                 f"(validation {100 * self.error:.2f} %); over all {u['pooled_packings']} packings "
                 f"{100 * u['pooled_error']:.2f} %: "
                 + ("the match holds" if u["within_tolerance"] else
                    "NOT within the tolerance: the validation's match rests on its packings")]
        lines.append(f"  {'measured quantity':50s} {where:>14s} {'all packings':>13s} {'± seeds':>8s} {'± mean':>8s}")
        for row, all_ in zip(u["rows"], u["pooled_rows"]):
            lines.append(f"  {row['label']:50s} {_pct(row['relative_error']):>14s} {_pct(all_['relative_error']):>13s} "
                         f"{_rel(all_, 'simulated_std'):>8s} {_rel(all_, 'simulated_se'):>8s}")
        return lines


def _pct(x) -> str:
    return "-" if x is None else f"{100 * x:+.2f}%"


def _rel(row, key) -> str:
    """A row's seed sd or standard error relative to its mean."""
    v, mean = row.get(key), row.get("simulated")
    return "-" if v is None or not mean else f"{100 * v / abs(mean):.1f}%"


def packings_words(seeds: list) -> str:
    """'packing 4' or 'packings 4–5'."""
    return f"packing {seeds[0]}" if len(seeds) == 1 else f"packings {seeds[0]}–{seeds[-1]}"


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


def better(rows: list, err: float, best, res: dict | None = None) -> bool:
    """Is this validated point better than ``best`` (err, factors, rows, resolution)?  A
    validation over several seeds beats a one-packing probe; then a resolved match (every
    seed standard error within the tolerance) beats an unresolved one, however lucky; between
    unresolved ones the lower ``trusted_error`` (a mean of 11 seeds is not beaten by a lucky
    mean of 3, a paired mean of 3 can beat it), else more seeds; then the lower rms error."""
    if best is None:
        return True

    def rank(rows_, res_):
        flags = [v.get("resolved") for v in (res_ or {}).values() if v.get("resolved") is not None]
        n = min((r["seeds"] for r in rows_), default=0)
        return (n > 1, bool(flags) and all(flags))

    new, old = rank(rows, res), rank(best[2], best[3])
    if new != old:
        return new > old
    if not new[1]:           # neither resolved: the error each can be trusted to, if known
        trusted, trusted_best = trusted_error(rows), trusted_error(best[2])
        if trusted is not None and trusted_best is not None:
            return trusted < trusted_best
        n, n_best = row_seeds(rows[0]), row_seeds(best[2][0])
        if n != n_best:
            return n > n_best
    return err < best[0]


def trusted_error(rows: list) -> float | None:
    """rms over the quantities of sqrt(error^2 + (standard error / measured)^2): how small the
    error of a validated mean can be trusted to be - a lucky mean of few seeds has a large
    standard error, a paired one a small one; None when a standard error is missing."""
    terms = []
    for r in rows:
        e, se, meas = r.get("relative_error"), r.get("simulated_se"), r.get("measured")
        if e is None or se is None or not meas:
            return None
        terms.append(e * e + (se / abs(meas)) ** 2)
    return math.sqrt(sum(terms) / len(terms)) if terms else None


def row_seeds(row: dict) -> int:
    """The seeds behind one validated quantity: its runs, or for a paired validation the
    seeds whose scatter equals its standard error (``effective_seeds``)."""
    return row.get("effective_seeds") or row["seeds"]


def seeds_behind(rows: list) -> int:
    """The seeds behind a validation's least replicated quantity (``row_seeds``)."""
    return min((row_seeds(r) for r in rows), default=0)


def fmt(factors: dict) -> str:
    return ", ".join(f"{k}={v:.4g}" for k, v in factors.items())
