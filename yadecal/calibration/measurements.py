"""Laboratory measurements: read, validate and convert to SI units.

Long format, one row per measured quantity::

    test,confining_pressure_MPa,property,value,unit[,std][,joint_dip_deg][,specimen][,curve][,rock][,source]
    ucs,0,peak_stress,102.61,MPa,1.5

``confining_pressure_MPa`` is the lateral stress (0 unconfined; the normal stress of a
direct shear test); for ``cohesion`` and ``friction_angle`` rows it may be a range
``10-25``: the confinements over which the Mohr–Coulomb envelope was fitted.
Every problem is reported with file, line and field before any DEM run
(``MeasurementError`` carries them all at once).
"""
from __future__ import annotations

import csv
import io
import math
import re
from dataclasses import dataclass, replace
from pathlib import Path

TESTS = ("ucs", "triaxial_compression", "triaxial_extension", "direct_tension", "brazilian",
         "uniaxial_strain", "direct_shear")
STRESS_UNITS = {"Pa": 1.0, "kPa": 1e3, "MPa": 1e6, "GPa": 1e9}
PROPERTIES = {   # property -> allowed units -> factor to SI
    "peak_stress": STRESS_UNITS, "youngs_modulus": STRESS_UNITS, "tensile_strength": STRESS_UNITS,
    "peak_shear_stress": STRESS_UNITS, "residual_shear_stress": STRESS_UNITS, "cohesion": STRESS_UNITS,
    "poissons_ratio": {"-": 1.0, "": 1.0}, "friction_angle": {"deg": 1.0},
    # granular (non-bonded) triaxial tests, one run each: the mobilised angle at peak,
    # sin phi = (s1 - s3)/(s1 + s3), and the porosity of the sample before shearing
    "friction_angle_peak": {"deg": 1.0}, "porosity": {"-": 1.0, "": 1.0},
    # axial strain at the peak (compression shortening or tension elongation, positive)
    "strain_at_peak": {"-": 1.0, "": 1.0, "%": 0.01, "permille": 1e-3},
    # Brazilian: 2P/(pi D t) at the peak of the whole curve, where tensile_strength is read at
    # the load at which the disc failed at its centre (scenes/curves.py, brazilian_failure)
    "tensile_strength_peak": STRESS_UNITS,
}
ALIASES = {"joint_cohesion": "cohesion", "joint_friction_angle": "friction_angle"}
ALLOWED = {   # which properties each test can yield
    "ucs": {"peak_stress", "youngs_modulus", "poissons_ratio", "strain_at_peak"},
    "triaxial_compression": {"peak_stress", "youngs_modulus", "poissons_ratio", "cohesion", "friction_angle",
                             "strain_at_peak",
                             "friction_angle_peak", "porosity"},
    "triaxial_extension": {"peak_stress", "cohesion", "friction_angle"},
    "direct_tension": {"tensile_strength", "strain_at_peak"},
    "brazilian": {"tensile_strength", "tensile_strength_peak"},
    "uniaxial_strain": {"youngs_modulus", "poissons_ratio"},
    "direct_shear": {"peak_shear_stress", "residual_shear_stress", "cohesion", "friction_angle"},
}
# Magnitudes a rock test can give (SI), to catch a wrong unit or a typo before any DEM run.
# Strengths, moduli and strains must be strictly positive: the calibration matches relative
# errors.  (Angles, Poisson's ratio and porosity have their bounds by definition, below.)
PLAUSIBLE = {
    "peak_stress": (1e3, 5e9), "youngs_modulus": (1e6, 1e12), "tensile_strength": (1e2, 1e9),
    "tensile_strength_peak": (1e2, 1e9),
    "peak_shear_stress": (1e2, 2e9), "residual_shear_stress": (1e2, 2e9), "cohesion": (1e2, 2e9),
    "strain_at_peak": (1e-6, 0.5),
}
DENSITY_UNITS = {"kg/m3": 1.0, "": 1.0}
DISPLAY_UNIT = {"peak_stress": "MPa", "youngs_modulus": "GPa", "tensile_strength": "MPa",
                "tensile_strength_peak": "MPa",
                "peak_shear_stress": "MPa", "residual_shear_stress": "MPa", "cohesion": "MPa",
                "poissons_ratio": "-", "friction_angle": "deg", "friction_angle_peak": "deg", "porosity": "-",
                "strain_at_peak": "permille"}
REQUIRED = ("test", "confining_pressure_MPa", "property", "value", "unit")


class MeasurementError(ValueError):
    def __init__(self, problems: list[str]):
        self.problems = problems
        super().__init__("invalid measurements:\n  " + "\n  ".join(problems))


@dataclass(frozen=True)
class Measurement:
    test: str
    property: str
    value: float                         # SI
    unit: str                            # the unit it was given in
    confining_pressure: float = 0.0      # Pa (lower end of a range)
    confining_range: tuple[float, float] | None = None   # Pa, for envelope properties
    std: float | None = None             # SI, one standard deviation
    joint_dip: float | None = None       # deg
    specimen: str = ""
    curve: str | None = None
    line: int = 0
    source: str = ""

    @property
    def is_envelope(self) -> bool:
        """Cohesion and friction angle come from a fit over several tests, not one run."""
        return self.property in ("cohesion", "friction_angle")

    @property
    def condition(self) -> tuple:
        """The DEM run this measurement is compared with: (test, confining_pressure, joint_dip)."""
        return (self.test, round(self.confining_pressure, 3), self.joint_dip)

    @property
    def label(self) -> str:
        s = f"{self.test}"
        if self.is_envelope and self.confining_range:
            lo, hi = self.confining_range
            s += f" σ3 {lo / 1e6:g}–{hi / 1e6:g} MPa"
        elif self.test not in ("ucs", "direct_tension", "brazilian"):
            s += f" σ3={self.confining_pressure / 1e6:g} MPa"
        if self.joint_dip is not None:
            s += f" dip {self.joint_dip:g}°"
        return f"{s}: {self.property}"

    @property
    def key(self) -> str:
        """A response name, unique per measured quantity, usable as a column name."""
        s = f"{self.test}_p{self.confining_pressure / 1e6:g}"
        if self.confining_range:
            s = f"{self.test}_p{self.confining_range[0] / 1e6:g}-{self.confining_range[1] / 1e6:g}"
        if self.joint_dip is not None:
            s += f"_dip{self.joint_dip:g}"
        return f"{s}_{self.property}"

    def to_display(self, v_si: float | None) -> float | None:
        """SI -> the unit the measurement was given in."""
        if v_si is None:
            return None
        return v_si / PROPERTIES[self.property].get(self.unit, 1.0)


@dataclass
class Measurements:
    rows: list[Measurement]
    path: str = ""
    density: float | None = None       # bulk density (kg/m3) if a `lab,density` row is given

    def __iter__(self):
        return iter(self.rows)

    def __len__(self):
        return len(self.rows)

    def conditions(self) -> list[tuple]:
        """The distinct DEM runs needed: (test, confining_pressure Pa, joint_dip) in file order.
        Envelope rows (cohesion, friction angle) need triaxial runs across their range."""
        out: list[tuple] = []
        for m in self.rows:
            if m.is_envelope:
                lo, hi = m.confining_range or (m.confining_pressure, m.confining_pressure)
                if m.test == "direct_shear":
                    levels = [lo, 0.5 * (lo + hi), hi] if hi > lo else [max(lo, 1e5), 2 * max(lo, 1e5), 3 * max(lo, 1e5)]
                else:
                    levels = [lo, 0.5 * (lo + hi), hi] if hi > lo else [0.0, 5e6, 10e6]
                conds = [(m.test, round(p, 3), m.joint_dip) for p in levels]
            else:
                conds = [m.condition]
            for c in conds:
                if c not in out:
                    out.append(c)
        return out

    def select(self, keys) -> "Measurements":
        keys = set(keys)
        return replace(self, rows=[m for m in self.rows if m.key in keys])


def _parse_pressure(text: str) -> tuple[float, tuple[float, float] | None]:
    """'5' -> (5e6, None); '10-25' -> (10e6, (10e6, 25e6)); '' -> (0, None).  MPa in, Pa out."""
    text = (text or "").strip()
    if text == "":
        return 0.0, None
    m = re.fullmatch(r"([0-9.]+(?:[eE][+-]?[0-9]+)?)\s*-\s*([0-9.]+(?:[eE][+-]?[0-9]+)?)", text)
    if m:
        lo, hi = float(m.group(1)) * 1e6, float(m.group(2)) * 1e6
        if not hi > lo:
            raise ValueError(f"range {text!r} must be low-high")
        return lo, (lo, hi)
    return float(text) * 1e6, None


def read_text_file(path: str | Path, what: str = "file") -> str:
    """The text of a UTF-8 file (a byte-order mark is dropped; UTF-16 with a BOM is decoded);
    a binary or otherwise encoded file raises ``MeasurementError`` with one sentence."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise MeasurementError([f"{path}: cannot read the {what}: {exc.strerror or exc}"]) from None
    if data.startswith((b"\xff\xfe", b"\xfe\xff")):
        try:
            return data.decode("utf-16")
        except UnicodeDecodeError:
            raise MeasurementError([f"{path}: the {what} starts like UTF-16 but does not decode; "
                                    "save it as UTF-8 text"]) from None
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data[:exc.start].count(b"\n") + 1
        raise MeasurementError([f"{path}:{line}: the {what} is not UTF-8 text (byte 0x{data[exc.start]:02x}); "
                                "save it as UTF-8 text"]) from None
    if "\0" in text:
        line = text[:text.index("\0")].count("\n") + 1
        raise MeasurementError([f"{path}:{line}: the {what} holds NUL bytes: a binary file, "
                                "or UTF-16 without a byte-order mark; save it as UTF-8 text"])
    return text


def _check_magnitude(prop: str, value: float, unit: str) -> str | None:
    """Why a measured value (SI) is not physically plausible for ``prop``, or None."""
    if prop == "poissons_ratio" and not 0.0 < value <= 0.5:
        return f"Poisson's ratio {value} outside 0-0.5 (0 excluded: errors are relative)"
    if prop in ("friction_angle", "friction_angle_peak") and not 0.0 < value < 90.0:
        return f"friction angle {value} deg outside (0, 90)"
    if prop == "porosity" and not 0.0 < value < 1.0:
        return f"porosity {value} outside (0, 1)"
    if prop not in PLAUSIBLE:
        return None
    factor = PROPERTIES[prop][unit]
    shown = f"{prop} = {value / factor:g} {unit}".rstrip(" -")
    if value < 0:
        return f"{shown} must not be negative"
    if value == 0:
        return f"{shown} must be positive (a zero cannot be matched to a relative tolerance)"
    low, high = PLAUSIBLE[prop]
    if not low <= value <= high:
        return (f"{shown} is not a physically plausible magnitude (expected {low / factor:g} to "
                f"{high / factor:g} {unit}".rstrip(" -") + "); check the value and its unit")
    return None


def _parse_density(raw: dict, where: str) -> tuple[float | None, str | None]:
    """A ``lab,density`` row -> (kg/m3, problem)."""
    from yadecal.lab.parameters import MATERIAL
    unit = (raw.get("unit") or "").strip()
    try:
        value = float(raw.get("value") or "")
    except ValueError:
        return None, f"{where}: value: {raw.get('value')!r} is not a number"
    if unit not in DENSITY_UNITS:
        hint = f" ({value:g} g/cm3 = {1000 * value:g} kg/m3)" if unit == "g/cm3" else ""
        return None, f"{where}: unit: density must be given in kg/m3, not {unit!r}{hint}"
    p = MATERIAL["density"]
    if not (math.isfinite(value) and p.low <= value <= p.high):
        return None, (f"{where}: value: density {value:g} kg/m3 is not a plausible rock density "
                      f"({p.low:g}-{p.high:g} kg/m3; a value in g/cm3 must be multiplied by 1000)")
    return value * DENSITY_UNITS[unit], None


def load_measurements(path: str | Path, rock: str | None = None) -> Measurements:
    """Read and validate a measurements CSV.  ``rock`` selects rows of a multi-rock file
    (a ``rock`` column, as in the papers' reference table)."""
    path = Path(path)
    problems: list[str] = []
    if not path.exists():
        raise MeasurementError([f"{path}: file not found"])
    text = read_text_file(path, "measurements file")
    reader = csv.DictReader(io.StringIO(text, newline=""))
    header = [(h or "").strip() for h in (reader.fieldnames or [])]
    reader.fieldnames = header
    missing = [c for c in REQUIRED if c not in header]
    if missing:
        raise MeasurementError([f"{path}:1: missing column(s) {', '.join(missing)} "
                                f"(required: {', '.join(REQUIRED)})"])
    if rock is not None and "rock" not in header:
        raise MeasurementError([f"{path}:1: --rock given but the file has no 'rock' column"])
    raw_rows = list(reader)
    if rock is None and "rock" in header:
        rocks = sorted({(r.get("rock") or "").strip() for r in raw_rows} - {""})
        if len(rocks) > 1:
            raise MeasurementError([f"{path}: the file holds {len(rocks)} rocks ({', '.join(rocks)}); "
                                    "name one (--rock)"])
    rows, seen, density = [], {}, None
    rocks_seen = set()
    for n, raw in enumerate(raw_rows, start=2):
        where = f"{path}:{n}"
        if rock is not None:
            rocks_seen.add(raw.get("rock"))
            if raw.get("rock") != rock:
                continue
        test = (raw.get("test") or "").strip()
        prop = ALIASES.get((raw.get("property") or "").strip(), (raw.get("property") or "").strip())
        unit = (raw.get("unit") or "").strip()
        if test == "lab" and prop == "density":
            density, problem = _parse_density(raw, where)
            if problem:
                problems.append(problem)
            continue
        if test not in TESTS:
            problems.append(f"{where}: test: unknown test {test!r} (known: {', '.join(TESTS)})")
            continue
        if prop not in PROPERTIES:
            problems.append(f"{where}: property: unknown property {prop!r} "
                            f"(known: {', '.join(PROPERTIES)})")
            continue
        if prop not in ALLOWED[test]:
            problems.append(f"{where}: property: a {test} test does not give {prop} "
                            f"(it gives {', '.join(sorted(ALLOWED[test]))})")
            continue
        if unit not in PROPERTIES[prop]:
            problems.append(f"{where}: unit: {unit!r} does not fit {prop} "
                            f"(use {', '.join(u for u in PROPERTIES[prop] if u)})")
            continue
        try:
            value = float(raw["value"])
        except (TypeError, ValueError):
            problems.append(f"{where}: value: {raw.get('value')!r} is not a number")
            continue
        if not math.isfinite(value):
            problems.append(f"{where}: value: {value} is not finite")
            continue
        problem = _check_magnitude(prop, value * PROPERTIES[prop][unit], unit)
        if problem:
            problems.append(f"{where}: value: {problem}")
            continue
        try:
            cp, cp_range = _parse_pressure(raw.get("confining_pressure_MPa", ""))
        except ValueError as exc:
            problems.append(f"{where}: confining_pressure_MPa: {exc}")
            continue
        if cp < 0:
            problems.append(f"{where}: confining_pressure_MPa: must not be negative")
            continue
        std = None
        if (raw.get("std") or "").strip():
            try:
                std = float(raw["std"]) * PROPERTIES[prop][unit]
            except ValueError:
                problems.append(f"{where}: std: {raw['std']!r} is not a number")
                continue
            if not (math.isfinite(std) and std >= 0):
                problems.append(f"{where}: std: must be a non-negative number")
                continue
        dip = None
        if (raw.get("joint_dip_deg") or "").strip():
            try:
                dip = float(raw["joint_dip_deg"])
            except ValueError:
                problems.append(f"{where}: joint_dip_deg: {raw['joint_dip_deg']!r} is not a number")
                continue
            if not 0 <= dip <= 90:
                problems.append(f"{where}: joint_dip_deg: {dip} outside 0-90")
                continue
        m = Measurement(test=test, property=prop, value=value * PROPERTIES[prop][unit], unit=unit,
                        confining_pressure=cp, confining_range=cp_range, std=std, joint_dip=dip,
                        specimen=(raw.get("specimen") or "").strip(),
                        curve=(raw.get("curve") or "").strip() or None, line=n,
                        source=(raw.get("source") or "").strip())
        ident = (m.key, m.specimen)
        if ident in seen:
            problems.append(f"{where}: duplicate of line {seen[ident]} ({m.label})")
            continue
        seen[ident] = n
        if m.curve and not (path.parent / m.curve).exists():
            problems.append(f"{where}: curve: file {m.curve!r} not found next to {path.name}")
            continue
        rows.append(m)
    if rock is not None and not rows and not problems:
        problems.append(f"{path}: no rows for rock {rock!r} (rocks: {', '.join(sorted(r for r in rocks_seen if r))})")
    if not rows and not problems:
        problems.append(f"{path}: no measurements")
    if problems:
        raise MeasurementError(problems)
    return Measurements(rows=rows, path=str(path), density=density)


def load_curve(path: str | Path) -> dict:
    """A measured stress-strain curve: columns axial_strain, axial_stress_MPa[, lateral_strain]."""
    text = read_text_file(path, "curve file")
    reader = csv.DictReader(io.StringIO(text, newline=""))
    cols = reader.fieldnames or []
    if "axial_strain" not in cols or "axial_stress_MPa" not in cols:
        raise MeasurementError([f"{path}:1: a curve needs columns axial_strain, axial_stress_MPa"])
    out: dict = {c: [] for c in cols}
    for n, row in enumerate(reader, start=2):
        for c in cols:
            try:
                out[c].append(float(row[c]))
            except (TypeError, ValueError):
                raise MeasurementError([f"{path}:{n}: {c}: {row[c]!r} is not a number"]) from None
    return out


def write_measurements(rows: list[dict], path) -> Path:
    """Write rows (dicts with the measurement columns, values in display units) as a
    measurements CSV that :func:`load_measurements` reads; returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    return path
