"""Designed experiments in coded units.

Every design is built in *coded* units (-1 = factor low, +1 = factor high, 0 = centre;
axial points of a rotatable central composite design lie beyond +-1) and converted
to actual units only through :class:`~yadecal.stats.problem.Problem`.  pyDOE3 supplies the
classical designs; this module adds what pyDOE3 lacks: a choice of where the centre
points go, orthogonal arrays built by GF(p) arithmetic for any prime number of
levels, a strength check for orthogonal arrays, and packing seeds for replicates.

>>> from yadecal.stats.problem import Problem
>>> p = Problem.from_dict({"A": (50, 150), "B": (20, 60), "C": (1, 3)})
>>> d = make_design(p, "box_behnken", center_points=5)
>>> d.n, int(d.is_centre.sum())
(17, 5)

Replicates and packing seeds
----------------------------
A DEM run is deterministic: the same micro-parameters on the same particle packing
give the same macro-response to the last digit.  Replicated runs (typically the centre
points) repeated on one packing therefore give *zero pure error*, and the lack-of-fit
test becomes untestable.  Replicates must be run on *different packings*:
:meth:`Design.with_seeds` gives every replicate of a design point its own packing
seed, so that pure error measures the packing-to-packing scatter of the model.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass, replace
from typing import Sequence

import numpy as np
import pandas as pd
import pyDOE3

from yadecal.stats.problem import Problem, as_problem


@dataclass(frozen=True)
class Design:
    """A design matrix in coded units over a :class:`Problem`.

    ``seeds`` holds one packing seed per run once :meth:`with_seeds` was called.
    """

    problem: Problem
    coded: np.ndarray
    kind: str
    is_centre: np.ndarray
    seeds: np.ndarray | None = None

    @property
    def actual(self) -> np.ndarray:
        """The runs in actual units, (n, k)."""
        return self.problem.to_actual(self.coded)

    @property
    def n(self) -> int:
        return int(self.coded.shape[0])

    def with_seeds(self, base_seed: int, vary: str = "replicates") -> "Design":
        """Assign a packing seed to every run.

        ``vary="replicates"`` (default): the first occurrence of each design point uses
        ``base_seed`` and its j-th repeat ``base_seed + j``; runs at different points
        share the packing, so factor effects are not blurred by packing scatter, while
        the replicates (centre points) estimate that scatter as pure error.
        ``vary="all"``: run i gets ``base_seed + i``, every run its own packing.
        """
        if vary == "all":
            seeds = base_seed + np.arange(self.n)
        elif vary == "replicates":
            seen: dict[tuple, int] = {}
            seeds = np.empty(self.n, dtype=int)
            for i, row in enumerate(np.round(self.coded, 9)):
                key = tuple(row)
                seeds[i] = base_seed + seen.get(key, 0)
                seen[key] = seen.get(key, 0) + 1
        else:
            raise ValueError(f"vary must be 'replicates' or 'all', got {vary!r}")
        return replace(self, seeds=np.asarray(seeds, dtype=int))

    def to_frame(self) -> pd.DataFrame:
        """One row per run: run number, actual factor values, coded values, centre flag, seed."""
        df = pd.DataFrame(self.actual, columns=self.problem.names)
        df.insert(0, "run", np.arange(1, self.n + 1))
        for j, name in enumerate(self.problem.names):
            df[f"{name}_coded"] = self.coded[:, j]
        df["is_centre"] = self.is_centre
        if self.seeds is not None:
            df["seed"] = self.seeds
        return df


# -- orthogonal arrays ---------------------------------------------------------

def _is_prime(p: int) -> bool:
    return p >= 2 and all(p % q for q in range(2, int(p ** 0.5) + 1))


def gf_orthogonal_array(levels: int) -> np.ndarray:
    """The Rao-Hamming orthogonal array OA(p^2, p+1, p, 2) for a prime ``p`` levels.

    Runs are indexed by (i, j) in GF(p)^2; the columns are i and j + m*i (mod p) for
    m = 0 ... p-1.  Any two columns form an invertible linear map of (i, j), so every
    level pair occurs exactly once: for p = 5 this is the Taguchi L25(5^6).
    Level codes are 0 ... p-1.
    """
    p = int(levels)
    if not _is_prime(p):
        raise ValueError(f"GF(p) construction needs a prime number of levels, got {levels}; "
                         f"use a catalogue array (array='L16(4^5)', ...) for prime powers")
    i, j = np.divmod(np.arange(p * p), p)
    cols = [i] + [(j + m * i) % p for m in range(p)]
    return np.column_stack(cols).astype(int)


def is_orthogonal_array(matrix, strength: int = 2) -> bool:
    """True if every set of ``strength`` columns holds each level combination equally often.

    Works for mixed-level arrays (levels are the distinct values of each column).
    """
    a = np.asarray(matrix)
    if a.ndim != 2 or a.shape[1] < strength:
        raise ValueError(f"need a 2-D array with at least {strength} columns, got shape {a.shape}")
    n = a.shape[0]
    levels = [np.unique(a[:, j]) for j in range(a.shape[1])]
    for cols in itertools.combinations(range(a.shape[1]), strength):
        cells = int(np.prod([len(levels[c]) for c in cols]))
        if n % cells:
            return False
        _, counts = np.unique(a[:, cols], axis=0, return_counts=True)
        if len(counts) != cells or np.any(counts != n // cells):
            return False
    return True


def _codes_to_unit_interval(codes: np.ndarray, n_levels: int) -> np.ndarray:
    """Level codes 0 ... s-1 -> evenly spaced coded values -1 ... +1."""
    return -1.0 + 2.0 * codes / (n_levels - 1)


# -- builders: each returns coded (n, k) for a problem of k factors ---------------

def _box_behnken(k, center_points=None):
    if k < 3:
        raise ValueError(f"a Box-Behnken design needs at least 3 factors, the problem has {k}: "
                         "use central_composite (or fitting_design) for one or two factors")
    return pyDOE3.bbdesign(k, center=center_points)


_CCD_FACES = {"centred": "ccf", "centered": "ccf", "face_centred": "ccf", "ccf": "ccf",
              "rotatable": "ccc", "circumscribed": "ccc", "ccc": "ccc",
              "inscribed": "cci", "cci": "cci"}


def _central_composite(k, face="centred", center_points=4):
    if face not in _CCD_FACES:
        raise ValueError(f"central composite face must be one of {sorted(_CCD_FACES)}, got {face!r}")
    f = _CCD_FACES[face]
    alpha = "orthogonal" if f == "ccf" else "rotatable"
    return pyDOE3.ccdesign(k, center=(0, int(center_points)), alpha=alpha, face=f)


def _full_factorial(k, levels=2):
    levels = [levels] * k if np.isscalar(levels) else list(levels)
    if len(levels) != k or any(int(s) < 2 for s in levels):
        raise ValueError(f"full factorial needs {k} level counts >= 2, got {levels}")
    if all(int(s) == 2 for s in levels):
        return pyDOE3.ff2n(k)
    codes = pyDOE3.fullfact([int(s) for s in levels])
    return np.column_stack([_codes_to_unit_interval(codes[:, j], int(s)) for j, s in enumerate(levels)])


def _fractional_factorial(k, generator):
    coded = pyDOE3.fracfact(generator)
    if coded.shape[1] != k:
        raise ValueError(f"generator {generator!r} defines {coded.shape[1]} factors, the problem has {k}")
    return coded


def _plackett_burman(k):
    return pyDOE3.pbdesign(k)


def _latin_hypercube(k, samples, seed=None, criterion=None):
    unit = pyDOE3.lhs(k, samples=int(samples), criterion=criterion, seed=seed)
    return 2.0 * unit - 1.0


def _orthogonal_array(k, array=None, levels=None, level_values=None, problem=None):
    if (array is None) == (levels is None):
        raise ValueError("orthogonal_array needs exactly one of array='L25(5^6)' (pyDOE3 "
                         "catalogue) or levels=<prime> (GF(p) construction)")
    if array is not None:
        if array not in pyDOE3.list_orthogonal_arrays():
            raise ValueError(f"unknown orthogonal array {array!r}; known: {pyDOE3.list_orthogonal_arrays()}")
        codes = np.asarray(pyDOE3.get_orthogonal_array(array), dtype=int)
    else:
        codes = gf_orthogonal_array(levels)
    if codes.shape[1] < k:
        raise ValueError(f"the array has {codes.shape[1]} columns, the problem has {k} factors")
    codes = codes[:, :k]
    coded = np.empty(codes.shape)
    for j in range(k):
        s = int(codes[:, j].max()) + 1
        name = problem.names[j]
        if level_values is not None and name in level_values:
            vals = np.asarray(level_values[name], dtype=float)
            if len(vals) != s:
                raise ValueError(f"level_values[{name!r}] has {len(vals)} values, the column has {s} levels")
            lo, hi = problem.bounds[j]
            if vals.min() < lo or vals.max() > hi:
                raise ValueError(f"level_values[{name!r}] = {vals.tolist()} leave the bounds [{lo}, {hi}]")
            coded[:, j] = 2.0 * (vals[codes[:, j]] - lo) / (hi - lo) - 1.0
        else:
            coded[:, j] = _codes_to_unit_interval(codes[:, j], s)
    return coded


_BUILDERS = {
    "box_behnken": (_box_behnken, {"center_points"}),
    "central_composite": (_central_composite, {"face", "center_points"}),
    "full_factorial": (_full_factorial, {"levels"}),
    "fractional_factorial": (_fractional_factorial, {"generator"}),
    "plackett_burman": (_plackett_burman, set()),
    "latin_hypercube": (_latin_hypercube, {"samples", "seed", "criterion"}),
    "orthogonal_array": (_orthogonal_array, {"array", "levels", "level_values"}),
}
DESIGN_KINDS = tuple(_BUILDERS)


def make_design(problem, kind: str, **options) -> Design:
    """Build a design of ``kind`` over ``problem`` (a Problem or anything ``as_problem`` takes).

    Kinds and options:

    - ``box_behnken``: ``center_points`` (pyDOE3 default if omitted)
    - ``central_composite``: ``face`` = ``"centred"`` (face-centred, alpha 1, default),
      ``"rotatable"`` (circumscribed, axial points beyond +-1) or ``"inscribed"``;
      ``center_points`` (default 4)
    - ``full_factorial``: ``levels`` = 2 (default), an int, or one count per factor
    - ``fractional_factorial``: ``generator``, e.g. ``"a b c abc"``
    - ``plackett_burman``: no options
    - ``latin_hypercube``: ``samples`` (required), ``seed``, ``criterion`` (pyDOE3's)
    - ``orthogonal_array`` (Taguchi): ``array="L25(5^6)"`` from pyDOE3's catalogue, or
      ``levels=p`` for the GF(p) array with p^2 runs; first k columns are used.
      ``level_values={name: [v0, ..., v_{s-1}]}`` puts uneven actual levels on a factor.
    """
    problem = as_problem(problem)
    if kind not in _BUILDERS:
        raise ValueError(f"unknown design kind {kind!r}; choose one of {list(DESIGN_KINDS)}")
    builder, allowed = _BUILDERS[kind]
    unknown = set(options) - allowed
    if unknown:
        raise TypeError(f"{kind}: unknown option(s) {sorted(unknown)}; allowed: {sorted(allowed) or 'none'}")
    if kind == "fractional_factorial" and "generator" not in options:
        raise TypeError("fractional_factorial needs generator='a b c ab ...'")
    if kind == "latin_hypercube" and "samples" not in options:
        raise TypeError("latin_hypercube needs samples=<number of runs>")
    if kind == "orthogonal_array":
        options["problem"] = problem
    coded = np.asarray(builder(problem.k, **options), dtype=float)
    coded[np.abs(coded) < 1e-12] = 0.0
    is_centre = np.all(np.abs(coded) < 1e-9, axis=1)
    return Design(problem=problem, coded=coded, kind=kind, is_centre=is_centre)


# -- designs that fit a budget -----------------------------------------------------
# Quadratic-capable designs from the smallest to the largest, by factor count.  A design
# has to estimate the model it is fitted with: a full quadratic in k factors has
# (k + 1)(k + 2) / 2 terms, so the design needs at least that many distinct points.

def quadratic_terms(k: int) -> int:
    """Number of terms of a full quadratic model in k factors (intercept included)."""
    return (k + 1) * (k + 2) // 2


def _star(k: int) -> np.ndarray:
    """Centre plus the 2k axial points at +-1: estimates the linear and pure quadratic terms
    (no interactions) with 2k + 1 runs; the start of a sequential design."""
    return np.vstack([np.zeros((1, k)), np.eye(k), -np.eye(k)])


def _small_composite(k: int) -> np.ndarray:
    """A face-centred composite on a half fraction of the cube (Hartley's small composite
    design for k = 3, 4): 2^(k-1) + 2k + 1 runs, every quadratic term estimable for k >= 3."""
    if k < 3:
        raise ValueError("the small composite design needs at least 3 factors")
    gen = " ".join(["a", "b", "c", "d", "e", "f", "g", "h"][:k - 1]
                   + ["".join(["a", "b", "c", "d", "e", "f", "g", "h"][:k - 1])])
    cube = pyDOE3.fracfact(gen)
    return np.vstack([cube, np.eye(k), -np.eye(k), np.zeros((1, k))])


def _face_centred(k: int) -> np.ndarray:
    return np.vstack([pyDOE3.ff2n(k), np.eye(k), -np.eye(k), np.zeros((1, k))])


def design_ladder(k: int) -> list[tuple[str, np.ndarray]]:
    """Candidate designs for k factors, smallest first (coded, one centre point each).
    One factor: the three-level star; two: star and face-centred 3^2; three or more: star,
    small composite, face-centred composite (k <= 5), Box-Behnken."""
    if k < 1:
        raise ValueError("a design needs at least one factor")
    ladder = [("star", _star(k))]
    if k >= 3:
        ladder.append(("small_composite", _small_composite(k)))
    if 2 <= k <= 5:
        ladder.append(("face_centred", _face_centred(k)))
    if k >= 3:
        ladder.append(("box_behnken", pyDOE3.bbdesign(k, center=1)))
    return sorted(ladder, key=lambda e: len(e[1]))


def fitting_design(problem, max_points: int, centre_points: int = 2, prefer: str | None = None) -> Design:
    """The best design over ``problem`` that needs at most ``max_points`` points.

    ``prefer`` (a name of :func:`design_ladder`, e.g. ``"box_behnken"``) is taken when it
    fits; ``"smallest_quadratic"`` takes the smallest design a full quadratic can be fitted
    to (3 levels for one factor, 3^2 for two, the small composite for three or four); otherwise the largest design of the ladder that fits, with as many centre
    replicates (up to ``centre_points`` in all) as the points left allow.  Below the
    smallest design (the star, 2k + 1 points) the star is cut to its centre and first axial
    points: a budget is a plan, so the design shrinks rather than being refused.
    """
    problem = as_problem(problem)
    if max_points < 1:
        raise ValueError(f"no design fits {max_points} points")
    k = problem.k
    fits = [(n, c) for n, c in design_ladder(k) if len(c) <= max_points]
    if prefer == "smallest_quadratic":    # the cheapest design a full quadratic can be fitted to
        enough = [(n, c) for n, c in fits if len(c) >= quadratic_terms(k) + (1 if k > 1 else 0)]
        fits = enough[:1] or fits
    preferred = [(n, c) for n, c in fits if n == prefer or prefer == "smallest_quadratic"]
    if preferred or fits:
        name, coded = (preferred or fits)[-1]
        extra = min(max(0, centre_points - 1), max_points - len(coded))
        if extra:
            coded = np.vstack([coded, np.zeros((extra, k))])
    else:
        name, coded = "partial_star", _star(k)[:max_points]
    coded = np.asarray(coded, dtype=float)
    coded[np.abs(coded) < 1e-12] = 0.0
    return Design(problem=problem, coded=coded, kind=name, is_centre=np.all(np.abs(coded) < 1e-9, axis=1))

def level_codes(values: Sequence[float]) -> np.ndarray:
    """Actual factor settings -> integer level codes 0 ... s-1 (sorted distinct values)."""
    v = np.asarray(values, dtype=float)
    return np.searchsorted(np.unique(v), v)


__all__ = ["Design", "make_design", "DESIGN_KINDS", "gf_orthogonal_array", "is_orthogonal_array",
           "level_codes", "fitting_design", "design_ladder", "quadratic_terms"]

