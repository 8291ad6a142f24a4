"""Micro-parameters and test conditions: names, SI units, meaning, valid ranges.

Every model, command and file uses these names.  Values are validated here, once, before
any engine starts: an unknown name or a value outside its range raises ``ParameterError``
naming the parameter.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping


class ParameterError(ValueError):
    """A micro-parameter or test condition that is unknown or out of range."""


@dataclass(frozen=True)
class Parameter:
    name: str
    unit: str
    default: float
    low: float
    high: float
    meaning: str
    models: tuple[str, ...] = ("cohfrict", "jcfpm")
    switch: bool = False                  # on (1) or off (0), nothing between

    def check(self, value) -> float:
        try:
            v = float(value)
        except (TypeError, ValueError):
            raise ParameterError(f"{self.name}: {value!r} is not a number") from None
        if not math.isfinite(v):
            raise ParameterError(f"{self.name}: {v} is not finite")
        if self.switch and v not in (0.0, 1.0):
            raise ParameterError(f"{self.name} = {v:g} is a switch: 1 (on) or 0 (off) ({self.meaning})")
        if not self.low <= v <= self.high:
            raise ParameterError(
                f"{self.name} = {v:g} {self.unit} is outside its valid range "
                f"[{self.low:g}, {self.high:g}] {self.unit} ({self.meaning})")
        return v


MODELS = ("cohfrict", "jcfpm")
_P = Parameter
MATERIAL = {p.name: p for p in [
    _P("contact_modulus", "Pa", 20e9, 1e6, 1e12,
       "contact Young's modulus E_c; normal stiffness kn = 2 E_c R1 R2 / (R1 + R2)"),
    _P("stiffness_ratio", "-", 2.0, 0.2, 20.0, "kn/ks, normal over shear contact stiffness"),
    _P("friction_angle", "deg", 30.0, 0.0, 89.0, "inter-particle friction angle of broken and unbonded contacts"),
    _P("bond_tensile_strength", "Pa", 20e6, 0.0, 1e10,
       "normal (tensile) strength of a cemented bond, force limit = strength x pi min(R1, R2)^2"),
    _P("bond_shear_strength", "Pa", 20e6, 0.0, 1e10,
       "shear strength (cohesion) of a cemented bond, force limit = strength x pi min(R1, R2)^2"),
    _P("density", "kg/m3", 2650.0, 100.0, 20000.0, "particle density"),
    _P("rolling_stiffness", "-", 0.0, 0.0, 100.0,
       "rolling stiffness factor alphaKr: kr = alphaKr ks R1 R2 (0 = no moments)", ("cohfrict",)),
    _P("rolling_strength", "-", 0.1, 0.0, 10.0,
       "rolling strength etaRoll: max rolling moment = etaRoll R |Fn|", ("cohfrict",)),
    _P("twisting_stiffness", "-", 0.0, 0.0, 100.0, "twisting stiffness factor alphaKtw", ("cohfrict",)),
    _P("twisting_strength", "-", 0.1, 0.0, 10.0, "twisting strength etaTwist", ("cohfrict",)),
    _P("cohesion_disables_friction", "-", 0.0, 0.0, 1.0,
       "1: a bonded contact's shear strength is its bond's alone (YADE CohFrictPhys.cohesionDisablesFriction), "
       "friction acts once the bond has broken; 0: bond strength plus normal force x tan(friction)", ("cohfrict",),
       switch=True),
    _P("unbonded_fraction", "-", 0.0, 0.0, 1.0,
       "fraction of initial contacts left without cement (crack density), chosen at random with the seed"),
    _P("strength_cv", "-", 0.0, 0.0, 1.0,
       "coefficient of variation of bond strengths (normal distribution, truncated at 0.05 x mean)"),
    _P("residual_friction_angle", "deg", 30.0, 0.0, 89.0,
       "friction angle of a broken JCFpm bond", ("jcfpm",)),
    _P("joint_normal_stiffness", "Pa/m", 2.5e10, 0.0, 1e15,
       "joint normal stiffness per unit area (kn = value x cross-section)", ("jcfpm",)),
    _P("joint_shear_stiffness", "Pa/m", 2.5e10, 0.0, 1e15, "joint shear stiffness per unit area", ("jcfpm",)),
    _P("joint_friction_angle", "deg", 26.6, 0.0, 89.0, "joint friction angle", ("jcfpm",)),
    _P("joint_dilation_angle", "deg", 0.0, 0.0, 45.0, "joint dilation angle", ("jcfpm",)),
    _P("joint_cohesion", "Pa", 0.0, 0.0, 1e9, "joint cohesion", ("jcfpm",)),
    _P("joint_tensile_strength", "Pa", 0.0, 0.0, 1e9, "joint tensile strength", ("jcfpm",)),
]}

CONDITIONS = {p.name: p for p in [
    _P("confining_pressure", "Pa", 0.0, 0.0, 1e9,
       "lateral stress sigma3 (triaxial), axial stress (extension), normal stress (direct shear)"),
    # 0.8 /s: the fastest rate at which halving it moves UCS, tension and triaxial peaks by about
    # the same seed's time-step noise (workflows/timestep_choice.py, README "Quasi-static loading").
    _P("strain_rate", "1/s", 0.8, 1e-4, 10.0, "axial strain rate of the loading platens"),
    _P("stop_fraction", "-", 0.8, 0.0, 0.99, "stop once the stress has fallen below this fraction of its peak"),
    _P("max_strain", "-", 0.03, 1e-5, 0.5, "stop at this axial strain at the latest"),
    _P("jaw_radius_ratio", "-", 0.0, 0.0, 10.0, "Brazilian loading jaws: 0 flat platens, else curved jaws of this x the disc radius (ISRM: 1.5)"),
    _P("joint_dip", "deg", 0.0, 0.0, 90.0,
       "angle between the joint plane and the specimen end faces (0 = perpendicular to the load)"),
    _P("joint_dip_direction", "deg", 0.0, 0.0, 360.0, "dip direction of the joint plane"),
    _P("shear_velocity", "m/s", 0.005, 1e-6, 10.0, "shear velocity of the upper box (direct shear)"),
    _P("max_shear_displacement", "m", 0.005, 1e-6, 1.0, "shear displacement at which direct shear stops"),
]}

NUMERICS = {p.name: p for p in [
    # 0.5: 0.7 was as good at the default micro-parameters, but not at a corner of the calibration
    # ranges (kn/ks = 1, rolling stiffness 2: UCS -4 %, nu +23 %, triaxial -7 % against 0.3), whose
    # stiffer shear and rolling springs need a smaller step than PWaveTimeStep() (normal stiffness
    # only) gives; 0.5 moved nothing there beyond 1 % (workflows/timestep_choice.py --material).
    _P("timestep_safety", "-", 0.5, 0.01, 1.0, "time step as a fraction of PWaveTimeStep()"),
    _P("damping", "-", 0.4, 0.0, 0.9, "non-viscous (Cundall) local damping of NewtonIntegrator"),
    _P("record_every", "steps", 100, 1, 100000, "steps between two recorded curve points"),
    _P("bond_detection_factor", "-", 1.0, 1.0, 2.0,
       "bond every pair closer than this factor x (R1 + R2) at bonding (1: the packing's contacts only, as "
       "parallel bonds in PFC; larger bonds near neighbours across gaps: stiffer, stronger, lower nu)"),
    _P("clamp_thickness_radii", "-", 3.0, 1.0, 10.0, "thickness of glued end layers, in mean radii"),
    # 0.05 m/s: every bond kept and sigma3 held at 10 MPa, a tenth of the confining steps of 0.005.
    _P("confining_wall_velocity", "m/s", 0.05, 1e-6, 10.0, "wall speed limit while confining"),
    _P("loading_wall_velocity", "m/s", 1.0, 1e-6, 100.0, "lateral servo speed limit while loading"),
]}

TESTS = ("ucs", "triaxial_compression", "triaxial_extension", "direct_tension", "brazilian",
         "uniaxial_strain", "direct_shear")


# Parameters that act only when another one switches their mechanism on, per engine:
# parameter -> (switch, is the switch on?, what switches it on).  A value given for a
# parameter whose switch is off would change nothing in the run, so it is refused.
NEEDS = {
    "yade": {
        "rolling_strength": ("rolling_stiffness", lambda v: v > 0, "rolling_stiffness > 0 switches the moment law on"),
        "twisting_stiffness": ("rolling_stiffness", lambda v: v > 0, "rolling_stiffness > 0 switches the moment law on"),
        "twisting_strength": ("rolling_stiffness", lambda v: v > 0, "rolling_stiffness > 0 switches the moment law on"),
    },
    "liggghts": {
        "rolling_strength": ("rolling_model", lambda v: v != "off", "a rolling_model other than off is set"),
        "cohesion_energy_density": ("cohesion_model", lambda v: v != "off", "a cohesion_model other than off is set"),
    },
}


def without_effect(engine: str, given, values: Mapping) -> dict[str, str]:
    """The names in ``given`` that change nothing on ``engine`` with the full parameter set
    ``values`` (defaults included) -> the reason, one sentence each."""
    out = {}
    for name in given:
        if name in NEEDS[engine]:
            switch, is_on, what = NEEDS[engine][name]
            if switch in values and not is_on(values[switch]):
                out[name] = f"{name} has no effect on {engine} unless {what} ({switch} = {values[switch]!r} here)"
    return out


def material_defaults(model: str) -> dict:
    return {n: p.default for n, p in MATERIAL.items() if model in p.models}


def validate_material(model: str, values: Mapping[str, float]) -> dict:
    """Defaults overlaid with ``values``; every name known and every value in range."""
    if model not in MODELS:
        raise ParameterError(f"unknown contact model {model!r}; choose one of {', '.join(MODELS)}")
    out = material_defaults(model)
    for name, v in values.items():
        if name not in MATERIAL:
            raise ParameterError(f"unknown micro-parameter {name!r}; known: {', '.join(MATERIAL)}")
        if model not in MATERIAL[name].models:
            raise ParameterError(f"micro-parameter {name!r} does not exist in the {model} model")
        out[name] = MATERIAL[name].check(v)
    return out


def validate_conditions(test: str, values: Mapping[str, float]) -> dict:
    if test not in TESTS:
        raise ParameterError(f"unknown test {test!r}; choose one of {', '.join(TESTS)}")
    out = {}
    for name, v in values.items():
        if name not in CONDITIONS:
            raise ParameterError(f"unknown test condition {name!r}; known: {', '.join(CONDITIONS)}")
        out[name] = CONDITIONS[name].check(v)
    jaw = out.get("jaw_radius_ratio", 0.0)
    if 0.0 < jaw <= 1.0:
        raise ParameterError(f"jaw_radius_ratio = {jaw:g}: a curved jaw must be wider than the disc "
                             "(a ratio above 1; ISRM: 1.5), or 0 for flat platens")
    return out


def validate_numerics(values: Mapping[str, float]) -> dict:
    out = {n: p.default for n, p in NUMERICS.items()}
    for name, v in values.items():
        if name not in NUMERICS:
            raise ParameterError(f"unknown numerical setting {name!r}; known: {', '.join(NUMERICS)}")
        out[name] = NUMERICS[name].check(v)
    return out


def describe(model: str | None = None) -> str:
    """A plain-text table of every parameter (for ``yadecal params``)."""
    lines = []
    for title, table in (("micro-parameters", MATERIAL), ("test conditions", CONDITIONS),
                         ("numerics", NUMERICS)):
        lines.append(f"{title}:")
        for p in table.values():
            if model and model not in p.models:
                continue
            lines.append(f"  {p.name:26s} [{p.unit}] default {p.default:g}, range "
                         f"[{p.low:g}, {p.high:g}]  {p.meaning}")
    return "\n".join(lines)


def validate_table(values: Mapping[str, float], table: Mapping[str, Parameter], what: str,
                   defaults: bool = True) -> dict:
    """The defaults of ``table`` (if ``defaults``) overlaid with ``values``: every name one of
    the table's (``what`` names the kind in the error, e.g. "LIGGGHTS numerical setting") and
    every value in its range.  The laboratories' tables of other engines use this rule."""
    out = {n: p.default for n, p in table.items()} if defaults else {}
    for name, v in values.items():
        if name not in table:
            raise ParameterError(f"unknown {what} {name!r}; known: {', '.join(table)}")
        out[name] = table[name].check(v)
    return out
