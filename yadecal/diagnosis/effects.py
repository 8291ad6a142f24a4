"""Catalogue of physical effects a bonded-sphere model may be missing.

Each effect is a switch on the scene (through the project: a model, fixed switches) plus
its own free parameter(s) with ranges, a short physical explanation and its known
signature: which measured quantities it moves and in which direction.  Names are stable:
other tools and scripts refer to them.

    >>> project = apply_effects(project, ["rolling_resistance"])        # doctest: +SKIP
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

from yadecal.lab.parameters import ParameterError


@dataclass(frozen=True)
class Effect:
    name: str
    explanation: str
    free: dict                      # name -> (low, high) added to the calibration
    fixed: dict = field(default_factory=dict)
    model: str | None = None        # the contact model the effect needs (None: any)
    signature: dict = field(default_factory=dict)   # derived quantity -> +1 raises, -1 lowers
    needs_joint_dip: bool = False

    @property
    def n_parameters(self) -> int:
        return len(self.free)

    def apply(self, project):
        if self.model and project.model != self.model:
            if self.name == "joint_set":
                project = replace(project, model=self.model)
            else:
                raise ParameterError(f"effect {self.name} needs the {self.model} model, "
                                     f"the project uses {project.model}")
        fixed = {**project.fixed, **self.fixed}
        free = {**project.free, **self.free}
        for k in self.free:
            fixed.pop(k, None)
        return replace(project, free=free, fixed=fixed,
                       effects=tuple(dict.fromkeys(project.effects + (self.name,))))


EFFECTS = {e.name: e for e in [
    Effect("rolling_resistance",
           "Moments at contacts (CohFrictMat moment law: rolling stiffness alphaKr, rolling strength "
           "etaRoll). Real grains are angular and interlock; spheres roll too easily, so the packing "
           "is too weak in shear and too insensitive to confinement.",
           free={"rolling_strength": (0.02, 0.5)}, fixed={"rolling_stiffness": 1.0}, model="cohfrict",
           signature={"friction_angle": +1, "ucs_over_tensile": +1, "peak_stress": +1}),
    Effect("unbonded_contacts",
           "A fraction of contacts left without cement (the crack density of 003): the rock's "
           "microcracks. Tension needs intact bonds across a plane, compression can be carried by "
           "friction, so UCS/T rises; fewer bonds also soften the rock and let it dilate.",
           free={"unbonded_fraction": (0.0, 0.4)},
           signature={"ucs_over_tensile": +1, "youngs_modulus": -1, "poissons_ratio": +1, "tensile_strength": -1}),
    Effect("joint_set",
           "One persistent joint plane (JCFpm smooth contacts) with its own friction: strength then "
           "depends on the angle between the joint and the load (U-shaped, weakest near 60 deg).",
           free={"joint_friction_angle": (10.0, 40.0)}, model="jcfpm", needs_joint_dip=True,
           fixed={"joint_normal_stiffness": 2.5e10, "joint_shear_stiffness": 2.5e10},
           signature={"anisotropy": +1}),
    Effect("strength_heterogeneity",
           "Bond strengths drawn from a normal distribution with a coefficient of variation instead "
           "of one value: weak bonds break early, cracks nucleate diffusely, the curve turns "
           "non-linear before the peak and the strength falls.",
           free={"strength_cv": (0.0, 0.6)},
           signature={"peak_stress": -1, "tensile_strength": -1, "strain_at_peak": +1}),
    Effect("porosity",
           "Packing density as a calibration variable (compaction friction of the packing stage: "
           "lower friction, denser packing, more contacts per sphere). Denser packings are stiffer, "
           "stronger and more frictional.",
           free={"compaction_friction_deg": (0.0, 20.0)},
           signature={"youngs_modulus": -1, "friction_angle": -1, "peak_stress": -1}),
]}


def get(name: str) -> Effect:
    if name not in EFFECTS:
        raise ParameterError(f"unknown effect {name!r}; known: {', '.join(EFFECTS)}")
    return EFFECTS[name]


def apply_effects(project, names):
    for n in names:
        project = get(n).apply(project)
    return project
