"""Crack maps and crack counts over strain (matplotlib's ``Figure``; no engine here).

``crack_map``: one panel per chosen strain, the x-y face with the specimen's spheres in light
grey, the opening outline, the cracks up to that strain (tensile red dots, shear blue
crosses) and the zones of the grouping rule (``yadecal.rockmass.cracks``) as thin lines.
``counts_plot``: cumulative tensile and shear cracks against axial strain, with the
stress-strain curves, one colour per specimen.
``failed_specimen``: the cracks of one run seen from the front (x-y) and the side (z-y),
coloured by mode, over the specimen's spheres: a picture of how it failed.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from yadecal.rockmass.cracks import Frame, counts_over_strain


def opening_outline(frame: Frame, n: int = 181) -> tuple[np.ndarray, np.ndarray] | None:
    """Closed polyline of the opening (None for an intact specimen)."""
    cx, cy, hx, hy = frame.cx, frame.cy, frame.hx, frame.hy
    if frame.opening is None:
        return None
    if frame.opening == "circle":
        t = np.linspace(0, 2 * math.pi, n)
        return cx + hx * np.cos(t), cy + hy * np.sin(t)
    if frame.opening == "square":
        return (cx + hx * np.array([-1, 1, 1, -1, -1]), cy + hy * np.array([-1, -1, 1, 1, -1]))
    # d_shape: floor at cy - hy, spring line at cy + hy - hx, semicircular roof of radius hx
    spring = cy + hy - hx
    t = np.linspace(0, math.pi, n)
    xs = np.concatenate([[cx - hx, cx + hx], cx + hx * np.cos(t), [cx - hx]])
    ys = np.concatenate([[cy - hy, cy - hy], spring + hx * np.sin(t), [cy - hy]])
    return xs, ys


def _zones(ax, frame: Frame, near: float):
    t = np.linspace(0, 2 * math.pi, 181)
    ax.plot(frame.cx + near * frame.hx * np.cos(t), frame.cy + near * frame.hy * np.sin(t),
            color="0.6", lw=0.6, ls=":")
    for ang in (30, 60, 120, 150, 210, 240, 300, 330):   # sector borders in scaled coordinates
        c, s = math.cos(math.radians(ang)), math.sin(math.radians(ang))
        r = near / math.hypot(c, s)
        ax.plot([frame.cx, frame.cx + r * c * frame.hx], [frame.cy, frame.cy + r * s * frame.hy],
                color="0.75", lw=0.5, ls=":")
    a, b = frame.half_width, frame.half_height
    for sgn in (1, -1):
        ax.plot([frame.cx - a, frame.cx + a], [frame.cy - sgn * b, frame.cy + sgn * b],
                color="0.75", lw=0.5, ls="--")


def crack_map(cracks: pd.DataFrame, frame: Frame, strains, path: str | Path,
              spheres=None, title: str = "", near: float = 2.5) -> Path:
    """Write a crack map with one panel per strain in ``strains`` (cracks with
    ``axial_strain <= strain``)."""
    strains = list(strains)
    fig = Figure(figsize=(2.6 * len(strains) + 0.4, 4.2))
    axes = fig.subplots(1, len(strains), squeeze=False)
    outline = opening_outline(frame)
    for ax, e in zip(axes[0], strains):
        if spheres is not None and len(spheres):
            s = np.asarray(spheres, float)
            ax.scatter(s[:, 0], s[:, 1], s=5, color="0.85", linewidths=0)
        if outline is not None:
            ax.fill(*outline, color="white", ec="k", lw=1.0, zorder=3)
        _zones(ax, frame, near)
        sel = cracks[cracks["axial_strain"] <= e]
        t, sh = sel[sel["mode"] == "tensile"], sel[sel["mode"] == "shear"]
        ax.scatter(t["x"], t["y"], s=7, color="tab:red", label=f"tensile ({len(t)})", zorder=4)
        ax.scatter(sh["x"], sh["y"], s=12, marker="x", color="tab:blue", lw=0.8,
                   label=f"shear ({len(sh)})", zorder=4)
        ax.set_xlim(frame.cx - frame.half_width, frame.cx + frame.half_width)
        ax.set_ylim(frame.cy - frame.half_height, frame.cy + frame.half_height)
        ax.set_aspect("equal")
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_title(f"axial strain {1e3 * e:.2f} ‰", fontsize=9)
        ax.legend(loc="lower center", fontsize=7, frameon=False, bbox_to_anchor=(0.5, -0.16), ncol=2)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=130)
    return path


def counts_plot(runs: dict, path: str | Path) -> Path:
    """``runs``: name -> (cracks DataFrame, curve DataFrame with axial_strain, axial_stress)."""
    fig = Figure(figsize=(10, 4))
    ax1, ax2 = fig.subplots(1, 2)
    for k, (name, (cracks, curve)) in enumerate(runs.items()):
        col = f"C{k}"
        if curve is not None and len(curve):
            ax1.plot(1e3 * curve["axial_strain"], curve["axial_stress"] / 1e6, color=col, label=name)
        if len(cracks):
            grid = np.linspace(0, float(curve["axial_strain"].max()) if curve is not None
                               else float(cracks["axial_strain"].max()), 200)
            c = counts_over_strain(cracks, grid)
            ax2.plot(1e3 * c["axial_strain"], c["tensile"], color=col, label=f"{name} tensile")
            ax2.plot(1e3 * c["axial_strain"], c["shear"], color=col, ls="--", label=f"{name} shear")
    ax1.set_xlabel("axial strain (‰)")
    ax1.set_ylabel("axial stress (MPa)")
    ax1.legend(fontsize=8)
    ax2.set_xlabel("axial strain (‰)")
    ax2.set_ylabel("broken bonds (cumulative)")
    ax2.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=130)
    return path


MODE_STYLE = {"tensile": dict(color="tab:red", marker="o", s=9), "shear": dict(color="tab:blue", marker="x", s=14)}


def failed_specimen(cracks: pd.DataFrame, spheres, path: str | Path, title: str = "") -> Path:
    """Two views of a failed specimen: front (x-y) and side (z-y), load axis y up.  The
    spheres before loading (array of x, y, z, r) as grey discs, the cracks coloured by mode
    with their counts."""
    from matplotlib.collections import EllipseCollection
    s = np.asarray(spheres, float).reshape(-1, 4)
    fig = Figure(figsize=(6.0, 5.4))
    axes = fig.subplots(1, 2, sharey=True)
    handles = []
    for ax, (h, name) in zip(axes, ((0, "front, x–y"), (2, "side, z–y"))):
        if len(s):
            d = 2e3 * s[:, 3]
            ax.add_collection(EllipseCollection(d, d, np.zeros(len(s)), units="xy",
                                                offsets=np.column_stack([1e3 * s[:, h], 1e3 * s[:, 1]]),
                                                offset_transform=ax.transData, facecolors="0.6",
                                                edgecolors="none", alpha=0.12))
            ax.set_xlim(1e3 * (s[:, h] - s[:, 3]).min(), 1e3 * (s[:, h] + s[:, 3]).max())
            ax.set_ylim(1e3 * (s[:, 1] - s[:, 3]).min(), 1e3 * (s[:, 1] + s[:, 3]).max())
        handles = []
        for mode, style in MODE_STYLE.items():
            sel = cracks[cracks["mode"] == mode] if len(cracks) else cracks
            xs = "x" if h == 0 else "z"
            handles.append(ax.scatter(1e3 * sel[xs], 1e3 * sel["y"], label=f"{mode} cracks ({len(sel)})",
                                      linewidths=0.8, zorder=3, **style))
        ax.set_aspect("equal")
        ax.set_xlabel(f"{'x' if h == 0 else 'z'} (mm)")
        ax.set_title(name, fontsize=9)
    axes[0].set_ylabel("y, load axis (mm)")
    fig.legend(handles=handles, loc="lower center", ncol=2, fontsize=8, frameon=False)
    if title:
        fig.suptitle(title, fontsize=9)
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    path = Path(path)
    fig.savefig(path, dpi=120)
    return path
