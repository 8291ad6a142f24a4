"""The screen of a diagnosis: what both ways of screening share.

Each effect runs at three levels (``LEVELS``: 1/3, 2/3 and all of the way from 'off' to the
top of its range; every parameter of a multi-parameter effect together) on one packing, around
the re-fitted base; a level whose runs failed or read a Poisson's ratio above 0.5 is dropped.
Its response is then projected: the error the candidate would give with the base re-tuned.
Pairs of effects are projected from their single screens (no new run).  The projection only
orders what to run; the check (``check``) runs the best at their projected optimum on one
packing and re-tunes them there, and the candidates are ranked by that checked error.

Two screens, one interface (``screen_singles``, ``project_pairs``, ``check``):
``LinearScreen`` (linear_screen.py: PCHIP curves, a linear re-tune of the base, checks that
re-fit each candidate on its own Jacobian) and ``ScaledScreen`` (scaled_screen.py, ``confirm_by="scaled"``: closed-form
bond-strength and contact-modulus scales and the base's dimensionless factors).  A screen runs
through its diagnoser's DEM entry points (``_rel``, ``_runs``: the budget, the run store) and
keeps what it finds in the diagnoser's ``_state``, so that a stop keeps what ran.
"""
from __future__ import annotations

import itertools
from abc import ABC, abstractmethod

import numpy as np

from yadecal.calibration.project import Project
from yadecal.diagnosis.effects import get
from yadecal.diagnosis.results import Candidate, penalised
from yadecal.diagnosis.scaled_refit import POISSON_MAX, factor_words, fmt as _fmt, not_physical

LEVELS = (1 / 3, 2 / 3, 1.0)


def physical(measurements, r: np.ndarray) -> bool:
    """False when a run gave a Poisson's ratio above 0.5: no elastic solid has one; the
    lateral gauge saw the specimen dilate (bonds across gaps at 1.6 gave 1.48 on the
    granite).  Such a level is dropped from the screen like a failed run."""
    return not_physical(measurements, r, expected=np.zeros(len(r), dtype=bool)) is None


def levels_ran(measurements, rs: list, fin: np.ndarray) -> tuple[list, list]:
    """The screen levels whose runs gave every quantity the base gave (``fin``) and a physical
    reading: ([0, those levels...], one flag per level of LEVELS)."""
    ran = [bool(np.all(np.isfinite(r[fin]))) and physical(measurements, r) for r in rs]
    return [0.0] + [t for t, k in zip(LEVELS, ran) if k], ran


def start_from_singles(pair: Candidate, a: Candidate, b: Candidate, base_names):
    """Start ``pair`` where its two singles were checked: the better one's (``a``) base
    point (``base_names``), each effect at its own checked value."""
    names = set(base_names)
    pair.screened_point = {**a.screened_point,
                           **{k: v for k, v in b.screened_point.items() if k not in names}}
    pair.thetas = [(a if e == a.effects[0] else b).thetas[0] for e in pair.effects]


class Screen(ABC):
    """The screen's loops over the effects and their pairs; a subclass says how a level is run
    (``run_levels``), what its response keeps (``response``) and how responses are projected
    (``projection``), and supplies the check."""

    pair_words = ""             # how a pair's projection adds its singles, after "responses added"
    refits = False              # the check re-fits a candidate (its confirmation then only compares)

    def __init__(self, diagnoser, project: Project):
        self.diagnoser = diagnoser
        self.project = project  # the project the screen re-tunes the base in

    # -- what each screen supplies ------------------------------------------------------------
    def prepare(self, base_point: dict):
        """Before the first effect is screened (nothing for the linear screen)."""

    @abstractmethod
    def run_levels(self, project: Project, points: list, desc: str) -> tuple[list, list | None]:
        """The relative residuals at each level's point, and the runs if the screen keeps them."""

    def response(self, levels: list, shift: np.ndarray, runs: list | None, ran: list) -> dict:
        """What a single screen keeps of the levels that ran: their levels and residual shifts."""
        return {"levels": levels, "shift": shift}

    @abstractmethod
    def projection(self, base_point: dict, r_base: np.ndarray, J: np.ndarray, responses: list, effects: list) -> dict:
        """The projection of the effects' responses: error, theta (one per effect), point."""

    def projection_words(self, best: dict) -> str:
        """What a single's evidence adds about its projection (nothing for the linear screen)."""
        return ""

    def ready_pair(self, pair: Candidate, singles: list[Candidate]):
        """A pair chosen to be checked, before its check (nothing for the linear screen)."""

    @abstractmethod
    def check(self, c: Candidate | None, base_point: dict, r_base: np.ndarray, J: np.ndarray,
              steps: int) -> tuple[dict, np.ndarray]:
        """Run ``c``'s projected optimum (None: the base) on the screen packing and re-tune it
        there; the better point and its residual (for a candidate: ``checked_error`` set)."""

    @abstractmethod
    def check_words(self, steps: int) -> str:
        """How the check re-tunes the base, for the log."""

    def check_seeds(self) -> list[int]:
        """The packings the check runs its points on (the screen's, for the scaled screen)."""
        return [self.diagnoser.seed]

    def level_start(self, c: Candidate):
        """Where to check a single the projection left off, and the error predicted there; None:
        from its first screen level."""
        return None

    @abstractmethod
    def check_points(self, checked: int, steps: int, pairs: bool, base_parameters: int = 0,
                     effect_parameters: int = 1) -> int:
        """Points the check runs at most (the budget plan)."""

    def effect_points(self, effect) -> int:
        """Check points a checked single's own part costs (the budget plan): its parameters."""
        return effect.n_parameters

    def factor_points(self) -> int:
        """Points the screen runs for the base's factors (the budget plan)."""
        return 0

    # -- the loops ----------------------------------------------------------------------------
    def screen_singles(self, base_point: dict, r_base: np.ndarray, J: np.ndarray, pointed: set) -> list[Candidate]:
        """Every effect at the three levels around ``base_point``, compare's candidates
        (``pointed``) first, each projected; the candidates, also in ``_state["cands"]``."""
        d = self.diagnoser
        cands = d._state["cands"]          # filled as it goes: a budget stop keeps what ran
        n, k_base = len(d.measurements), len(d.project.free)
        self.prepare(base_point)
        for name in sorted(d.effects, key=lambda e: e not in pointed):    # compare's candidates first
            e = get(name)
            ok, why = d.applicable(name)
            c = Candidate((name,), list(e.free), applicable=ok, pointed_at=name in pointed)
            if name in pointed:
                c.evidence.append("compare's symptoms point at it")
            cands.append(c)
            if not ok:
                c.evidence.append(f"not applicable: {why}")
                continue
            proj = e.apply(d.project)
            pts = [{**base_point, **e.value_at(t)} for t in LEVELS]
            rs, runs = self.run_levels(proj, pts, f"screen: {name}")
            levels, ran = levels_ran(d.measurements, rs, np.isfinite(r_base))
            if len(levels) == 1:
                c.evidence.append(f"not screened: its runs at {_fmt(e.value_at(LEVELS[0]))} failed")
                continue
            g = np.array([np.zeros_like(r_base)] + [r - r_base for r, k in zip(rs, ran) if k])
            c.response = self.response(levels, g, runs, ran)
            best = self.projection(base_point, r_base, J, [c.response], [e])
            c.projected_factors = best.get("factors")
            c.screened_error = best["error"]
            c.score = penalised(best["error"], k_base + len(c.parameters), n)
            c.screened_point, c.projected_point = best["point"], dict(best["point"])
            c.curves, c.thetas = [(levels, g)], list(best["theta"])
            top = np.nan_to_num(g[-1])
            moved = sorted(zip(d.keys, top), key=lambda t: -abs(t[1]))[:3]
            c.evidence.append(f"screen: at {_fmt(e.value_at(levels[-1]))} it moves "
                              + ", ".join(f"{k} {100 * v:+.1f} %" for k, v in moved)
                              + f"; projected rms error with the base re-tuned {100 * best['error']:.1f} %"
                              + self.projection_words(best))
            if best["theta"][0] == 0.0:
                c.evidence.append("the screen's optimum leaves it off: it does not lower the error")
            d.log(f"screened {name}: projected rms error {100 * best['error']:.1f} % ({_fmt(c.screened_point)})")
            failed = [t for t, k in zip(LEVELS, ran) if not k]
            if failed:
                c.evidence.append("the runs at " + ", ".join(_fmt(e.value_at(t)) for t in failed)
                                  + f" failed (or gave a Poisson's ratio above {POISSON_MAX:g}), so it was screened only up to {_fmt(e.value_at(levels[-1]))}")
        return cands

    def project_pairs(self, singles: list[Candidate], base_point, r_base, J) -> list[Candidate]:
        """Every pair of screened singles (of one model), projected from the two single screens."""
        d = self.diagnoser
        pool = [c for c in singles if c.response is not None]
        out = []
        for a, b in itertools.combinations(pool, 2):
            ea, eb = get(a.effects[0]), get(b.effects[0])
            if ea.model and eb.model and ea.model != eb.model:
                continue
            best = self.projection(base_point, r_base, J, [a.response, b.response], [ea, eb])
            c = Candidate((ea.name, eb.name), a.parameters + b.parameters,
                          pointed_at=a.pointed_at and b.pointed_at)
            c.screened_error = best["error"]
            c.screened_point, c.projected_point = best["point"], dict(best["point"])
            c.projected_factors = best.get("factors")
            c.curves, c.thetas = [(a.response["levels"], a.response["shift"]),
                                  (b.response["levels"], b.response["shift"])], list(best["theta"])
            c.evidence.append("pair projected from the two single screens (responses added"
                              + self.pair_words
                              + f", no new run): rms error {100 * best['error']:.1f} % at "
                              + _fmt({**ea.value_at(best["theta"][0]), **eb.value_at(best["theta"][1])})
                              + (f", the base's factors {factor_words(best['factors'])}"
                                 if best.get("factors") else ""))
            out.append(c)
            d.log(f"pair {c.effect}: projected rms error {100 * best['error']:.1f} % ({_fmt(c.screened_point)})")
        return out
