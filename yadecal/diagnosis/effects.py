"""Catalogue of physical effects a bonded-sphere model may be missing.

Each effect is a switch on the scene (through the project: a model, fixed switches) plus
its own free parameter(s) with ranges, a short physical explanation, the symptoms it cures
in the field's words (``SYMPTOMS``: what ``compare`` finds before any run) and its known
signature: which measured quantities it moves and in which direction.  An effect with
several parameters (rolling stiffness *and* strength, a joint's friction *and* cohesion) is
screened, confirmed and penalised as one candidate with all of them.  ``off`` gives each
parameter's value at which the effect is absent: the screen walks from there to the top of
the range.  Names are stable: other tools and scripts refer to them.

    >>> project = apply_effects(project, ["rolling_resistance"])        # doctest: +SKIP
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

from yadecal.lab.parameters import ParameterError

# Symptoms in the field's words.  compare.symptoms_of() finds them in a comparison; each
# effect lists the ones it cures.
SYMPTOMS = {
    "low_ucs_over_t": "UCS/T too low (the model is too strong in tension for its compressive strength)",
    "high_ucs_over_t": "UCS/T too high",
    "low_friction_angle": "friction angle too low (failure envelope too flat)",
    "flat_envelope": "triaxial peak too low, more so with σ3 (flat failure envelope)",
    "too_stiff_for_porosity": "too stiff (Young's modulus too high) for the strength",
    "too_soft": "Young's modulus too low",
    "low_poisson": "Poisson's ratio too low",
    "high_poisson": "Poisson's ratio too high",
    "too_weak": "too weak in compression",
    "too_strong": "too strong in compression and tension",
    "anisotropy": "strength depends on the loading direction (joint dip)",
    "brittle": "too brittle (strain at peak too small)",
}


ON = 0.05               # an effect is on when a parameter is this fraction of its range away from 'off'


@dataclass(frozen=True)
class Effect:
    name: str
    explanation: str
    free: dict                      # name -> (low, high) added to the calibration
    off: dict = field(default_factory=dict)    # name -> value at which the effect is absent
    fixed: dict = field(default_factory=dict)
    model: str | None = None        # the contact model the effect needs (None: any)
    signature: dict = field(default_factory=dict)   # derived quantity -> +1 raises, -1 lowers
    cures: tuple = ()               # keys of SYMPTOMS, in the field's words
    needs_joint_dip: bool = False
    source: str = ""                # the paper that proposed it as a remedy
    on_fraction: float = ON         # "on" beyond this fraction of its range from 'off' (diagnose._on)
    # its parameter builds another packing (a clump packing changes with the clump aspect), so a
    # finite difference in it is rough: the check samples its levels (LinearScreen.sampled_start)
    sampled: bool = False

    def __post_init__(self):
        if self.sampled and len(self.free) != 1:
            raise ValueError(f"effect {self.name}: a sampled effect has one parameter, not {len(self.free)}")

    @property
    def n_parameters(self) -> int:
        return len(self.free)

    @property
    def parameters(self) -> list:
        return list(self.free)

    def value_at(self, t: float) -> dict:
        """The effect's parameters a fraction ``t`` of the way from 'off' to the top of
        each range (t = 0: off, or the bottom of the range when it has no off value)."""
        out = {}
        for k, (lo, hi) in self.free.items():
            start = self.off.get(k, lo)
            out[k] = start + t * (hi - start)
        return out

    def symptoms(self) -> list[str]:
        return [SYMPTOMS[s] for s in self.cures]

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
    Effect("interaction_range",
           "Bonds between near neighbours across small gaps, not only at contacts: every pair closer "
           "than bond_detection_factor x (R1 + R2) is cemented at bonding. More bonds per sphere (a "
           "higher bond coordination number) for the same porosity: the model gets stronger in "
           "compression much faster than in tension, and more frictional. The standard YADE route "
           "to realistic UCS/T with JCFpm and CohFrictMat.",
           free={"bond_detection_factor": (1.0, 1.6)}, off={"bond_detection_factor": 1.0},
           signature={"ucs_over_tensile": +1, "friction_angle": +1, "youngs_modulus": +1,
                      "poissons_ratio": -1},
           cures=("low_ucs_over_t", "low_friction_angle", "flat_envelope", "high_poisson", "too_weak"),
           source="Scholtès & Donzé (2013), J. Mech. Phys. Solids 61: UCS/T rises with the bond "
                  "coordination number",
           # a factor just above 1 already bonds the near-contacts: 1.007 added 8-10 % bonds per
           # sphere (session 3); on the granite 1.01 took a check from 38.4 % to 29.0 % (session 9)
           on_fraction=0.005),
    Effect("rolling_resistance",
           "Moments at contacts (CohFrictMat moment law: rolling stiffness alphaKr, rolling strength "
           "etaRoll). Real grains are angular and interlock; spheres roll too easily, so the packing "
           "is too weak in shear and too insensitive to confinement. Both the rolling stiffness and "
           "the rolling strength are free.",
           free={"rolling_stiffness": (0.2, 2.0), "rolling_strength": (0.02, 0.5)},
           off={"rolling_stiffness": 0.2, "rolling_strength": 0.02}, model="cohfrict",
           signature={"friction_angle": +1, "ucs_over_tensile": +1, "peak_stress": +1},
           cures=("low_friction_angle", "flat_envelope", "low_ucs_over_t", "too_weak")),
    Effect("unbonded_contacts",
           "A fraction of contacts left without cement (the crack density of 003): the rock's "
           "microcracks. Tension needs intact bonds across a plane, compression can be carried by "
           "friction, so UCS/T rises; fewer bonds also soften the rock and let it dilate.",
           free={"unbonded_fraction": (0.0, 0.4)}, off={"unbonded_fraction": 0.0},
           signature={"ucs_over_tensile": +1, "youngs_modulus": -1, "poissons_ratio": +1, "tensile_strength": -1},
           cures=("low_ucs_over_t", "too_stiff_for_porosity", "low_poisson", "too_strong")),
    Effect("joint_set",
           "One persistent joint plane (JCFpm smooth contacts) with its own friction and cohesion: "
           "strength then depends on the angle between the joint and the load (U-shaped, weakest "
           "near 60 deg).",
           free={"joint_friction_angle": (10.0, 40.0), "joint_cohesion": (0.0, 5e6)},
           off={"joint_friction_angle": 10.0, "joint_cohesion": 0.0}, model="jcfpm", needs_joint_dip=True,
           fixed={"joint_normal_stiffness": 2.5e10, "joint_shear_stiffness": 2.5e10},
           signature={"anisotropy": +1}, cures=("anisotropy",)),
    Effect("strength_heterogeneity",
           "Bond strengths drawn from a normal distribution with a coefficient of variation instead "
           "of one value: weak bonds break early, cracks nucleate diffusely, the curve turns "
           "non-linear before the peak and the strength falls.",
           free={"strength_cv": (0.0, 0.6)}, off={"strength_cv": 0.0},
           signature={"peak_stress": -1, "tensile_strength": -1, "strain_at_peak": +1},
           cures=("too_strong", "brittle", "too_stiff_for_porosity")),
    Effect("grain_shape",
           "Grains as rigid clumps of two overlapping spheres (YADE clumps), packed as clumps and "
           "bonded between grains; clump_aspect is the grain's length over its width (1: spheres). "
           "Elongated grains interlock and cannot roll: the packing gets more frictional and "
           "stronger in compression than in tension, as angular grains are.",
           free={"clump_aspect": (1.0, 1.9)}, off={"clump_aspect": 1.0}, model="cohfrict",
           signature={"ucs_over_tensile": +1, "friction_angle": +1, "peak_stress": +1},
           cures=("low_ucs_over_t", "low_friction_angle", "flat_envelope"),
           source="Cho, Martin & Sego (2007), Int. J. Rock Mech. Min. Sci. 44: clumped particles "
                  "raise UCS/T and the friction angle of bonded-particle models",
           sampled=True),
    Effect("porosity",
           "Packing density as a calibration variable (compaction friction of the packing stage: "
           "lower friction, denser packing, more contacts per sphere). Denser packings are stiffer, "
           "stronger and more frictional.",
           free={"compaction_friction_deg": (0.0, 20.0)}, off={"compaction_friction_deg": 0.0},
           signature={"youngs_modulus": -1, "friction_angle": -1, "peak_stress": -1},
           cures=("too_stiff_for_porosity", "too_strong", "low_poisson")),
]}


def get(name: str) -> Effect:
    if name not in EFFECTS:
        raise ParameterError(f"unknown effect {name!r}; known: {', '.join(EFFECTS)}")
    return EFFECTS[name]


def effects_of(point: dict) -> list[str]:
    """The catalogue's effects whose parameters ``point`` sets (those it switches on)."""
    return [name for name, e in EFFECTS.items() if set(e.free) & set(point)]


def parse_point(text: str, what: str = "the point") -> dict:
    """'name=value,...' -> {name: float}; one sentence naming ``what`` when it is not that."""
    try:
        return {k.strip(): float(v) for k, v in (item.split("=") for item in text.split(",") if item.strip())}
    except ValueError as err:
        raise ValueError(f"{what}: '{text}' is not name=value,... ({err})") from None


def apply_effects(project, names):
    for n in names:
        project = get(n).apply(project)
    return project


def candidates_for(symptoms) -> list[tuple[str, list[str]]]:
    """Effects that cure any of ``symptoms`` (keys of SYMPTOMS), most symptoms cured first:
    [(effect, [symptoms it cures]), ...].  What compare's findings point at before any run."""
    out = []
    for e in EFFECTS.values():
        hit = [s for s in symptoms if s in e.cures]
        if hit:
            out.append((e.name, hit))
    return sorted(out, key=lambda t: -len(t[1]))
