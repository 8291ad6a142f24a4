"""Cracks of one DEM run: load ``cracks.csv``, count them over strain by mode, group them by
where they are relative to the opening, and order the groups by first appearance.

``cracks.csv`` is written by ``scenes/lab.py`` (``CrackCounter.write``): one row per broken
bond with ``iteration, x, y, z, mode, axial_strain`` (mode ``tensile`` | ``shear``; the last
column is the axial strain, compression positive, at that iteration).  Pure: no engine here.

Grouping rule (a geometric rule in the x-y face; the load is along y)
----------------------------------------------------------------------
Coordinates relative to the opening centre are scaled by the opening's half-width ``hx`` and
half-height ``hy`` (bounding box; a circle: hx = hy = r), ``u = dx / hx``, ``v = dy / hy``,
``rho = hypot(u, v)`` (rho = 1 on a circle's edge, the middle of a square's side or of the
D-shape's floor; sqrt 2 at a square's corner).

* near the opening, ``rho <= near`` (default 2.5), by the angle ``phi = atan2(|v|, |u|)``:
  - ``roof_floor``  phi >= 60 deg: above or below the opening (the paper's initial tensile
    cracks 1a/1b, which run along the load from the roof and the floor);
  - ``sidewalls``   phi <= 30 deg: beside it (spalling, cracks 2a/2b);
  - ``corners``     30 < phi < 60 deg: the diagonal sectors (secondary tensile cracks 3a/3b,
    which start off the corners and grow along the load towards the opening);
* farther away, ``rho > near``:
  - ``diagonal_band`` within ``band`` (default 0.1 x the face width) of either diagonal of the
    face (lines through the centre towards its corners): the shear cracks 4a/4b;
  - ``other``: the rest (ends, far field).
An intact specimen has no opening: its cracks are grouped with the frame of a reference
opening (the equal-area circle), so that the groups can be compared.

First appearance of a group: the strain at which its cumulative count reaches ``min_count``
(default 3), so that one isolated early break does not decide the order; the strain of its
very first crack is reported too.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

GROUPS = ("roof_floor", "sidewalls", "corners", "diagonal_band", "other")
MODES = ("tensile", "shear")
COLUMNS = ("iteration", "x", "y", "z", "mode", "axial_strain")


@dataclass(frozen=True)
class Frame:
    """Where the opening and the face are: opening centre (cx, cy), half-extents (hx, hy),
    face half-width and half-height (for the diagonals)."""
    cx: float
    cy: float
    hx: float
    hy: float
    half_width: float
    half_height: float
    opening: str | None = None     # circle | square | d_shape | None (reference frame only)

    @classmethod
    def from_specimen_data(cls, data: dict, reference_half_size: float | None = None) -> "Frame":
        """From a specimen JSON (``yadecal.lab.specimen.load``); an intact specimen needs
        ``reference_half_size`` (e.g. the radius of the equal-area circle)."""
        lo, hi = np.asarray(data["box_min"], float), np.asarray(data["box_max"], float)
        op = data.get("opening")
        if op:
            (cx, cy), (hx, hy), kind = op["centre"], op["half_extents"], op["type"]
        else:
            if reference_half_size is None:
                raise ValueError("an intact specimen needs reference_half_size for its frame")
            cx, cy = 0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1])
            hx = hy = float(reference_half_size)
            kind = None
        return cls(float(cx), float(cy), float(hx), float(hy), 0.5 * float(hi[0] - lo[0]),
                   0.5 * float(hi[1] - lo[1]), kind)


def load_cracks(path: str | Path) -> pd.DataFrame:
    """cracks.csv as a DataFrame (columns ``COLUMNS``; the strain column is renamed
    ``axial_strain`` whatever the test wrote), sorted by iteration."""
    df = pd.read_csv(path)
    if len(df.columns) == 6 and df.columns[5] != "axial_strain":
        df = df.rename(columns={df.columns[5]: "axial_strain"})
    missing = [c for c in COLUMNS if c not in df.columns]
    if missing:
        raise ValueError(f"{path}: missing columns {missing}")
    bad = set(df["mode"]) - set(MODES)
    if bad:
        raise ValueError(f"{path}: unknown crack modes {sorted(bad)}")
    return df.sort_values("iteration", kind="stable").reset_index(drop=True)


def counts_over_strain(cracks: pd.DataFrame, strains=None) -> pd.DataFrame:
    """Cumulative counts of tensile, shear and all cracks at each strain (default: at every
    distinct crack strain)."""
    e = cracks["axial_strain"].to_numpy(float)
    if strains is None:
        strains = np.unique(e)
    strains = np.asarray(strains, float)
    out = {"axial_strain": strains}
    for m in MODES:
        em = np.sort(e[cracks["mode"].to_numpy() == m])
        out[m] = np.searchsorted(em, strains, side="right")
    out["total"] = out["tensile"] + out["shear"]
    return pd.DataFrame(out)


def classify(cracks: pd.DataFrame, frame: Frame, near: float = 2.5,
             band: float | None = None) -> np.ndarray:
    """The group (``GROUPS``) of every crack, by the rule in the module docstring."""
    dx = cracks["x"].to_numpy(float) - frame.cx
    dy = cracks["y"].to_numpy(float) - frame.cy
    u, v = dx / frame.hx, dy / frame.hy
    rho = np.hypot(u, v)
    phi = np.degrees(np.arctan2(np.abs(v), np.abs(u)))
    band = 0.1 * 2 * frame.half_width if band is None else band
    # distance to the nearer diagonal: lines through the centre along (+-W/2, H/2)
    a, b = frame.half_width, frame.half_height
    norm = math.hypot(a, b)
    d_diag = np.minimum(np.abs(b * dx - a * dy), np.abs(b * dx + a * dy)) / norm
    groups = np.where(phi >= 60, "roof_floor", np.where(phi <= 30, "sidewalls", "corners"))
    far = np.where(d_diag <= band, "diagonal_band", "other")
    return np.where(rho <= near, groups, far).astype(object)


def group_table(cracks: pd.DataFrame, groups: np.ndarray, min_count: int = 3) -> pd.DataFrame:
    """Per group: count, tensile and shear counts, strain of the first crack, onset strain
    (the ``min_count``-th crack; NaN if fewer) and rank of first appearance (by onset; groups
    that never reach ``min_count`` come last, unranked).  Sorted by onset."""
    rows = []
    e = cracks["axial_strain"].to_numpy(float)
    mode = cracks["mode"].to_numpy()
    for g in GROUPS:
        sel = groups == g
        eg = np.sort(e[sel])
        rows.append({"group": g, "count": int(sel.sum()),
                     "tensile": int((sel & (mode == "tensile")).sum()),
                     "shear": int((sel & (mode == "shear")).sum()),
                     "first_strain": float(eg[0]) if len(eg) else math.nan,
                     "onset_strain": float(eg[min_count - 1]) if len(eg) >= min_count else math.nan})
    df = pd.DataFrame(rows).sort_values(["onset_strain", "first_strain"], na_position="last",
                                        kind="stable").reset_index(drop=True)
    ranked = df["onset_strain"].notna()
    df["order"] = np.where(ranked, np.cumsum(ranked), 0)
    return df


def appearance_order(table: pd.DataFrame, groups=GROUPS[:4]) -> list[str]:
    """The named groups in order of first appearance (those that appeared)."""
    t = table[table["group"].isin(groups) & (table["order"] > 0)]
    return list(t.sort_values("order")["group"])


def follows_sequence(order: list[str], expected=("roof_floor", "sidewalls", "corners",
                                                 "diagonal_band")) -> bool:
    """True when the groups that appeared did so in the expected relative order and the
    first of the expected sequence came first."""
    seen = [g for g in order if g in expected]
    if not seen or seen[0] != expected[0]:
        return False
    idx = [expected.index(g) for g in seen]
    return idx == sorted(idx)
