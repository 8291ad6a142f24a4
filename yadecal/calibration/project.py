"""A calibration project: what is free, what is fixed, on which specimen, how hard to try.

Read from YAML (every field optional)::

    model: cohfrict                   # or jcfpm
    free:                             # micro-parameters to calibrate, [low, high] in SI units
      bond_tensile_strength: [50e6, 300e6]
      contact_modulus: [20e9, 200e9]
      stiffness_ratio: [1, 6]
    fixed: {friction_angle: 30}       # anything else keeps its documented default
    tied:                             # parameters that follow another one
      bond_shear_strength: {to: bond_tensile_strength, factor: 1.0}
    specimen: {shape: prism, n_particles: 500, width: 0.05, height: 0.1, seed: 1}
    design: {kind: box_behnken, centre_points: 3}
    tolerance: 0.05                   # relative error allowed on every measured quantity
    budget: 200                       # new DEM runs at most
    validation_seeds: 3
    max_iterations: 4
    shrink: 0.5                       # range fraction kept around the optimum when refining
    importance: {ucs_p0_peak_stress: 5}
    engine: {workers: 2, timeout: 1800, scheduler: null, cluster: null}
    with: [rolling_resistance]        # effects switched on (yadecal.diagnosis.effects)
    engines: {triaxial_compression: liggghts}   # the engine of a measured test (default yade)
    liggghts: {rolling_model: epsd2, max_strain: 0.08}   # LIGGGHTS-only settings (docs/liggghts.md)

A test run on LIGGGHTS (granular, non-bonded: triaxial_compression, uniaxial_strain) takes
from the free/fixed/tied values only the names the granular model knows (friction_angle,
rolling_strength, contact_modulus, density, ...); the rest keep the granular defaults.

Without a file, ``default_project`` builds one from the measurements (see there).
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import yaml

from yadecal.lab import granular
from yadecal.calibration.measurements import TESTS as MEASURED_TESTS
from yadecal.lab.parameters import MATERIAL, MODELS, NUMERICS, ParameterError, validate_material
from yadecal.stats.problem import Factor, Problem
from yadecal.lab.specimen import Specimen

DESIGNS = ("box_behnken", "central_composite", "full_factorial", "latin_hypercube")
# Free factors that describe the packing rather than the contacts (the `porosity` effect).
SPECIMEN_FACTORS = {"compaction_friction_deg": ("deg", 0.0, 60.0), "size_ratio": ("-", 1.0, 10.0)}
ENGINES = ("yade", "liggghts")
LIGGGHTS_TESTS = ("triaxial_compression", "uniaxial_strain")     # measured tests LIGGGHTS can run


@dataclass(frozen=True)
class Project:
    model: str = "cohfrict"
    free: dict = field(default_factory=dict)        # name -> (low, high), SI
    fixed: dict = field(default_factory=dict)       # name -> value, SI
    tied: dict = field(default_factory=dict)        # name -> (other, factor)
    specimen: Specimen = field(default_factory=lambda: Specimen(n_particles=500))
    design: str = "box_behnken"
    centre_points: int = 3
    tolerance: float = 0.05
    budget: int = 200
    validation_seeds: int = 3
    max_iterations: int = 4
    shrink: float = 0.5
    importance: dict = field(default_factory=dict)
    workers: int = 2
    timeout: float = 1800.0
    scheduler: str | None = None
    cluster: str | None = None
    effects: tuple = ()
    engines: dict = field(default_factory=dict)     # measured test -> "yade" | "liggghts"
    liggghts: dict = field(default_factory=dict)    # LIGGGHTS-only material settings and conditions
    ranges_from: str = "project file"

    def __post_init__(self):
        if self.model not in MODELS:
            raise ParameterError(f"project: model {self.model!r} unknown; choose one of {MODELS}")
        if not self.free:
            raise ParameterError("project: no free micro-parameter to calibrate")
        for name, (lo, hi) in self.free.items():
            if name in SPECIMEN_FACTORS:
                _, low, high = SPECIMEN_FACTORS[name]
                if not low <= lo < hi <= high:
                    raise ParameterError(f"project: free: {name} range [{lo}, {hi}] outside [{low}, {high}]")
                continue
            if name not in MATERIAL and name not in NUMERICS:
                raise ParameterError(f"project: free: unknown micro-parameter {name!r}")
            (MATERIAL.get(name) or NUMERICS[name]).check(lo), (MATERIAL.get(name) or NUMERICS[name]).check(hi)
            if not hi > lo:
                raise ParameterError(f"project: free: {name}: high {hi} must exceed low {lo}")
        for name, (other, factor) in self.tied.items():
            if name not in MATERIAL or other not in MATERIAL:
                raise ParameterError(f"project: tied: unknown micro-parameter in {name} -> {other}")
            if name in self.free:
                raise ParameterError(f"project: {name} is both free and tied")
        validate_material(self.model, {k: v for k, v in self.fixed.items() if k not in NUMERICS})
        if self.design not in DESIGNS:
            raise ParameterError(f"project: design {self.design!r} unknown; choose one of {DESIGNS}")
        for name, lo, hi in (("tolerance", 1e-4, 1.0), ("budget", 1, 1e6), ("validation_seeds", 1, 50),
                             ("max_iterations", 1, 50), ("shrink", 0.05, 1.0), ("workers", 1, 256)):
            v = getattr(self, name)
            if not lo <= v <= hi:
                raise ParameterError(f"project: {name} = {v} outside [{lo:g}, {hi:g}]")
        self._check_engines()

    def _check_engines(self):
        for test, engine in self.engines.items():
            if test not in MEASURED_TESTS:
                raise ParameterError(f"project: engines: unknown test {test!r}; known: {', '.join(MEASURED_TESTS)}")
            if engine not in ENGINES:
                raise ParameterError(f"project: engines: {test}: engine {engine!r} unknown; choose one of {ENGINES}")
            if engine == "liggghts" and test not in LIGGGHTS_TESTS:
                raise ParameterError(f"project: engines: {test}: LIGGGHTS has no bonds and runs only "
                                     f"{', '.join(LIGGGHTS_TESTS)}")
        if not self.uses_liggghts:
            if self.liggghts:
                raise ParameterError("project: liggghts: settings given but no test runs on LIGGGHTS "
                                     "(set engines: {triaxial_compression: liggghts})")
            return
        s = self.specimen
        if s.shape != "prism" or s.psd != "uniform" or s.opening or s.target_porosity is not None:
            raise ParameterError("project: specimen: LIGGGHTS tests need a plain prism with a uniform psd "
                                 f"(got shape {s.shape}, psd {s.psd}, opening {s.opening}, "
                                 f"target_porosity {s.target_porosity})")
        try:
            self.granular_specimen_for({}, s.seed)
            granular.validate_material(self._liggghts_material())
            granular.validate_conditions("triaxial_compression", self._liggghts_conditions())
        except ParameterError as exc:
            raise ParameterError(f"project: liggghts: {exc}") from None
        for name, (lo, hi) in self.free.items():
            if name in granular.MATERIAL_LG:
                try:
                    granular.MATERIAL_LG[name].check(lo), granular.MATERIAL_LG[name].check(hi)
                except ParameterError as exc:
                    raise ParameterError(f"project: free: {name} (LIGGGHTS range): {exc}") from None
            elif name == "size_ratio" and hi > 5.0:
                raise ParameterError(f"project: free: size_ratio up to {hi} but LIGGGHTS packings allow at most 5")

    # -- engines ---------------------------------------------------------------------------
    @property
    def uses_liggghts(self) -> bool:
        return "liggghts" in self.engines.values()

    def engine_of(self, test: str) -> str:
        return self.engines.get(test, "yade")

    def _liggghts_material(self) -> dict:
        return {k: v for k, v in self.liggghts.items() if k not in granular.CONDITIONS_LG}

    def _liggghts_conditions(self) -> dict:
        return {k: float(v) for k, v in self.liggghts.items() if k in granular.CONDITIONS_LG}

    def granular_material(self, free_values: dict) -> dict:
        """The LIGGGHTS material at one point: the names the granular model knows among the
        free, fixed and tied values, over the ``liggghts`` settings and the granular defaults."""
        values = self.material(free_values)
        given = set(self.free) | set(self.fixed) | set(self.tied)
        return granular.validate_material({**self._liggghts_material(),
                                           **{k: values[k] for k in given if k in granular.MATERIAL_LG}})

    def granular_conditions(self, test_conditions: dict) -> dict:
        return {**self._liggghts_conditions(), **test_conditions}

    def granular_specimen_for(self, free_values: dict, seed: int) -> "granular.GranularSpecimen":
        s = self.specimen_for(free_values, seed)
        return granular.GranularSpecimen(width=s.width, height=s.height, n_particles=s.n_particles,
                                         size_ratio=s.size_ratio, seed=s.seed,
                                         compaction_friction_deg=s.compaction_friction_deg)

    @property
    def problem(self) -> Problem:
        return Problem(tuple(Factor(n, float(lo), float(hi),
                                    SPECIMEN_FACTORS[n][0] if n in SPECIMEN_FACTORS else
                                    (MATERIAL.get(n) or NUMERICS[n]).unit)
                             for n, (lo, hi) in self.free.items()))

    def material(self, free_values: dict) -> dict:
        """The full, validated micro-parameter set for one point of the free space."""
        values = {**self.fixed, **{k: v for k, v in free_values.items() if k not in SPECIMEN_FACTORS}}
        for name, (other, factor) in self.tied.items():
            values[name] = factor * values.get(other, MATERIAL[other].default)
        return validate_material(self.model, {k: v for k, v in values.items() if k not in NUMERICS})

    def numerics_for(self, free_values: dict) -> dict:
        """Numerical settings set by the project (fixed or free, e.g. bond_detection_factor as the
        interaction_range effect); the rest keep their defaults."""
        return {k: float(v) for k, v in {**self.fixed, **free_values}.items() if k in NUMERICS}

    def specimen_for(self, free_values: dict, seed: int) -> Specimen:
        """The specimen at one point of the free space (packing factors applied) and seed."""
        packing = {k: float(v) for k, v in free_values.items() if k in SPECIMEN_FACTORS}
        return replace(self.specimen, seed=int(seed), **packing)

    def with_free(self, **ranges) -> "Project":
        return replace(self, free={**self.free, **ranges})

    def to_dict(self) -> dict:
        return {"model": self.model, "free": {k: list(v) for k, v in self.free.items()},
                "fixed": self.fixed, "tied": {k: {"to": o, "factor": f} for k, (o, f) in self.tied.items()},
                "specimen": self.specimen.as_dict(), "design": {"kind": self.design,
                                                              "centre_points": self.centre_points},
                "tolerance": self.tolerance, "budget": self.budget,
                "validation_seeds": self.validation_seeds, "max_iterations": self.max_iterations,
                "shrink": self.shrink, "importance": self.importance,
                "engine": {"workers": self.workers, "timeout": self.timeout,
                           "scheduler": self.scheduler, "cluster": self.cluster},
                "with": list(self.effects), "engines": dict(self.engines), "liggghts": dict(self.liggghts),
                "ranges_from": self.ranges_from}


KNOWN_KEYS = {"model", "free", "fixed", "tied", "specimen", "design", "tolerance", "budget",
              "validation_seeds", "max_iterations", "shrink", "importance", "engine", "with",
              "engines", "liggghts"}


def load_project(path: str | Path) -> Project:
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text()) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise ParameterError(f"{path}: cannot read the project file: {exc}") from None
    return project_from_mapping(data, str(path))


def project_from_mapping(data, source: str = "project") -> Project:
    """A Project from the YAML structure (also what ``Project.to_dict`` writes)."""
    if not isinstance(data, dict):
        raise ParameterError(f"{source}: the project must be a mapping")
    unknown = set(data) - KNOWN_KEYS - {"ranges_from"}
    if unknown:
        raise ParameterError(f"{source}: unknown field(s) {sorted(unknown)}; known: {sorted(KNOWN_KEYS)}")
    try:
        free = {k: (float(v[0]), float(v[1])) for k, v in (data.get("free") or {}).items()}
        tied = {k: (v["to"], float(v.get("factor", 1.0))) for k, v in (data.get("tied") or {}).items()}
        design = data.get("design") or {}
        engine = data.get("engine") or {}
        spec = Specimen(**(data.get("specimen") or {"n_particles": 500}))
        return Project(model=data.get("model", "cohfrict"), free=free,
                       fixed={k: float(v) for k, v in (data.get("fixed") or {}).items()}, tied=tied,
                       specimen=spec, design=design.get("kind", "box_behnken"),
                       centre_points=int(design.get("centre_points", 3)),
                       tolerance=float(data.get("tolerance", 0.05)), budget=int(data.get("budget", 200)),
                       validation_seeds=int(data.get("validation_seeds", 3)),
                       max_iterations=int(data.get("max_iterations", 4)),
                       shrink=float(data.get("shrink", 0.5)),
                       importance={k: float(v) for k, v in (data.get("importance") or {}).items()},
                       workers=int(engine.get("workers", 2)), timeout=float(engine.get("timeout", 1800)),
                       scheduler=engine.get("scheduler"), cluster=engine.get("cluster"),
                       effects=tuple(data.get("with") or ()),
                       engines=_mapping(data, "engines"),
                       liggghts={k: ("off" if v is False else v)     # YAML 1.1 reads a bare off as False
                                 for k, v in _mapping(data, "liggghts").items()},
                       ranges_from=str(data.get("ranges_from", source)))
    except ParameterError as exc:
        raise ParameterError(f"{source}: {exc}") from None
    except (TypeError, ValueError, KeyError, IndexError) as exc:
        raise ParameterError(f"{source}: malformed field: {type(exc).__name__}: {exc}") from None


def _mapping(data: dict, name: str) -> dict:
    value = data.get(name) or {}
    if not isinstance(value, dict):
        raise ParameterError(f"{name}: must be a mapping, got {value!r}")
    return dict(value)
