"""What a diagnosis finds, and the one measure it judges by.

One measure of fit, everywhere: the rms relative error e over the n measured quantities
(what the tables print).  Its penalised form, used to rank and to judge, is the Gaussian BIC
with unknown common variance, ``n ln(e^2) + k ln n`` (k free parameters): an effect with m
extra parameters earns its place only if its error falls below ``e_ref n^(-m / 2n)``
(``required_error``), and every sentence that says so quotes those two errors.

``Candidate``: one effect or a pair, with what the screen projected, the check ran on one
packing, the confirmation ran on the validation packings and the hold-out read on packings
no step had run on.  ``Diagnosis``: the verdict (one
of ``VERDICTS``), the ranking and the words; both write themselves to diagnosis.json.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from yadecal.diagnosis.compare import Comparison
from yadecal.lab.specimen import bond_coordination_number

VERDICTS = ("base_fits", "effect_missing", "unexplained", "undecided")


def penalised(error: float, k: int, n: int) -> float:
    """The one score: n ln(e^2) + k ln n (BIC with unknown common variance)."""
    return n * math.log(max(error, 1e-12) ** 2) + k * math.log(max(n, 2))


def required_error(reference_error: float, extra_parameters: int, n: int) -> float:
    """The error below which ``extra_parameters`` more parameters earn their penalty."""
    return reference_error * max(n, 2) ** (-extra_parameters / (2 * max(n, 2)))


def bic(chi2: float, k: int, n: int) -> float:       # kept for callers of the old score
    return chi2 + k * math.log(max(n, 2))


@dataclass
class Candidate:
    effects: tuple
    parameters: list
    screened_error: float | None = None
    confirmed_error: float | None = None
    score: float | None = None           # penalised(confirmed or else projected error)
    evidence: list = field(default_factory=list)
    applicable: bool = True
    pointed_at: bool = False             # compare's symptoms point at it
    calibration: object = None           # the confirming Calibration (recalibration only)
    comparison: Comparison | None = None
    screened_point: dict | None = None   # the screen's optimum: re-fitted base + effect values (the check moves it to its best point)
    projected_point: dict | None = None  # the screen's projected optimum, as projected (screened_point moves on)
    confirmed_point: dict | None = None
    earns_penalty: bool | None = None
    explains: bool | None = None
    response: dict | None = None         # screen: levels and responses (for pairs)
    judgement: str = ""                  # earns its penalty / explains, against the final reference
    curves: list | None = None           # screen responses (levels, shift) of each effect
    thetas: list | None = None           # the screen's optimum along each effect's path
    checked_error: float | None = None   # run (one packing) at the screen's optimum, then re-fitted
    projected_factors: dict | None = None   # scaled screen: the base's dimensionless factors its projection chose
    # the confirmed point on packings no step of the diagnosis ran on (Diagnoser.hold_out), the
    # reference there, and whether the explanation held on them
    unseen_comparison: Comparison | None = None
    unseen_reference_error: float | None = None
    holds_unseen: bool | None = None
    unseen_judgement: str = ""          # why it holds there or not (diagnose.holds_on_unseen)

    @property
    def unseen_error(self) -> float | None:
        return self.unseen_comparison.error if self.unseen_comparison is not None else None

    @property
    def effect(self) -> str:
        return " + ".join(self.effects)

    @property
    def ranked_error(self) -> float | None:
        """The error the screen ranks by: run and re-tuned by the check if checked, else projected."""
        return self.checked_error if self.checked_error is not None else self.screened_error

    def rank_key(self):
        """Checked candidates before those only projected, then by the penalised score."""
        return (self.checked_error is None, self.score if self.score is not None else math.inf)

    @property
    def is_pair(self) -> bool:
        return len(self.effects) > 1

    def to_json(self) -> dict:
        """The candidate for diagnosis.json; an error that is not finite (its check's runs were
        not physical) is null there, with checked_physical false."""
        def number(x):
            return x if x is None or math.isfinite(x) else None
        return {"effect": self.effect, "effects": list(self.effects), "parameters": self.parameters,
                "screened_error": number(self.screened_error), "checked_error": number(self.checked_error),
                "checked_physical": self.checked_error is None or math.isfinite(self.checked_error),
                "confirmed_error": number(self.confirmed_error),
                "score": number(self.score), "earns_penalty": self.earns_penalty, "explains": self.explains,
                "applicable": self.applicable, "pointed_at_by_compare": self.pointed_at,
                "screened_point": self.screened_point, "projected_point": self.projected_point,
                "confirmed_parameters": self.confirmed_point,
                "projected_factors": self.projected_factors,
                "unseen_error": number(self.unseen_error), "unseen_reference_error": number(self.unseen_reference_error),
                "holds_on_unseen_packings": self.holds_unseen, "unseen_judgement": self.unseen_judgement,
                "unseen_rows": self.unseen_comparison.rows if self.unseen_comparison is not None else [],
                "evidence": "; ".join(self.evidence + ([self.judgement] if self.judgement else [])),
                "specimens": self.comparison.specimens if self.comparison is not None else [],
                "rows": self.comparison.rows if self.comparison is not None else []}   # per quantity, confirmed


def not_ruled_out(named: Candidate, candidates: list) -> tuple[list, list, float | None]:
    """What the verdict cannot exclude beside the ``named`` candidate.

    The check resolves no better than the named candidate's own change from the check's
    packings to all the validation packings (``spread`` = |confirmed - checked|): another candidate
    checked within that spread of the named one's checked error is not ruled out, and an
    applicable single effect that compare pointed at but nothing ran past its screen is not
    ruled out either.  Returns (those checked, those never checked, spread)."""
    if named.checked_error is None or named.confirmed_error is None or not math.isfinite(named.checked_error):
        return [], [], None
    spread = abs(named.confirmed_error - named.checked_error)
    close = [c for c in candidates if c is not named and c.checked_error is not None
             and math.isfinite(c.checked_error) and c.checked_error <= named.checked_error + spread]
    unchecked = [c for c in candidates if not c.is_pair and c.applicable and c.pointed_at
                 and c.checked_error is None and c.confirmed_error is None]
    return close, unchecked, spread


@dataclass
class Diagnosis:
    verdict: str
    baseline: Comparison | None
    reference: Comparison | None          # the best base version (as given or re-fitted)
    reference_name: str
    missing_effect: str | None
    ranking: list
    dem_runs: int
    budget: int
    complete: bool = True
    stopped: str | None = None
    explanation: list = field(default_factory=list)
    best_partial: list = field(default_factory=list)
    n_quantities: int = 0
    k_base: int = 0
    base_refit_point: dict | None = None
    warnings: list = field(default_factory=list)
    interrupted: bool = False             # stopped by Ctrl-C or SIGTERM
    left_undone: list = field(default_factory=list)   # the plan's phases not finished
    plan: dict = field(default_factory=dict)          # new DEM runs per phase at most, as said
    cached_runs: int = 0                  # runs read from the run store, not run again
    base_projection: dict | None = None   # scaled screen: the base re-tuned alone (factors, scales), projected
    not_ruled_out: list = field(default_factory=list)  # effect_missing: candidates the runs cannot exclude
    checked_on: str = "one packing"       # where the checks ran ('packings 1–2')
    unseen_packings: list = field(default_factory=list)   # the hold-out's packings (seeds)

    @property
    def baseline_error(self) -> float | None:
        return self.baseline.error if self.baseline else None

    @property
    def reference_error(self) -> float | None:
        return self.reference.error if self.reference else None

    @property
    def baseline_score(self) -> float | None:
        return penalised(self.reference.error, self.k_base, self.n_quantities) if self.reference else None

    def to_json(self) -> dict:
        return {"verdict": self.verdict, "complete": self.complete, "stopped": self.stopped,
                "interrupted": self.interrupted, "left_undone": self.left_undone, "plan": self.plan,
                "runs_from_store": self.cached_runs,
                "measure": "rms relative error; penalised score n ln(e^2) + k ln n",
                "missing_effect": self.missing_effect, "best_partial_candidates": self.best_partial,
                "not_ruled_out": self.not_ruled_out, "checked_on": self.checked_on,
                "unseen_packings": self.unseen_packings,
                "baseline_error": self.baseline_error, "reference": self.reference_name,
                "reference_error": self.reference_error, "baseline_score": self.baseline_score,
                "base_refit_point": self.base_refit_point, "base_projection": self.base_projection,
                "ranking": [c.to_json() for c in self.ranking], "dem_runs": self.dem_runs,
                "budget": self.budget, "explanation": self.explanation, "warnings": self.warnings,
                "baseline_findings": self.baseline.findings if self.baseline else [],
                "baseline_candidates": self.baseline.candidates if self.baseline else [],
                "baseline_specimens": self.baseline.specimens if self.baseline else []}


def specimens_of(points: list) -> list[dict]:
    """Every specimen a comparison ran on: test, seed, spheres, porosity, bond coordination number."""
    out, seen = [], set()
    for p in points:
        for cond, run in p["runs"].items():
            if run is None or not getattr(run, "ok", False) or run.key in seen:
                continue
            seen.add(run.key)
            pr = run.properties
            out.append({"test": cond[0], "confining_pressure_MPa": cond[1] / 1e6, "seed": p["seed"],
                        "spheres": pr.get("n_particles"), "porosity": pr.get("porosity"),
                        "bond_coordination_number": bond_coordination_number(pr.get("n_bonds"),
                                                                             pr.get("n_particles"))})
    return out
