"""Honest resolution: seed scatter against the tolerance, and confidence intervals on the
calibrated micro-parameters.

- ``resolution``: for every matched quantity, the seed-to-seed scatter of the validation runs
  (sd), the standard error of their mean (sd / sqrt(n)) and whether it lies within the
  tolerance (a validation paired with earlier packings, ``packings.py``, carries its own
  standard error and the packings' sd); if not, how many seeds would bring it there
  (n = (sd / tolerance)^2) and, with
  the scatter taken as proportional to 1 / sqrt(spheres) (an assumption, not a
  measurement), how many spheres would do the same with the current seeds.
- ``parameter_intervals``: Gauss-Newton linearisation of the measured quantities around the
  calibrated point, with each quantity's variance = measurement std^2 + seed standard
  error^2 + surface standard error^2; 95 % intervals on every free micro-parameter, and
  which ones the measurements leave free (interval wider than the parameter's range).
"""
from __future__ import annotations

import math

import numpy as np

MAX_EXTRA_SEEDS = 8


def resolution(rows: list, tolerance: float, n_particles: int) -> dict:
    """key -> {sd, se, seeds, tolerance, resolved, seeds_needed, particles_needed} (SI/display
    units as the rows: the simulated columns)."""
    out = {}
    for r in rows:
        sd, n, meas = r.get("simulated_std"), r.get("seeds", 0), r["measured"]
        tol = tolerance * abs(meas) if meas else tolerance
        if sd is None or n < 2:
            out[r["key"]] = {"sd": sd, "se": None, "seeds": n, "tolerance": tol, "resolved": None,
                             "seeds_needed": None, "particles_needed": None}
            continue
        se = sd / math.sqrt(n)
        paired = r.get("paired_seeds")
        if paired:                      # paired with earlier packings: the rows' own standard error
            se, sd = r["simulated_se"], r["packing_sd"]
        need = max(n, math.ceil((sd / tol) ** 2)) if tol > 0 else n
        out[r["key"]] = {"sd": sd, "se": se, "seeds": n, "paired_seeds": paired, "tolerance": tol,
                         "resolved": bool(se <= tol),
                         "seeds_needed": int(need),
                         "particles_needed": int(math.ceil(n_particles * (se / tol) ** 2)) if se > tol else n_particles}
    return out


def resolution_warning(res: dict, rows: list, tolerance: float, n_particles: int) -> str:
    """One plain sentence when the validation cannot resolve the tolerance, else ''."""
    bad = [(r, res[r["key"]]) for r in rows if res.get(r["key"], {}).get("resolved") is False]
    if not bad:
        return ""
    parts = [f"{r['label']} ±{v['sd']:.3g} {r['unit']} over {v['seeds']} seeds"
             + (f" paired with {v['paired_seeds']} packings" if v.get("paired_seeds") else "") + " (standard error "
             f"±{v['se']:.3g}, tolerance ±{v['tolerance']:.3g})" for r, v in bad]
    seeds = max(v["seeds_needed"] for _, v in bad)
    spheres = max(v["particles_needed"] for _, v in bad)
    return (f"resolution too coarse for a {100 * tolerance:g} % tolerance: the seed scatter of "
            + "; ".join(parts) + f" — the match is not resolved; it needs about {seeds} validation seeds, "
            f"or about {spheres} spheres per specimen instead of {n_particles} (assuming scatter "
            f"∝ 1/√spheres)")


def parameter_intervals(predict, theta: np.ndarray, names: list, to_free, measured: np.ndarray,
                        variance: np.ndarray, steps: np.ndarray, ranges: dict) -> dict:
    """95 % intervals of the free parameters.

    ``predict(theta) -> predicted measured quantities`` (same order as ``measured``),
    ``to_free(theta) -> {free name: value}``, ``variance``: per quantity, ``steps``: finite
    difference steps in theta, ``ranges``: free name -> (low, high) of the project."""
    theta = np.asarray(theta, dtype=float)
    y0 = np.asarray(predict(theta), dtype=float)
    ok = np.isfinite(y0) & np.isfinite(variance) & (variance > 0)
    J = np.zeros((len(y0), len(theta)))
    for j, h in enumerate(steps):
        tp, tm = theta.copy(), theta.copy()
        tp[j] += h
        tm[j] -= h
        J[:, j] = (np.asarray(predict(tp)) - np.asarray(predict(tm))) / (2 * h)
    J, w = J[ok], 1.0 / variance[ok]
    info = J.T @ (w[:, None] * J)
    cov = np.linalg.pinv(info, rcond=1e-10)
    rank = int(np.linalg.matrix_rank(info, tol=1e-10 * max(1.0, np.abs(info).max())))
    f0 = to_free(theta)
    G = np.zeros((len(f0), len(theta)))
    keys = list(f0)
    for j, h in enumerate(steps):
        tp, tm = theta.copy(), theta.copy()
        tp[j] += h
        tm[j] -= h
        fp, fm = to_free(tp), to_free(tm)
        G[:, j] = [(fp[k] - fm[k]) / (2 * h) for k in keys]
    cov_f = G @ cov @ G.T
    null = rank < len(theta)
    out = {}
    for i, k in enumerate(keys):
        sd = math.sqrt(max(cov_f[i, i], 0.0))
        lo, hi = ranges.get(k, (-math.inf, math.inf))
        width = hi - lo
        identified = bool(not null and 2 * 1.96 * sd < width) if math.isfinite(width) else not null
        out[k] = {"value": f0[k], "low": f0[k] - 1.96 * sd, "high": f0[k] + 1.96 * sd, "sd": sd,
                  "identified": identified}
    return {"intervals": out, "rank": rank, "parameters": len(theta),
            "quantities": int(ok.sum())}
