"""Plots of a DFN: stereonet of poles, rose diagram of dip directions, trace map of a section
against the input statistics.  Uses mplstereonet when it is installed (PyPI
``mplstereonet``), else an equal-area (Schmidt) lower-hemisphere projection drawn here."""
from __future__ import annotations

import math
from pathlib import Path
from typing import Sequence

import numpy as np

from matplotlib.figure import Figure

from yadecal.rockmass.dfn import DFN, JointSet, section_traces

COLOURS = {"A": "tab:red", "B": "tab:blue", "C": "tab:green", "D": "tab:orange"}


def equal_area(trend_deg, plunge_deg):
    """Lower-hemisphere Schmidt projection of lines (trend, plunge) onto the unit disc
    (x east, y north): r = sqrt(2) sin((90 - plunge)/2)."""
    t, p = np.radians(trend_deg), np.radians(plunge_deg)
    r = math.sqrt(2.0) * np.sin(0.5 * (np.pi / 2 - p))
    return r * np.sin(t), r * np.cos(t)


def pole(dip, dip_direction):
    """(trend, plunge) of the pole to planes (dip, dip direction)."""
    return (np.asarray(dip_direction) + 180.0) % 360.0, 90.0 - np.asarray(dip)


def stereonet(dfn: DFN, sets: Sequence[JointSet], path: str | Path) -> Path:
    fig = Figure(figsize=(6, 6))
    try:
        import mplstereonet  # noqa: F401
        ax = fig.add_subplot(111, projection="stereonet")
        for s in sets:
            ds = [d for d in dfn.discs if d.set == s.name]
            if ds:
                strikes = [(d.dip_direction - 90.0) % 360 for d in ds]
                ax.pole(strikes, [d.dip for d in ds], ".", ms=3, color=COLOURS.get(s.name), label=s.name)
            ax.pole((s.dip_direction_mean - 90) % 360, s.dip_mean, "k*", ms=12)
        ax.grid(True)
        how = "mplstereonet"
    except ImportError:
        ax = fig.add_subplot(111)
        th = np.linspace(0, 2 * np.pi, 361)
        ax.plot(np.cos(th), np.sin(th), "k-", lw=1)
        for s in sets:
            ds = [d for d in dfn.discs if d.set == s.name]
            if ds:
                x, y = equal_area(*pole([d.dip for d in ds], [d.dip_direction for d in ds]))
                ax.plot(x, y, ".", ms=3, color=COLOURS.get(s.name), label=s.name)
            x, y = equal_area(*pole(s.dip_mean, s.dip_direction_mean))
            ax.plot(x, y, "k*", ms=12)
        ax.set_aspect("equal")
        ax.axis("off")
        ax.text(0, 1.05, "N", ha="center")
        how = "equal-area, lower hemisphere"
    ax.legend(loc="upper right", fontsize=8, bbox_to_anchor=(1.15, 1.1))
    ax.set_title(f"Poles of {len(dfn.discs)} DFN discs ({how}); * = set means", fontsize=9)
    path = Path(path)
    fig.savefig(path, dpi=120, bbox_inches="tight")
    return path


def rose(dfn: DFN, path: str | Path, bin_deg: float = 10.0) -> Path:
    fig = Figure(figsize=(6, 6))
    ax = fig.add_subplot(111, projection="polar")
    ax.set_theta_zero_location("N")
    ax.set_theta_direction(-1)
    edges = np.arange(0, 360 + bin_deg, bin_deg)
    names = sorted({d.set for d in dfn.discs})
    bottom = np.zeros(len(edges) - 1)
    for name in names:
        h, _ = np.histogram([d.dip_direction for d in dfn.discs if d.set == name], edges)
        ax.bar(np.radians(edges[:-1] + bin_deg / 2), h, width=np.radians(bin_deg), bottom=bottom,
               color=COLOURS.get(name), edgecolor="k", lw=0.3, label=name)
        bottom += h
    ax.legend(fontsize=8, loc="upper right", bbox_to_anchor=(1.15, 1.1))
    ax.set_title("Rose diagram of dip directions (DFN discs)", fontsize=9)
    path = Path(path)
    fig.savefig(path, dpi=120, bbox_inches="tight")
    return path


def trace_map(dfn: DFN, sets: Sequence[JointSet], path: str | Path, axis: int = 1) -> tuple[Path, list[dict]]:
    """Traces on the mid section normal to ``axis`` (default y = North: a vertical E-W
    section) and, per set, the mean trace length in the window next to the input mean
    (2 x half trace length)."""
    traces = section_traces(dfn, axis=axis)
    uv = [k for k in range(3) if k != axis]
    names = "ENU"
    fig = Figure(figsize=(11, 5))
    ax, ax2 = fig.subplots(1, 2)
    for t in traces:
        ax.plot([t["p0"][0], t["p1"][0]], [t["p0"][1], t["p1"][1]], "-", color=COLOURS.get(t["set"]), lw=1)
    ax.set_xlim(dfn.box_min[uv[0]], dfn.box_max[uv[0]])
    ax.set_ylim(dfn.box_min[uv[1]], dfn.box_max[uv[1]])
    ax.set_aspect("equal")
    ax.set_xlabel(f"{names[uv[0]]} (m)")
    ax.set_ylabel(f"{names[uv[1]]} (m)")
    ax.set_title(f"Trace map, section {names[axis]} = mid ({len(traces)} traces)", fontsize=9)
    rows = []
    for s in sets:
        ls = [t["length"] for t in traces if t["set"] == s.name]
        rows.append({"set": s.name, "traces": len(ls), "mean_trace_m": float(np.mean(ls)) if ls else float("nan"),
                     "input_mean_trace_m": s.mean_trace_length})
    x = np.arange(len(rows))
    ax2.bar(x - 0.2, [r["input_mean_trace_m"] for r in rows], 0.4, label="input mean trace (2 x half)")
    ax2.bar(x + 0.2, [r["mean_trace_m"] for r in rows], 0.4, label="section mean trace (clipped to window)")
    ax2.set_xticks(x, [r["set"] for r in rows])
    ax2.set_ylabel("trace length (m)")
    ax2.legend(fontsize=8)
    ax2.set_title("Trace length: DFN section vs field statistics", fontsize=9)
    path = Path(path)
    fig.savefig(path, dpi=120, bbox_inches="tight")
    return path, rows


def save_all(sets: Sequence[JointSet], dfn: DFN, out_dir: str | Path) -> list[Path]:
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    p1 = stereonet(dfn, sets, out / "stereonet_poles.png")
    p2 = rose(dfn, out / "rose_dip_direction.png")
    p3, _ = trace_map(dfn, sets, out / "trace_map.png")
    return [p1, p2, p3]
