"""Diagnostic and response-surface plots (matplotlib, Agg backend; files, not windows).

Every function takes fitted results, writes one PNG and returns its path.
Factors not on a plot's axes are held at ``hold`` (actual units; default: the centre).
"""
from __future__ import annotations

from pathlib import Path
from typing import Mapping

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from scipy import stats  # noqa: E402

from yadecal.stats.desirability import Goal, desirability_function, resolve_goals  # noqa: E402
from yadecal.stats.problem import Problem  # noqa: E402
from yadecal.stats.rsm import RSMResult  # noqa: E402


def _save(fig, path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _held_point(problem: Problem, hold: Mapping[str, float] | None) -> np.ndarray:
    hold = hold or {}
    unknown = set(hold) - set(problem.names)
    if unknown:
        raise KeyError(f"hold names {sorted(unknown)} are not factors {problem.names}")
    return np.array([hold.get(f.name, f.centre) for f in problem.factors], dtype=float)


def _label(problem: Problem, j: int) -> str:
    f = problem.factors[j]
    return f"{f.name} [{f.unit}]" if f.unit else f.name


def predicted_vs_actual(result: RSMResult, path) -> Path:
    fig, ax = plt.subplots(figsize=(4.5, 4.5))
    ax.plot(result.y, result.fitted, "o")
    lo, hi = min(result.y.min(), result.fitted.min()), max(result.y.max(), result.fitted.max())
    ax.plot([lo, hi], [lo, hi], "k--", lw=1)
    ax.set(xlabel=f"actual {result.response}", ylabel=f"predicted {result.response}",
           title=f"Predicted vs actual (R² = {result.r2:.4f})")
    return _save(fig, path)


def residual_plots(result: RSMResult, path) -> Path:
    """Residuals against run order and against the predicted value."""
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(9, 4))
    run = np.arange(1, result.n + 1)
    for ax, x, xl in ((a1, run, "run number"), (a2, result.fitted, f"predicted {result.response}")):
        ax.plot(x, result.residuals, "o")
        ax.axhline(0, color="k", lw=1)
        ax.set(xlabel=xl, ylabel="residual")
    a1.set_title("Residuals vs run")
    a2.set_title("Residuals vs predicted")
    return _save(fig, path)


def normal_probability(result: RSMResult, path) -> Path:
    fig, ax = plt.subplots(figsize=(4.5, 4.5))
    stats.probplot(result.residuals, dist="norm", plot=ax)
    ax.set(title="Normal probability of residuals", xlabel="normal quantile", ylabel="residual")
    return _save(fig, path)


def one_factor_effects(result: RSMResult, path, hold=None) -> Path:
    """Each factor swept over its range, the others held, with the 95 % CI of the mean."""
    p = result.problem
    base = _held_point(p, hold)
    fig, axes = plt.subplots(1, p.k, figsize=(3.5 * p.k, 3.5), squeeze=False)
    for j, ax in enumerate(axes[0]):
        x = np.tile(base, (50, 1))
        x[:, j] = np.linspace(*p.bounds[j], 50)
        yhat, lo, hi = result.predict(x, return_ci=True)
        ax.plot(x[:, j], yhat)
        ax.fill_between(x[:, j], lo, hi, alpha=0.25)
        ax.set(xlabel=_label(p, j), ylabel=result.response)
    fig.suptitle(f"One-factor effects on {result.response}")
    return _save(fig, path)


def _pair_grid(problem: Problem, pair, hold, n=60):
    i, j = (problem.names.index(a) for a in pair)
    base = _held_point(problem, hold)
    gi, gj = np.meshgrid(np.linspace(*problem.bounds[i], n), np.linspace(*problem.bounds[j], n))
    pts = np.tile(base, (gi.size, 1))
    pts[:, i], pts[:, j] = gi.ravel(), gj.ravel()
    return i, j, gi, gj, pts


def _draw(problem, i, j, gi, gj, z, title, path, surface, zlabel) -> Path:
    if surface:
        fig = plt.figure(figsize=(6, 5))
        ax = fig.add_subplot(projection="3d")
        ax.plot_surface(gi, gj, z, cmap="viridis")
        ax.set_zlabel(zlabel)
    else:
        fig, ax = plt.subplots(figsize=(5.5, 4.5))
        cs = ax.contourf(gi, gj, z, levels=15, cmap="viridis")
        ax.contour(gi, gj, z, levels=15, colors="k", linewidths=0.4)
        fig.colorbar(cs, ax=ax, label=zlabel)
    ax.set_xlabel(_label(problem, i))
    ax.set_ylabel(_label(problem, j))
    ax.set_title(title)
    return _save(fig, path)


def response_contour(result: RSMResult, path, pair, hold=None, surface=False) -> Path:
    """Contour (or 3-D surface) of the predicted response over a factor pair."""
    p = result.problem
    i, j, gi, gj, pts = _pair_grid(p, pair, hold)
    z = result.predict(pts).reshape(gi.shape)
    return _draw(p, i, j, gi, gj, z, f"{result.response}", path, surface, result.response)


def desirability_contour(surfaces: Mapping[str, RSMResult], goals: Mapping[str, Goal], path, pair,
                         problem: Problem | None = None, hold=None, surface=False) -> Path:
    """Contour (or surface) of the overall desirability D over a factor pair."""
    problem = problem or next(iter(surfaces.values())).problem
    evaluate = desirability_function(surfaces, resolve_goals(surfaces, goals), problem)
    i, j, gi, gj, pts = _pair_grid(problem, pair, hold)
    z = evaluate(problem.to_coded(pts))[0].reshape(gi.shape)
    return _draw(problem, i, j, gi, gj, z, "Overall desirability D", path, surface, "D")


def diagnostic_plots(result: RSMResult, out_dir, hold=None) -> list[Path]:
    """All plots of one response: diagnostics, effects, and a contour per factor pair."""
    out = Path(out_dir)
    r = result.response
    paths = [predicted_vs_actual(result, out / f"{r}_predicted_vs_actual.png"),
             residual_plots(result, out / f"{r}_residuals.png"),
             normal_probability(result, out / f"{r}_normal_probability.png"),
             one_factor_effects(result, out / f"{r}_one_factor.png", hold)]
    names = result.problem.names
    for a in range(len(names)):
        for b in range(a + 1, len(names)):
            paths.append(response_contour(result, out / f"{r}_contour_{names[a]}_{names[b]}.png",
                                          (names[a], names[b]), hold))
    return paths


__all__ = ["predicted_vs_actual", "residual_plots", "normal_probability", "one_factor_effects",
           "response_contour", "desirability_contour", "diagnostic_plots"]
