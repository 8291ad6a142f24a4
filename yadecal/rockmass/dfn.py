"""Joint sets from field statistics -> disc parameters -> a seeded Monte Carlo DFN of discs.

Pure Python/numpy (no engine).  Conventions:

* Geographic frame of the DFN: x = East, y = North, z = Up (metres).  A plane of dip
  ``d`` and dip direction ``a`` has the upward unit normal
  ``n = (sin d sin a, sin d cos a, cos d)``; its pole (lower-hemisphere stereonet) is
  ``-n`` (trend ``a + 180``, plunge ``90 - d``).
* The YADE scene's frame has its load axis y vertical: ``to_scene`` maps geographic
  (E, N, U) to scene (x, y, z) = (N, U, E), which is what ``scenes/lab.py`` assumes for
  ``joint_dip`` / ``joint_dip_direction`` (its normal (sin d cos a, cos d, sin d sin a)).

Disc size and density, the paper's Eq. 4-7 (001_235eceba908ae238.txt, section 3.2):

* radius pdf negative exponential ``f(r) = pi/(2 l) exp(-pi r / (2 l))`` with mean
  ``r = 2 l / pi`` where ``l`` is the mean **full** trace length.  Their Table 2 gives the
  mean *half* trace length; Table 3's radii are reproduced only with ``l = 2 x half``
  (A: 2 x 1.68 -> r = 2.139 m, printed 2.14).  With ``l`` = half trace the radii would be
  half the printed ones.
* volume density ``lambda_V = lambda_d / (2 pi r^2)`` from the linear density
  ``lambda_d = 1 / mean spacing``.  This is exactly P32 = lambda_V E[pi r^2] = lambda_d for
  exponential radii (E[r^2] = 2 r^2): the DFN's joint area per volume equals the scanline
  frequency of a set of parallel joints.

What of their Table 3 is reproducible is checked by ``table3_reproduction`` (see
docs/jointed_rock.md): all four radii, but the linear densities only for set C and the
volume densities only for set A; B, C, D are not even consistent with Eq. 7 applied to
the paper's own printed radius and linear density.

Orientation laws: ``uniform`` (moment matched: mean +- sqrt(3) std), ``normal``, ``fisher``
(about the mean pole, kappa = 1/sigma^2 with sigma the one-axis angular standard deviation
in radians: the small-angle limit where the Fisher law is an isotropic 2-D normal with
per-axis variance 1/kappa), ``negative_exponential`` (deviation from the mean, random sign).
Length laws (radius, spacing): ``negative_exponential``, ``normal`` (truncated at 0),
``lognormal`` (moment matched).
"""
from __future__ import annotations

import csv
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np

ORIENTATION_LAWS = ("uniform", "normal", "fisher", "negative_exponential")
LENGTH_LAWS = ("negative_exponential", "normal", "lognormal", "uniform")

# Table 3 of 001_235eceba908ae238.txt as printed (also in shared/reference/README.md)
PAPER_TABLE3 = {
    "A": {"mean_radius_m": 2.14, "linear_density_per_m": 3.81, "volume_density_per_m3": 0.1325},
    "B": {"mean_radius_m": 2.77, "linear_density_per_m": 2.75, "volume_density_per_m3": 0.0612},
    "C": {"mean_radius_m": 2.25, "linear_density_per_m": 3.22, "volume_density_per_m3": 0.1047},
    "D": {"mean_radius_m": 2.50, "linear_density_per_m": 2.28, "volume_density_per_m3": 0.0657},
}


class DFNError(ValueError):
    pass


@dataclass(frozen=True)
class JointSet:
    """One joint set: orientation, size (half trace length) and spacing statistics."""
    name: str
    dip_direction_mean: float          # deg
    dip_direction_std: float
    dip_direction_law: str
    dip_mean: float                    # deg
    dip_std: float
    dip_law: str
    half_trace_mean: float             # m
    half_trace_std: float
    trace_law: str
    spacing_mean: float                # m
    spacing_std: float
    spacing_law: str
    count: int | None = None           # joints measured in the field
    fisher_kappa: float | None = None  # overrides kappa = 1/sigma^2 when the law is fisher

    def __post_init__(self):
        for law in (self.dip_direction_law, self.dip_law):
            if law not in ORIENTATION_LAWS:
                raise DFNError(f"set {self.name}: orientation law {law!r} unknown; choose one of {ORIENTATION_LAWS}")
        for law in (self.trace_law, self.spacing_law):
            if law not in LENGTH_LAWS:
                raise DFNError(f"set {self.name}: length law {law!r} unknown; choose one of {LENGTH_LAWS}")
        if not 0 <= self.dip_mean <= 90:
            raise DFNError(f"set {self.name}: mean dip {self.dip_mean} outside [0, 90] deg")
        if self.half_trace_mean <= 0 or self.spacing_mean <= 0:
            raise DFNError(f"set {self.name}: trace length and spacing must be > 0")

    # -- the paper's Eq. 5-7 -------------------------------------------------------------
    @property
    def mean_trace_length(self) -> float:
        """Mean full trace length l = 2 x mean half trace length (m)."""
        return 2.0 * self.half_trace_mean

    @property
    def mean_radius(self) -> float:
        """Eq. 5: mean disc radius r = 2 l / pi (m)."""
        return 2.0 * self.mean_trace_length / math.pi

    @property
    def radius_std(self) -> float:
        """Std of the radius: equal to the mean for the negative exponential law, else the
        half-trace std scaled like the mean (4/pi)."""
        if self.trace_law == "negative_exponential":
            return self.mean_radius
        return 4.0 / math.pi * self.half_trace_std

    @property
    def linear_density(self) -> float:
        """lambda_d = 1 / mean spacing (joints per m)."""
        return 1.0 / self.spacing_mean

    @property
    def volume_density(self) -> float:
        """Eq. 7: lambda_V = lambda_d / (2 pi r^2) (discs per m^3)."""
        return volume_density(self.linear_density, self.mean_radius)

    @property
    def kappa(self) -> float:
        if self.fisher_kappa:
            return float(self.fisher_kappa)
        sigma = math.radians(max(self.dip_std, 1e-3))
        return 1.0 / sigma ** 2

    def mean_normal(self) -> np.ndarray:
        return plane_normal(self.dip_mean, self.dip_direction_mean)

    def disc_parameters(self) -> dict:
        return {"set": self.name, "mean_trace_length_m": self.mean_trace_length,
                "mean_radius_m": self.mean_radius, "linear_density_per_m": self.linear_density,
                "volume_density_per_m3": self.volume_density,
                "p32_per_m": self.volume_density * math.pi * mean_square_radius(self)}


def volume_density(linear_density: float, mean_radius: float) -> float:
    """Eq. 7 of the paper: lambda_V = lambda_d / (2 pi r^2)."""
    return linear_density / (2.0 * math.pi * mean_radius ** 2)


def mean_square_radius(s: JointSet) -> float:
    """E[r^2] of the radius law actually sampled (exponential: 2 r^2)."""
    return s.mean_radius ** 2 + s.radius_std ** 2


# ---------------------------------------------------------------------------------------
# Reading the field statistics
# ---------------------------------------------------------------------------------------
def read_sets(path: str | Path) -> list[JointSet]:
    """Joint sets from a CSV with the columns of shared/reference/joint_sets_shuichang.csv."""
    out = []
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            try:
                out.append(JointSet(
                    name=row["set"],
                    dip_direction_mean=float(row["dip_direction_mean_deg"]),
                    dip_direction_std=float(row["dip_direction_std_deg"]),
                    dip_direction_law=row["dip_direction_law"].strip(),
                    dip_mean=float(row["dip_mean_deg"]), dip_std=float(row["dip_std_deg"]),
                    dip_law=row["dip_law"].strip(),
                    half_trace_mean=float(row["half_trace_length_mean_m"]),
                    half_trace_std=float(row["half_trace_length_std_m"]),
                    trace_law=row["trace_length_law"].strip(),
                    spacing_mean=float(row["spacing_mean_m"]), spacing_std=float(row["spacing_std_m"]),
                    spacing_law=row["spacing_law"].strip(),
                    count=int(row["count"]) if row.get("count") else None,
                    fisher_kappa=float(row["fisher_kappa"]) if row.get("fisher_kappa") else None))
            except KeyError as exc:
                raise DFNError(f"{path}: missing column {exc}") from None
    if not out:
        raise DFNError(f"{path}: no joint sets")
    return out


def table3_reproduction(sets: Sequence[JointSet]) -> list[dict]:
    """Our Eq. 5-7 numbers next to the paper's Table 3, and Eq. 7 re-applied to the
    paper's own printed radius and linear density (an internal consistency check)."""
    rows = []
    for s in sets:
        paper = PAPER_TABLE3.get(s.name)
        row = {"set": s.name, "mean_radius_m": s.mean_radius, "linear_density_per_m": s.linear_density,
               "volume_density_per_m3": s.volume_density}
        if paper:
            row["paper"] = dict(paper)
            row["volume_density_from_paper_r_and_lambda_d"] = volume_density(
                paper["linear_density_per_m"], paper["mean_radius_m"])
            row["spacing_implied_by_paper_lambda_d_m"] = 1.0 / paper["linear_density_per_m"]
            row["rel_error"] = {k: row[k] / paper[k] - 1.0 for k in paper}
        rows.append(row)
    return rows


# ---------------------------------------------------------------------------------------
# Orientation and length laws
# ---------------------------------------------------------------------------------------
def plane_normal(dip: float | np.ndarray, dip_direction: float | np.ndarray) -> np.ndarray:
    """Upward unit normal (E, N, U) of planes of the given dip and dip direction (deg)."""
    d, a = np.radians(dip), np.radians(dip_direction)
    return np.stack([np.sin(d) * np.sin(a), np.sin(d) * np.cos(a), np.cos(d)], axis=-1)


def normal_to_dip(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(dip, dip direction) in degrees of planes with unit normals n (either sign)."""
    n = np.atleast_2d(np.asarray(n, float))
    n = np.where(n[:, 2:3] < 0, -n, n)
    dip = np.degrees(np.arccos(np.clip(n[:, 2], -1, 1)))
    ddir = np.degrees(np.arctan2(n[:, 0], n[:, 1])) % 360.0
    return dip, ddir


def to_scene(v: Sequence[float]) -> list[float]:
    """Geographic (E, N, U) -> scene (x, y, z) = (N, U, E): the scene's load axis y is up."""
    return [float(v[1]), float(v[2]), float(v[0])]


def sample_angle(rng: np.random.Generator, law: str, mean: float, std: float, n: int) -> np.ndarray:
    if law == "uniform":
        h = math.sqrt(3.0) * std
        return rng.uniform(mean - h, mean + h, n)
    if law == "normal":
        return rng.normal(mean, std, n)
    if law == "negative_exponential":
        return mean + rng.choice([-1.0, 1.0], n) * rng.exponential(std, n)
    raise DFNError(f"angle law {law!r} cannot be sampled on its own")


def sample_fisher(rng: np.random.Generator, mean_normal: np.ndarray, kappa: float, n: int) -> np.ndarray:
    """Unit vectors from a Fisher distribution about ``mean_normal`` (exact inversion)."""
    u = rng.random(n)
    cos_t = 1.0 + np.log(u + (1.0 - u) * math.exp(-2.0 * kappa)) / kappa
    sin_t = np.sqrt(np.clip(1.0 - cos_t ** 2, 0.0, 1.0))
    phi = rng.uniform(0.0, 2 * math.pi, n)
    m = np.asarray(mean_normal, float) / np.linalg.norm(mean_normal)
    a = np.array([1.0, 0, 0]) if abs(m[0]) < 0.9 else np.array([0, 1.0, 0])
    e1 = np.cross(m, a)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(m, e1)
    return (cos_t[:, None] * m + (sin_t * np.cos(phi))[:, None] * e1 + (sin_t * np.sin(phi))[:, None] * e2)


def sample_orientations(rng: np.random.Generator, s: JointSet, n: int) -> tuple[np.ndarray, np.ndarray]:
    """(dip, dip_direction) in degrees, n samples of the set's orientation laws."""
    if "fisher" in (s.dip_law, s.dip_direction_law):
        dip, ddir = normal_to_dip(sample_fisher(rng, s.mean_normal(), s.kappa, n))
        return dip, ddir
    ddir = sample_angle(rng, s.dip_direction_law, s.dip_direction_mean, s.dip_direction_std, n) % 360.0
    dip = sample_angle(rng, s.dip_law, s.dip_mean, s.dip_std, n)
    # a dip beyond [0, 90] is the same plane seen from the other side: reflect it
    neg = dip < 0
    dip = np.abs(dip)
    ddir = np.where(neg, (ddir + 180.0) % 360.0, ddir)
    over = dip > 90
    dip = np.where(over, 180.0 - dip, dip)
    ddir = np.where(over, (ddir + 180.0) % 360.0, ddir)
    return dip, ddir


def sample_length(rng: np.random.Generator, law: str, mean: float, std: float, n: int) -> np.ndarray:
    if law == "negative_exponential":
        return rng.exponential(mean, n)
    if law == "normal":
        out = rng.normal(mean, std, n)
        bad = out <= 0
        while bad.any():                    # truncated at zero: redraw
            out[bad] = rng.normal(mean, std, int(bad.sum()))
            bad = out <= 0
        return out
    if law == "lognormal":
        s2 = math.log(1.0 + (std / mean) ** 2)
        return rng.lognormal(math.log(mean) - 0.5 * s2, math.sqrt(s2), n)
    if law == "uniform":
        h = math.sqrt(3.0) * std
        return rng.uniform(max(0.0, mean - h), mean + h, n)
    raise DFNError(f"length law {law!r} unknown")


def sample_radii(rng: np.random.Generator, s: JointSet, n: int) -> np.ndarray:
    return sample_length(rng, s.trace_law, s.mean_radius, s.radius_std, n)


# ---------------------------------------------------------------------------------------
# Monte Carlo DFN
# ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Disc:
    set: str
    centre: tuple[float, float, float]        # m, geographic
    normal: tuple[float, float, float]        # upward unit normal
    radius: float
    dip: float
    dip_direction: float

    def scene_joint(self, origin: Sequence[float] = (0, 0, 0), scale: float = 1.0) -> dict:
        """The disc as a ``joints`` entry of a YADE run (scene coordinates, see to_scene):
        centre = origin + scale x to_scene(centre), radius x scale."""
        c = to_scene(self.centre)
        return {"normal": to_scene(self.normal), "radius": float(self.radius * scale),
                "centre": [float(origin[k] + scale * c[k]) for k in range(3)], "set": self.set}


@dataclass
class DFN:
    box_min: tuple[float, float, float]
    box_max: tuple[float, float, float]
    seed: int
    discs: list[Disc] = field(default_factory=list)
    expected: dict = field(default_factory=dict)     # set -> lambda_V x generation volume

    def count(self, set_name: str | None = None) -> int:
        return sum(1 for d in self.discs if set_name is None or d.set == set_name)

    def p32(self) -> float:
        """Disc area (whole discs) per volume of the box: an upper bound of the in-box P32."""
        vol = float(np.prod(np.subtract(self.box_max, self.box_min)))
        return sum(math.pi * d.radius ** 2 for d in self.discs) / vol

    def scene_joints(self, origin=(0, 0, 0), scale: float = 1.0, min_radius: float = 0.0) -> list[dict]:
        return [d.scene_joint(origin, scale) for d in self.discs if d.radius * scale >= min_radius]

    def as_dict(self) -> dict:
        return {"box_min": list(self.box_min), "box_max": list(self.box_max), "seed": self.seed,
                "expected": self.expected, "discs": [asdict(d) for d in self.discs]}


def generate(sets: Iterable[JointSet], box: float | Sequence[float] = 10.0, seed: int = 0,
             margin: float = 0.0, intensity_factor: float = 1.0,
             min_radius: float = 0.0) -> DFN:
    """A seeded Monte Carlo DFN: per set a Poisson number of discs with mean
    lambda_V x V (V: the box enlarged by ``margin`` on every side, so that discs centred just
    outside still cut it), centres uniform, orientation and radius from the set's laws.
    ``intensity_factor`` thins every set (1 = field density); discs smaller than
    ``min_radius`` are dropped after sampling (counted in ``expected`` before dropping).
    The box spans [0, L] on each axis (geographic E, N, U)."""
    size = np.broadcast_to(np.asarray(box, float), (3,)).astype(float)
    if (size <= 0).any():
        raise DFNError("box sides must be > 0")
    lo, hi = -margin * np.ones(3), size + margin
    vol = float(np.prod(hi - lo))
    rng = np.random.default_rng(seed)
    dfn = DFN(tuple(float(v) for v in np.zeros(3)), tuple(float(v) for v in size), int(seed))
    for s in sets:
        mean_n = s.volume_density * vol * intensity_factor
        dfn.expected[s.name] = mean_n
        n = int(rng.poisson(mean_n))
        centres = rng.uniform(lo, hi, (n, 3))
        dip, ddir = sample_orientations(rng, s, n)
        normals = plane_normal(dip, ddir).reshape(n, 3)
        radii = sample_radii(rng, s, n)
        for k in range(n):
            if radii[k] < min_radius:
                continue
            dfn.discs.append(Disc(s.name, tuple(map(float, centres[k])), tuple(map(float, normals[k])),
                                  float(radii[k]), float(dip[k]), float(ddir[k])))
    return dfn


# ---------------------------------------------------------------------------------------
# Sections and scanlines
# ---------------------------------------------------------------------------------------
def section_traces(dfn: DFN, axis: int = 1, position: float | None = None) -> list[dict]:
    """Traces of the discs on the section plane ``coord[axis] = position`` (default: the
    middle of the box), clipped to the box face: segments in the plane's two other axes.
    Returns [{set, p0, p1, length}] with 2-D end points (u, v) = the remaining axes in order."""
    lo, hi = np.asarray(dfn.box_min), np.asarray(dfn.box_max)
    pos = 0.5 * (lo[axis] + hi[axis]) if position is None else float(position)
    e = np.zeros(3)
    e[axis] = 1.0
    uv = [k for k in range(3) if k != axis]
    out = []
    for d in dfn.discs:
        n, c = np.asarray(d.normal), np.asarray(d.centre)
        direction = np.cross(n, e)
        norm = np.linalg.norm(direction)
        if norm < 1e-9:                      # disc parallel to the section
            continue
        direction /= norm
        # a point on both planes: n.x = n.c and x[axis] = pos, closest to the disc centre
        # x = c + alpha n' with n' the in-disc direction normal to the line
        w = np.cross(direction, n)           # in the disc plane, perpendicular to the line
        denom = w[axis]
        if abs(denom) < 1e-12:
            continue
        t = (pos - c[axis]) / denom
        dist = abs(t)                        # |w| = 1: distance of the line from the centre
        if dist >= d.radius:
            continue
        foot = c + t * w
        half = math.sqrt(d.radius ** 2 - dist ** 2)
        p0, p1 = foot - half * direction, foot + half * direction
        seg = _clip_segment(p0[uv], p1[uv], lo[uv], hi[uv])
        if seg is None:
            continue
        a, b = seg
        out.append({"set": d.set, "p0": a.tolist(), "p1": b.tolist(),
                    "length": float(np.linalg.norm(b - a)), "unclipped_length": 2 * half})
    return out


def _clip_segment(p0, p1, lo, hi):
    """Liang-Barsky clipping of a 2-D segment to the rectangle [lo, hi]."""
    t0, t1 = 0.0, 1.0
    dp = p1 - p0
    for k in range(2):
        for p, q in ((-dp[k], p0[k] - lo[k]), (dp[k], hi[k] - p0[k])):
            if abs(p) < 1e-15:
                if q < 0:
                    return None
                continue
            r = q / p
            if p < 0:
                t0 = max(t0, r)
            else:
                t1 = min(t1, r)
            if t0 > t1:
                return None
    return p0 + t0 * dp, p0 + t1 * dp


def scanline_frequency(dfn: DFN, direction: Sequence[float], point: Sequence[float] | None = None,
                       set_name: str | None = None) -> float:
    """Discs crossed per metre by the scanline through ``point`` (default: box centre)
    along ``direction``, inside the box."""
    lo, hi = np.asarray(dfn.box_min), np.asarray(dfn.box_max)
    p = 0.5 * (lo + hi) if point is None else np.asarray(point, float)
    u = np.asarray(direction, float) / np.linalg.norm(direction)
    # the part of the line inside the box
    with np.errstate(divide="ignore", invalid="ignore"):
        ta, tb = (lo - p) / u, (hi - p) / u
    tmin = np.nanmax(np.where(np.isfinite(ta), np.minimum(ta, tb), -np.inf))
    tmax = np.nanmin(np.where(np.isfinite(tb), np.maximum(ta, tb), np.inf))
    hits = 0
    for d in dfn.discs:
        if set_name is not None and d.set != set_name:
            continue
        n, c = np.asarray(d.normal), np.asarray(d.centre)
        den = n.dot(u)
        if abs(den) < 1e-12:
            continue
        t = n.dot(c - p) / den
        if tmin <= t <= tmax and np.linalg.norm(p + t * u - c) <= d.radius:
            hits += 1
    return hits / (tmax - tmin)
