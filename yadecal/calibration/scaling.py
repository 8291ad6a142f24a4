"""Dimensional scaling of a bonded-particle model: the design spans only what is dimensionless.

At a fixed resolution and packing, a quasi-static bonded-sphere model with linear contacts is
homogeneous in its two dimensional micro-parameters: multiply every bond strength by L and
every stress the specimen carries (peaks, tensile strength, cohesion, the confining pressure
itself) is multiplied by L; multiply the contact modulus by M and every modulus is
multiplied by M, with the strengths unchanged (the same forces break the same bonds, only at
strains divided by M).  Poisson's ratio and friction angles depend on the dimensionless
parameters only: kn/ks, the inter-particle friction, the shear/tensile bond strength ratio
and any effect parameter.  So a triaxial peak at confinement s3 and bond strength sb is
sb x q(s3 / sb), with q a function of the dimensionless parameters alone.

:class:`ScaledSpace` splits a project's free parameters into the two *scales*
(``bond_tensile_strength``, ``contact_modulus``) and the *shape* factors (everything else,
``bond_shear_strength`` as the ratio ``bond_strength_ratio``), normalises responses
(``normalised``), and finds the scales that fit the measurements in closed form for given
shape factors (``best_scales``).  ``workflows/scaling_check.py`` measures how well the
scaling holds in YADE.  Where it does not apply (a stiffness or stress among the other
parameters, a test on LIGGGHTS) ``ScaledSpace.of`` says why and the calibration uses the
full design.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from yadecal.calibration.project import SPECIMEN_FACTORS, Project, parameter_unit
from yadecal.lab.parameters import MATERIAL
from yadecal.stats.problem import Factor, Problem

STRENGTH, MODULUS, SHEAR, RATIO = ("bond_tensile_strength", "contact_modulus", "bond_shear_strength",
                                   "bond_strength_ratio")
STRESSES = {"peak_stress", "tensile_strength", "tensile_strength_peak", "cohesion", "peak_shear_stress",
            "residual_shear_stress"}
# property -> exponents (a, b): the response scales as strength^a x modulus^b
DIMENSION = {**{p: (1, 0) for p in STRESSES}, "youngs_modulus": (0, 1), "strain_at_peak": (1, -1)}
CONFINED = ("triaxial_compression", "triaxial_extension", "direct_shear")
# fixed parameters that may carry units of stress without breaking the scaling
SCALED_FIXED = {STRENGTH, SHEAR, MODULUS, "density"}


def dimension(prop: str) -> tuple[int, int]:
    return DIMENSION.get(prop, (0, 0))


@dataclass(frozen=True)
class ScaledSpace:
    project: Project
    strength_free: bool
    modulus_free: bool
    shape_names: tuple          # design factors (bond_strength_ratio for a free shear strength)

    # -- construction ---------------------------------------------------------------------
    @classmethod
    def of(cls, project: Project, measurements) -> tuple["ScaledSpace | None", str]:
        """The scaled space of a project, or (None, why the scaling does not apply)."""
        free = project.free
        if STRENGTH not in free and MODULUS not in free:
            return None, "neither the bond strength nor the contact modulus is free"
        if project.uses_liggghts:
            return None, "a test runs on LIGGGHTS (granular model, no bonds)"
        if SHEAR in free and STRENGTH not in free:
            return None, "the shear bond strength is free but the tensile one is not"
        for name in free:
            if name in (STRENGTH, MODULUS, SHEAR) or name in SPECIMEN_FACTORS:
                continue
            unit = parameter_unit(name)
            if unit not in ("-", "deg"):
                return None, f"free parameter {name} has units of {unit}"
        for name in project.fixed:
            if name not in SCALED_FIXED and MATERIAL.get(name) and MATERIAL[name].unit not in ("-", "deg"):
                return None, f"fixed parameter {name} ({MATERIAL[name].unit}) would not scale"
        for name, (other, _) in project.tied.items():
            if name != SHEAR or other != STRENGTH:
                return None, f"tied parameter {name} -> {other}"
        shape = tuple(RATIO if n == SHEAR else n for n in free if n not in (STRENGTH, MODULUS))
        return cls(project, STRENGTH in free, MODULUS in free, shape), ""

    # -- the factors ----------------------------------------------------------------------
    @property
    def scale_names(self) -> tuple:
        return tuple(n for n, f in ((STRENGTH, self.strength_free), (MODULUS, self.modulus_free)) if f)

    def scale_bounds(self, name: str) -> tuple[float, float]:
        return tuple(map(float, self.project.free[name]))

    def reference_scales(self) -> tuple[float, float]:
        """Geometric centres of the scale ranges (fixed values for a scale that is not free)."""
        return self.strength_of({}), self.modulus_of({})

    def strength_of(self, free_values: dict) -> float:
        if STRENGTH in free_values:
            return float(free_values[STRENGTH])
        if self.strength_free:
            lo, hi = self.scale_bounds(STRENGTH)
            return math.sqrt(lo * hi)
        return float(self.project.material({}).get(STRENGTH, MATERIAL[STRENGTH].default))

    def modulus_of(self, free_values: dict) -> float:
        if MODULUS in free_values:
            return float(free_values[MODULUS])
        if self.modulus_free:
            lo, hi = self.scale_bounds(MODULUS)
            return math.sqrt(lo * hi)
        return float(self.project.material({}).get(MODULUS, MATERIAL[MODULUS].default))

    def shape_problem(self) -> Problem | None:
        """The design space: shape factors over the project's ranges (the ratio over the
        shear range divided by the tensile range's centre)."""
        if not self.shape_names:
            return None
        out = []
        for n in self.shape_names:
            if n == RATIO:
                lo, hi = self.project.free[SHEAR]
                c = self.strength_of({})
                out.append(Factor(RATIO, max(0.1, lo / c), min(10.0, hi / c), "-"))
            else:
                out.append(self.project.problem[n])
        return Problem(tuple(out))

    def shape_of(self, free_values: dict) -> dict:
        out = {}
        for n in self.shape_names:
            if n == RATIO:
                out[n] = float(free_values[SHEAR]) / float(free_values[STRENGTH])
            else:
                out[n] = float(free_values[n])
        return out

    def free_values(self, shape: dict, strength: float, modulus: float) -> dict:
        """Shape factors and scales -> the project's free values."""
        out = {}
        for n in self.project.free:
            if n == STRENGTH:
                out[n] = float(strength)
            elif n == MODULUS:
                out[n] = float(modulus)
            elif n == SHEAR:
                out[n] = float(shape[RATIO]) * float(strength)
            else:
                out[n] = float(shape[n])
        return out

    # -- responses ------------------------------------------------------------------------
    def normalised(self, m, value: float, strength: float, modulus: float) -> float:
        a, b = dimension(m.property)
        return value / (strength ** a * modulus ** b)

    def scaled(self, m, q: float, strength: float, modulus: float) -> float:
        a, b = dimension(m.property)
        return q * strength ** a * modulus ** b

    def best_scales(self, measurements, q: dict, slope: dict, s_ref: float, weights: dict) -> tuple[float, float]:
        """Scales that fit the measurements in closed form, given normalised predictions ``q``
        (key -> value at the reference confinement cp / s_ref) and the triaxial slopes
        ``slope`` (test -> d sigma1 / d sigma3).

        Moduli: geometric mean of measured / predicted.  Stresses: y = s q(cp / s) ~
        s (q_ref - b cp / s_ref) + b cp, linear in s, so the relative least-squares s is a
        ratio of sums."""
        s, e = self.strength_of({}), self.modulus_of({})
        if self.modulus_free:
            logs = [(weights.get(m.key, 1.0), math.log(m.value / q[m.key])) for m in measurements
                    if dimension(m.property) == (0, 1) and q.get(m.key, 0) > 0 and m.value > 0]
            if logs:
                e = math.exp(sum(w * v for w, v in logs) / sum(w for w, _ in logs))
                e = float(np.clip(e, *self.scale_bounds(MODULUS)))
        if self.strength_free:
            num = den = 0.0
            for m in measurements:
                if dimension(m.property) != (1, 0) or not math.isfinite(q.get(m.key, float("nan"))):
                    continue
                b = slope.get(m.test, 0.0) if m.test in CONFINED and m.confining_pressure > 0 else 0.0
                A, B = q[m.key] - b * m.confining_pressure / s_ref, b * m.confining_pressure
                w = weights.get(m.key, 1.0) / m.value ** 2
                num += w * A * (m.value - B)
                den += w * A * A
            if den > 0 and num > 0:
                s = float(np.clip(num / den, *self.scale_bounds(STRENGTH)))
        return s, e

    def predict(self, m, q: float, slope: dict, strength: float, modulus: float, s_ref: float) -> float:
        """A measured quantity from its normalised value at the reference confinement."""
        a, b = dimension(m.property)
        if (a, b) == (1, 0) and m.test in CONFINED and m.confining_pressure > 0 and not m.is_envelope:
            q = q + slope.get(m.test, 0.0) * (m.confining_pressure / strength - m.confining_pressure / s_ref)
        return self.scaled(m, q, strength, modulus)

    def to_json(self) -> dict:
        return {"strength_scale": STRENGTH if self.strength_free else None,
                "modulus_scale": MODULUS if self.modulus_free else None,
                "shape_factors": list(self.shape_names)}


def point_slopes(runs: dict) -> dict:
    """test -> d sigma1 / d sigma3 of one parameter point, from its confined peaks (with the
    unconfined peak when only one confined run exists)."""
    out = {}
    for test in CONFINED:
        prop = "peak_shear_stress" if test == "direct_shear" else "peak_stress"
        pts = [(c[1], r.properties[prop]) for c, r in runs.items()
               if c[0] == test and c[2] is None and r.ok and prop in r.properties]
        if len(pts) == 1 and test == "triaxial_compression":
            pts += [(0.0, r.properties["peak_stress"]) for c, r in runs.items()
                    if c[0] == "ucs" and c[2] is None and r.ok and "peak_stress" in r.properties]
        if len({p for p, _ in pts}) >= 2:
            x, y = np.array(pts).T
            out[test] = float(np.polyfit(x, y, 1)[0])
    return out
