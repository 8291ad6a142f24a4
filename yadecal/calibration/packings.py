"""Packing offsets: how much stronger (stiffer, ...) one packing seed makes a response than the
mean packing, estimated from the runs already made on several packings at the same point.

A packing is a block in the design-of-experiments sense: at every point of the micro-parameter
space, the run on packing s gives the response times (1 + offset_s), nearly the same offset
at every point (measured: ``workflows/seed_scatter.py --second-point``).  With the log response
of the run at point P on packing s written a_P + b_s, the points run on two or more packings
(centre replicates, validations) determine the b_s by least squares, with the b_s of the
packings seen summing to zero - the reference is the mean packing.  A run on one packing (a
probe on the design's packing, a design point) is then corrected by exp(-b_s).  A validation
at a new point on a few of those packings, corrected so, is *paired* with the earlier runs: its
standard error is that of the few corrected runs (the scatter left after the correction) and
that of the reference (the mean of the packings seen), not the raw seed scatter over sqrt(n).

>>> off = packing_offsets(calibrator.points, keys)      # doctest: +SKIP
>>> off["ucs_p0_peak_stress"].offset[1]                 # packing 1's relative offset
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class PackingOffsets:
    """One response's packing offsets: ``log_offset[seed]`` (b_s), how many replicated points
    they rest on, and the residual sd of the two-way fit (None without residual freedom)."""
    log_offset: dict = field(default_factory=dict)
    points: int = 0
    residual_sd: float | None = None

    @property
    def offset(self) -> dict:
        """Relative offsets, exp(b_s) - 1."""
        return {s: math.expm1(b) for s, b in self.log_offset.items()}

    @property
    def reference_se(self) -> float | None:
        """Relative standard error of the reference (the mean of the packings seen): the sd
        of their offsets over the square root of their number; None for fewer than two."""
        b = list(self.log_offset.values())
        return float(np.std(b, ddof=1) / math.sqrt(len(b))) if len(b) >= 2 else None

    def correction(self, seed: int) -> float:
        """The factor that takes a run on ``seed`` to the mean packing (1 if unknown)."""
        return math.exp(-self.log_offset.get(seed, 0.0))


def packing_offsets(points: list[dict], keys) -> dict[str, PackingOffsets]:
    """Offsets per response key from ``points`` (dicts with factors, seed, responses): the
    two-way additive fit of log responses over the points run on two or more packings."""
    out = {}
    for key in keys:
        groups: dict = {}
        for p in points:
            y = p["responses"].get(key, float("nan"))
            if y is not None and math.isfinite(y) and y > 0:
                groups.setdefault(_point_key(p["factors"]), {})[p["seed"]] = math.log(y)
        groups = [g for g in groups.values() if len(g) >= 2]
        if not groups:
            out[key] = PackingOffsets()
            continue
        seeds = sorted({s for g in groups for s in g})
        n_p, n_s = len(groups), len(seeds)
        rows, rhs = [], []
        for i, g in enumerate(groups):
            for s, v in g.items():
                r = np.zeros(n_p + n_s)
                r[i], r[n_p + seeds.index(s)] = 1.0, 1.0
                rows.append(r)
                rhs.append(v)
        n_obs = len(rhs)
        constraint = np.r_[np.zeros(n_p), np.ones(n_s)]       # sum of the offsets = 0
        A, y = np.vstack(rows + [constraint]), np.array(rhs + [0.0])
        beta = np.linalg.lstsq(A, y, rcond=None)[0]
        dof = n_obs - (n_p + n_s - 1)
        resid = A[:n_obs] @ beta - y[:n_obs]
        sd = float(math.sqrt(resid @ resid / dof)) if dof > 0 else None
        out[key] = PackingOffsets({s: float(b) for s, b in zip(seeds, beta[n_p:])}, n_p, sd)
    return out


def paired_error(mean: float, corrected_sd: float | None, n: int, offsets: PackingOffsets) -> dict | None:
    """A paired validation's mean of ``n`` corrected runs (their sd ``corrected_sd``): its
    standard error (the corrected runs' and the reference's, combined), the packings' own sd,
    how many packings the reference rests on, and the seeds whose raw scatter would give the
    same standard error; None without a reference or two runs."""
    ref = offsets.reference_se
    if ref is None or corrected_sd is None or n < 2 or mean is None:
        return None
    seen = len(offsets.log_offset)
    packing_sd = ref * math.sqrt(seen) * abs(mean)
    se = math.hypot(corrected_sd / math.sqrt(n), ref * abs(mean))
    return {"se": se, "packing_sd": packing_sd, "paired_seeds": seen,
            "effective_seeds": max(n, round((packing_sd / se) ** 2))}


def within_reference(rows: list, offsets: dict[str, PackingOffsets], tolerance: float) -> bool:
    """Is every quantity of a probe (rows with key and relative_error, its run taken to the
    mean packing) within the tolerance plus the standard error of that mean packing?  A probe
    on one packing cannot be judged closer than its reference is known: with three packings of
    8.6 % UCS scatter (1000 spheres), the mean packing is itself known to about +-5 %."""
    for r in rows:
        e, o = r.get("relative_error"), offsets.get(r["key"])
        ref = o.reference_se if o is not None else None
        if e is None or abs(e) > tolerance + (ref or 0.0):
            return False
    return True


def elsewhere(points: list[dict], factors: dict) -> list[dict]:
    """The points not at ``factors``: offsets for a paired validation there must not rest on
    its own runs."""
    key = _point_key(factors)
    return [p for p in points if _point_key(p["factors"]) != key]


def _point_key(factors: dict) -> tuple:
    return tuple(sorted((k, round(float(v), 12)) for k, v in factors.items()))


def describe(offsets: dict[str, PackingOffsets], seed: int, labels: dict) -> str:
    """'packing 1: ucs peak_stress +13.2 %, ...' for the responses with an offset of ``seed``."""
    parts = [f"{labels.get(k, k)} {100 * o.offset[seed]:+.1f} %" for k, o in offsets.items() if seed in o.log_offset]
    return f"packing {seed}: " + ", ".join(parts) if parts else ""
