"""One plain description of a designed experiment, shared by every design and analysis.

In the spirit of SALib's "problem" dictionary: factor names, units and low/high
bounds, and the one place where coded (-1 ... +1) and actual units are converted.

>>> p = Problem.from_dict({"A": (50, 150, "MPa"), "B": (20, 60, "GPa")})
>>> p.to_actual([[-1, 0]]).tolist()
[[50.0, 40.0]]
>>> p.to_coded([[150, 20]]).tolist()
[[1.0, -1.0]]
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Iterable, Mapping, Sequence

import numpy as np


@dataclass(frozen=True)
class Factor:
    """One factor of a design: a name, the actual-unit range it spans, and its unit."""

    name: str
    low: float
    high: float
    unit: str = ""
    description: str = ""

    def __post_init__(self):
        if not self.name or not str(self.name).strip():
            raise ValueError("a factor needs a name")
        if not (np.isfinite(self.low) and np.isfinite(self.high)):
            raise ValueError(f"factor {self.name!r}: bounds must be finite, got {self.low}, {self.high}")
        if not self.high > self.low:
            raise ValueError(f"factor {self.name!r}: high ({self.high}) must exceed low ({self.low})")

    @property
    def centre(self) -> float:
        return 0.5 * (self.low + self.high)

    @property
    def half_range(self) -> float:
        return 0.5 * (self.high - self.low)


@dataclass(frozen=True)
class Problem:
    """An ordered set of factors.  Immutable; build a new one to change bounds."""

    factors: tuple[Factor, ...] = field(default_factory=tuple)

    def __post_init__(self):
        object.__setattr__(self, "factors", tuple(self.factors))
        names = [f.name for f in self.factors]
        dup = {n for n in names if names.count(n) > 1}
        if dup:
            raise ValueError(f"duplicate factor names: {sorted(dup)}")
        if not self.factors:
            raise ValueError("a problem needs at least one factor")

    # -- construction -------------------------------------------------------
    @classmethod
    def from_dict(cls, spec: Mapping[str, Sequence]) -> "Problem":
        """``{name: (low, high[, unit])}`` -> Problem, keeping the mapping's order."""
        factors = []
        for name, v in spec.items():
            v = tuple(v)
            unit = v[2] if len(v) > 2 else ""
            factors.append(Factor(str(name), float(v[0]), float(v[1]), str(unit)))
        return cls(tuple(factors))

    @classmethod
    def from_salib(cls, d: Mapping) -> "Problem":
        """Accept a SALib-style ``{"names": [...], "bounds": [[lo, hi], ...]}`` dict."""
        units = d.get("units", [""] * len(d["names"]))
        return cls(tuple(Factor(n, float(b[0]), float(b[1]), u)
                         for n, b, u in zip(d["names"], d["bounds"], units)))

    def to_dict(self) -> dict:
        return {"names": self.names, "bounds": self.bounds.tolist(), "units": self.units}

    # -- views ---------------------------------------------------------------
    @property
    def names(self) -> list[str]:
        return [f.name for f in self.factors]

    @property
    def units(self) -> list[str]:
        return [f.unit for f in self.factors]

    @property
    def bounds(self) -> np.ndarray:
        return np.array([[f.low, f.high] for f in self.factors], dtype=float)

    @property
    def k(self) -> int:
        return len(self.factors)

    def __len__(self) -> int:
        return self.k

    def __getitem__(self, name: str) -> Factor:
        for f in self.factors:
            if f.name == name:
                return f
        raise KeyError(f"no factor named {name!r}; factors are {self.names}")

    # -- coded <-> actual: the only place this conversion lives ---------------
    def to_actual(self, coded) -> np.ndarray:
        """Coded (-1 low, +1 high) -> actual units.  Accepts (n, k) or (k,)."""
        x = np.asarray(coded, dtype=float)
        b = self.bounds
        return b[:, 0] + (x + 1.0) * 0.5 * (b[:, 1] - b[:, 0])

    def to_coded(self, actual) -> np.ndarray:
        """Actual units -> coded (-1 ... +1 inside the bounds)."""
        x = np.asarray(actual, dtype=float)
        b = self.bounds
        return 2.0 * (x - b[:, 0]) / (b[:, 1] - b[:, 0]) - 1.0

    def unit_to_actual(self, u) -> np.ndarray:
        """Unit hypercube [0, 1] -> actual units (for Latin hypercubes and the like)."""
        u = np.asarray(u, dtype=float)
        b = self.bounds
        return b[:, 0] + u * (b[:, 1] - b[:, 0])

    def contains(self, actual, tol: float = 1e-9) -> bool:
        x = np.atleast_2d(np.asarray(actual, dtype=float))
        b = self.bounds
        span = b[:, 1] - b[:, 0]
        return bool(np.all(x >= b[:, 0] - tol * span) and np.all(x <= b[:, 1] + tol * span))

    def as_records(self, actual) -> list[dict]:
        """Rows of actual values -> list of ``{name: value}`` dicts."""
        x = np.atleast_2d(np.asarray(actual, dtype=float))
        return [dict(zip(self.names, map(float, row))) for row in x]

    def shrunk(self, centre: Mapping[str, float], fraction: float,
               limits: "Problem | None" = None) -> "Problem":
        """A problem around ``centre`` whose ranges are ``fraction`` of this one's,
        clipped to ``limits`` (default: this problem's own bounds)."""
        if not 0 < fraction <= 1:
            raise ValueError(f"fraction must lie in (0, 1], got {fraction}")
        limits = limits or self
        out = []
        for f in self.factors:
            lim = limits[f.name]
            half = f.half_range * fraction
            c = float(np.clip(centre[f.name], lim.low, lim.high))
            lo, hi = c - half, c + half
            if lo < lim.low:
                lo, hi = lim.low, lim.low + 2 * half
            if hi > lim.high:
                lo, hi = lim.high - 2 * half, lim.high
            out.append(Factor(f.name, max(lo, lim.low), min(hi, lim.high), f.unit, f.description))
        return Problem(tuple(out))


def as_problem(p) -> Problem:
    """Accept a Problem, a ``{name: (lo, hi[, unit])}`` dict or a SALib dict."""
    if isinstance(p, Problem):
        return p
    if isinstance(p, Mapping) and "names" in p and "bounds" in p:
        return Problem.from_salib(p)
    if isinstance(p, Mapping):
        return Problem.from_dict(p)
    if isinstance(p, Iterable):
        return Problem(tuple(p))
    raise TypeError(f"cannot make a Problem from {type(p).__name__}")
