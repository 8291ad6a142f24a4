"""Diagnostic and response-surface plots (matplotlib's object-oriented ``Figure``; files, not
windows, and no global backend switch).

Every function takes fitted results, writes one PNG and returns its path.
Factors not on a plot's axes are held at ``hold`` (actual units; default: the centre).
Axes are drawn in the field's units: a factor or response in Pa is shown in MPa or GPa
(``field_unit``), never as Pa with a 1e11 offset.
"""
from __future__ import annotations

from pathlib import Path
from typing import Mapping

import numpy as np
from matplotlib.figure import Figure
from scipy import stats

from yadecal.stats.desirability import Goal, desirability_function, resolve_goals
from yadecal.stats.problem import Problem
from yadecal.stats.rsm import RSMResult


def field_unit(unit: str, values) -> tuple[str, float]:
    """(display unit, SI per display unit) for values given in ``unit``: Pa becomes GPa from
    1 GPa up, else MPa from 10 kPa up; a strain is shown in ‰; anything else stays as it is."""
    if unit == "strain":
        return "‰", 1e-3
    if unit != "Pa":
        return unit, 1.0
    top = float(np.nanmax(np.abs(np.asarray(values, float)))) if np.size(values) else 0.0
    if top >= 1e9:
        return "GPa", 1e9
    if top >= 1e4:
        return "MPa", 1e6
    return "Pa", 1.0


def new_figure(figsize=(5.5, 4.5), **kw) -> Figure:
    """A figure that belongs to no window manager (pyplot is never involved)."""
    return Figure(figsize=figsize, **kw)


def save_figure(fig, path, dpi: int = 110) -> Path:
    """Lay out, write the PNG, release the figure; returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    if getattr(fig.canvas, "manager", None) is not None:     # a pyplot figure (callers outside)
        import matplotlib.pyplot as plt
        plt.close(fig)
    return path




def _held_point(problem: Problem, hold: Mapping[str, float] | None) -> np.ndarray:
    hold = hold or {}
    unknown = set(hold) - set(problem.names)
    if unknown:
        raise KeyError(f"hold names {sorted(unknown)} are not factors {problem.names}")
    return np.array([hold.get(f.name, f.centre) for f in problem.factors], dtype=float)


def _factor_axis(problem: Problem, j: int) -> tuple[str, float]:
    """Axis label and SI per display unit of factor j."""
    f = problem.factors[j]
    unit, scale = field_unit(f.unit or "", problem.bounds[j])
    return (f"{f.name} [{unit}]" if unit else f.name), scale


def _response_axis(result: RSMResult, unit: str | None) -> tuple[str, float]:
    unit, scale = field_unit(unit or "", result.y)
    return (f"{result.response} [{unit}]" if unit and unit != "-" else result.response), scale


def predicted_vs_actual(result: RSMResult, path, unit: str | None = None) -> Path:
    label, sc = _response_axis(result, unit)
    fig = new_figure((4.5, 4.5))
    ax = fig.add_subplot()
    ax.plot(result.y / sc, result.fitted / sc, "o")
    lo, hi = min(result.y.min(), result.fitted.min()) / sc, max(result.y.max(), result.fitted.max()) / sc
    ax.plot([lo, hi], [lo, hi], "k--", lw=1)
    ax.set(xlabel=f"actual {label}", ylabel=f"predicted {label}",
           title=f"Predicted vs actual (R² = {result.r2:.4f})")
    return save_figure(fig, path)


def residual_plots(result: RSMResult, path, unit: str | None = None) -> Path:
    """Residuals against run order and against the predicted value."""
    label, sc = _response_axis(result, unit)
    fig = new_figure((9, 4))
    a1, a2 = fig.subplots(1, 2)
    run = np.arange(1, result.n + 1)
    for ax, x, xl in ((a1, run, "run number"), (a2, result.fitted / sc, f"predicted {label}")):
        ax.plot(x, result.residuals / sc, "o")
        ax.axhline(0, color="k", lw=1)
        ax.set(xlabel=xl, ylabel="residual")
    a1.set_title("Residuals vs run")
    a2.set_title("Residuals vs predicted")
    return save_figure(fig, path)


def normal_probability(result: RSMResult, path, unit: str | None = None) -> Path:
    _, sc = _response_axis(result, unit)
    fig = new_figure((4.5, 4.5))
    ax = fig.add_subplot()
    stats.probplot(result.residuals / sc, dist="norm", plot=ax)
    ax.set(title="Normal probability of residuals", xlabel="normal quantile", ylabel="residual")
    return save_figure(fig, path)


def one_factor_effects(result: RSMResult, path, hold=None, unit: str | None = None) -> Path:
    """Each factor swept over its range, the others held, with the 95 % CI of the mean."""
    p = result.problem
    base = _held_point(p, hold)
    ylabel, sc = _response_axis(result, unit)
    fig = new_figure((3.5 * p.k, 3.5))
    axes = fig.subplots(1, p.k, squeeze=False)
    for j, ax in enumerate(axes[0]):
        x = np.tile(base, (50, 1))
        x[:, j] = np.linspace(*p.bounds[j], 50)
        yhat, lo, hi = result.predict(x, return_ci=True)
        xlabel, xs = _factor_axis(p, j)
        ax.plot(x[:, j] / xs, yhat / sc)
        ax.fill_between(x[:, j] / xs, lo / sc, hi / sc, alpha=0.25)
        ax.set(xlabel=xlabel, ylabel=ylabel)
    fig.suptitle(f"One-factor effects on {result.response}")
    return save_figure(fig, path)


def _pair_grid(problem: Problem, pair, hold, n=60):
    i, j = (problem.names.index(a) for a in pair)
    base = _held_point(problem, hold)
    gi, gj = np.meshgrid(np.linspace(*problem.bounds[i], n), np.linspace(*problem.bounds[j], n))
    pts = np.tile(base, (gi.size, 1))
    pts[:, i], pts[:, j] = gi.ravel(), gj.ravel()
    return i, j, gi, gj, pts


def _draw(problem, i, j, gi, gj, z, title, path, surface, zlabel) -> Path:
    (xlabel, xs), (ylabel, ys) = _factor_axis(problem, i), _factor_axis(problem, j)
    fig = new_figure((6, 5) if surface else (5.5, 4.5))
    if surface:
        ax = fig.add_subplot(projection="3d")
        ax.plot_surface(gi / xs, gj / ys, z, cmap="viridis")
        ax.set_zlabel(zlabel)
    else:
        ax = fig.add_subplot()
        cs = ax.contourf(gi / xs, gj / ys, z, levels=15, cmap="viridis")
        ax.contour(gi / xs, gj / ys, z, levels=15, colors="k", linewidths=0.4)
        fig.colorbar(cs, ax=ax, label=zlabel)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    return save_figure(fig, path)


def response_contour(result: RSMResult, path, pair, hold=None, surface=False, unit: str | None = None) -> Path:
    """Contour (or 3-D surface) of the predicted response over a factor pair; ``unit``: the
    response's SI unit (Pa is drawn in MPa or GPa)."""
    p = result.problem
    i, j, gi, gj, pts = _pair_grid(p, pair, hold)
    label, sc = _response_axis(result, unit)
    z = result.predict(pts).reshape(gi.shape) / sc
    return _draw(p, i, j, gi, gj, z, f"{result.response}", path, surface, label)


def desirability_contour(surfaces: Mapping[str, RSMResult], goals: Mapping[str, Goal], path, pair,
                         problem: Problem | None = None, hold=None, surface=False) -> Path:
    """Contour (or surface) of the overall desirability D over a factor pair."""
    problem = problem or next(iter(surfaces.values())).problem
    evaluate = desirability_function(surfaces, resolve_goals(surfaces, goals), problem)
    i, j, gi, gj, pts = _pair_grid(problem, pair, hold)
    z = evaluate(problem.to_coded(pts))[0].reshape(gi.shape)
    return _draw(problem, i, j, gi, gj, z, "Overall desirability D", path, surface, "D")


def diagnostic_plots(result: RSMResult, out_dir, hold=None, unit: str | None = None) -> list[Path]:
    """All plots of one response: diagnostics, effects, and a contour per factor pair."""
    out = Path(out_dir)
    r = result.response
    paths = [predicted_vs_actual(result, out / f"{r}_predicted_vs_actual.png", unit),
             residual_plots(result, out / f"{r}_residuals.png", unit),
             normal_probability(result, out / f"{r}_normal_probability.png", unit),
             one_factor_effects(result, out / f"{r}_one_factor.png", hold, unit)]
    names = result.problem.names
    for a in range(len(names)):
        for b in range(a + 1, len(names)):
            paths.append(response_contour(result, out / f"{r}_contour_{names[a]}_{names[b]}.png",
                                          (names[a], names[b]), hold, unit=unit))
    return paths


__all__ = ["field_unit", "new_figure", "save_figure", "predicted_vs_actual", "residual_plots", "normal_probability", "one_factor_effects",
           "response_contour", "desirability_contour", "diagnostic_plots"]
