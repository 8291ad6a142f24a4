"""A calibration project: what is free, what is fixed, on which specimen, how hard to try.

Read from YAML, strictly: every field is optional, but an unknown or a duplicate key at any
level, a wrongly shaped value (a list for a mapping, a range of three values) or a value out
of range is refused with file:line and the field, before any DEM run.  The defaults and valid
ranges of the numeric settings live in :mod:`yadecal.calibration.settings`::

    model: cohfrict                   # or jcfpm
    free:                             # micro-parameters to calibrate, [low, high] in SI units
      bond_tensile_strength: [50e6, 300e6]
      contact_modulus: [20e9, 200e9]
      stiffness_ratio: [1, 6]
    fixed: {friction_angle: 30}       # anything else keeps its documented default
    tied:                             # parameters that follow another one
      bond_shear_strength: {to: bond_tensile_strength, factor: 1.0}
    specimen: {shape: cylinder, n_particles: 500, width: 0.05, height: 0.1, seed: 1}
    design: {kind: box_behnken, centre_points: 3}
    tolerance: 0.05                   # relative error allowed on every measured quantity
    budget: 200                       # new DEM runs at most
    validation_seeds: 3
    unseen_packings: 2                # the answer run once more on packings no step ran on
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

from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

from yadecal.lab import granular
from yadecal.calibration.measurements import TESTS as MEASURED_TESTS
from yadecal.calibration.settings import LIGGGHTS_SHAPE, SETTINGS, check_setting, default_specimen
from yadecal.lab.parameters import MATERIAL, MODELS, NUMERICS, ParameterError, validate_material, without_effect
from yadecal.stats.problem import Factor, Problem
from yadecal.lab.specimen import Specimen

DESIGNS = ("box_behnken", "central_composite", "full_factorial", "latin_hypercube")
# Free factors that describe the packing rather than the contacts (the `porosity` effect).
SPECIMEN_FACTORS = {"compaction_friction_deg": ("deg", 0.0, 60.0), "size_ratio": ("-", 1.0, 10.0),
                    "clump_aspect": ("-", 1.0, 1.95)}      # grain_shape: clumps of 2 spheres
ENGINES = ("yade", "liggghts")
LIGGGHTS_TESTS = ("triaxial_compression", "uniaxial_strain")     # measured tests LIGGGHTS can run


def parameter_unit(name: str) -> str:
    """The SI unit of a project parameter: a micro-parameter, a numerical setting
    (bond_detection_factor) or a specimen factor (clump_aspect)."""
    if name in SPECIMEN_FACTORS:
        return SPECIMEN_FACTORS[name][0]
    return (MATERIAL.get(name) or NUMERICS[name]).unit


class ProjectError(ParameterError):
    """A bad project field; ``field`` is its path in the project file, e.g. ("design", "kind")."""

    def __init__(self, field: tuple, message: str):
        self.field, self.reason = tuple(field), message
        super().__init__(f"project: {_dotted(field)}: {message}" if field else f"project: {message}")


def _default(name: str):
    return field(default=SETTINGS[name].default)


@dataclass(frozen=True)
class Project:
    model: str = "cohfrict"
    free: dict = field(default_factory=dict)        # name -> (low, high), SI
    fixed: dict = field(default_factory=dict)       # name -> value, SI
    tied: dict = field(default_factory=dict)        # name -> (other, factor)
    specimen: Specimen = field(default_factory=default_specimen)
    design: str = "box_behnken"
    centre_points: int = _default("centre_points")
    tolerance: float = _default("tolerance")
    budget: int = _default("budget")
    validation_seeds: int = _default("validation_seeds")
    unseen_packings: int = _default("unseen_packings")
    max_iterations: int = _default("max_iterations")
    shrink: float = _default("shrink")
    importance: dict = field(default_factory=dict)  # response key -> importance 1-5 (default 5)
    workers: int = _default("workers")
    timeout: float = _default("timeout")
    scheduler: str | None = None
    cluster: str | None = None
    effects: tuple = ()
    engines: dict = field(default_factory=dict)     # measured test -> "yade" | "liggghts"
    liggghts: dict = field(default_factory=dict)    # LIGGGHTS-only material settings and conditions
    ranges_from: str = "project file"

    def __post_init__(self):
        if self.model not in MODELS:
            raise ProjectError(("model",), f"{self.model!r} unknown; choose one of {', '.join(MODELS)}")
        if not self.free:
            raise ProjectError(("free",), "no free micro-parameter to calibrate")
        for name, (lo, hi) in self.free.items():
            where = ("free", name)
            if name in SPECIMEN_FACTORS:
                _, low, high = SPECIMEN_FACTORS[name]
                if not low <= lo < hi <= high:
                    raise ProjectError(where, f"range [{lo}, {hi}] outside [{low}, {high}]")
                continue
            param = MATERIAL.get(name) or NUMERICS.get(name)
            if param is None:
                raise ProjectError(where, f"unknown micro-parameter {name!r} (see `yadecal params`)")
            try:
                param.check(lo), param.check(hi)
            except ParameterError as exc:
                raise ProjectError(where, str(exc)) from None
            if not hi > lo:
                raise ProjectError(where, f"high {hi} must exceed low {lo}")
        for name, (other, factor) in self.tied.items():
            if name not in MATERIAL or other not in MATERIAL:
                raise ProjectError(("tied", name), f"unknown micro-parameter in {name} -> {other}")
            if name in self.free:
                raise ProjectError(("tied", name), f"{name} is both free and tied")
        try:
            validate_material(self.model, {k: v for k, v in self.fixed.items() if k not in NUMERICS})
        except ParameterError as exc:
            raise ProjectError(("fixed",), str(exc)) from None
        if self.design not in DESIGNS:
            raise ProjectError(("design", "kind"), f"{self.design!r} unknown; choose one of {', '.join(DESIGNS)}")
        for name in SETTINGS:
            try:
                check_setting(name, getattr(self, name))
            except ParameterError as exc:
                raise ProjectError(_SETTING_FIELD.get(name, (name,)), str(exc)) from None
        for key, value in self.importance.items():
            if not (isinstance(value, (int, float)) and 1 <= value <= 5):
                raise ProjectError(("importance", key), f"importance {value!r} outside 1-5")
        self._check_engines()
        self._check_effective()

    def _check_effective(self):
        """Refuse a free or fixed value that no engine of this project would feel."""
        given = [n for n in (*self.free, *self.fixed, *self.tied) if n not in SPECIMEN_FACTORS]
        top = {n: hi for n, (lo, hi) in self.free.items() if n not in SPECIMEN_FACTORS}
        try:
            yade = without_effect("yade", given, self.material(top))
        except ParameterError as exc:      # e.g. a JCFpm parameter in a cohfrict project
            raise ProjectError(("free",), str(exc)) from None
        lg = without_effect("liggghts", given, self.granular_material(top)) if self.uses_liggghts else yade
        for name in given:
            if name in yade and name in lg:
                section = "free" if name in self.free else "fixed" if name in self.fixed else "tied"
                raise ProjectError((section, name), yade[name] if not self.uses_liggghts
                                   else f"{yade[name]}, and {lg[name]}")
        if self.uses_liggghts:
            for name, reason in without_effect("liggghts", self.liggghts,
                                               granular.validate_material(self._liggghts_material())).items():
                raise ProjectError(("liggghts", name), reason)

    def check_against(self, measurements) -> None:
        """Fields that name measured quantities (importance) must name ones in ``measurements``."""
        keys = {m.key for m in measurements}
        for key in self.importance:
            if key not in keys:
                raise ProjectError(("importance", key), f"no measured quantity {key!r} in "
                                   f"{measurements.path}; known: {', '.join(sorted(keys))}")

    def _check_engines(self):
        for test, engine in self.engines.items():
            if test not in MEASURED_TESTS:
                raise ProjectError(("engines",), f"unknown test {test!r}; known: {', '.join(MEASURED_TESTS)}")
            if engine not in ENGINES:
                raise ProjectError(("engines", test), f"engine {engine!r} unknown; choose one of {', '.join(ENGINES)}")
            if engine == "liggghts" and test not in LIGGGHTS_TESTS:
                raise ProjectError(("engines", test), f"LIGGGHTS has no bonds and runs only "
                                   f"{', '.join(LIGGGHTS_TESTS)}")
        if not self.uses_liggghts:
            if self.liggghts:
                raise ProjectError(("liggghts",), "settings given but no test runs on LIGGGHTS "
                                   "(set engines: {triaxial_compression: liggghts})")
            return
        s = self.specimen
        if s.shape != "prism" or s.psd != "uniform" or s.opening or s.target_porosity is not None:
            raise ProjectError(("specimen",), "LIGGGHTS tests need a plain prism with a uniform psd "
                                 f"(got shape {s.shape}, psd {s.psd}, opening {s.opening}, "
                                 f"target_porosity {s.target_porosity})")
        try:
            self.granular_specimen_for({}, s.seed)
            granular.validate_material(self._liggghts_material())
            granular.validate_conditions("triaxial_compression", self._liggghts_conditions())
        except ParameterError as exc:
            raise ProjectError(("liggghts",), str(exc)) from None
        for name, (lo, hi) in self.free.items():
            if name in granular.MATERIAL_LG:
                try:
                    granular.MATERIAL_LG[name].check(lo), granular.MATERIAL_LG[name].check(hi)
                except ParameterError as exc:
                    raise ProjectError(("free",), f"{name} (LIGGGHTS range): {exc}") from None
            elif name == "size_ratio" and hi > 5.0:
                raise ProjectError(("free", name), f"size_ratio up to {hi} but LIGGGHTS packings allow at most 5")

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
        return Problem(tuple(Factor(n, float(lo), float(hi), parameter_unit(n)) for n, (lo, hi) in self.free.items()))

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
                "validation_seeds": self.validation_seeds, "unseen_packings": self.unseen_packings,
                "max_iterations": self.max_iterations,
                "shrink": self.shrink, "importance": self.importance,
                "engine": {"workers": self.workers, "timeout": self.timeout,
                           "scheduler": self.scheduler, "cluster": self.cluster},
                "with": list(self.effects), "engines": dict(self.engines), "liggghts": dict(self.liggghts),
                "ranges_from": self.ranges_from}


_SETTING_FIELD = {"centre_points": ("design", "centre_points"), "workers": ("engine", "workers"),
                  "timeout": ("engine", "timeout")}


# --------------------------------------------------------------------------------------------
# The project file: strict YAML (no duplicate keys), its shape checked by a pydantic schema
# (unknown keys refused at every level), then its values by Project.  Errors name file:line.
# --------------------------------------------------------------------------------------------
def load_project(path: str | Path, measurements=None) -> Project:
    """The project in a YAML file; with ``measurements``, also the fields that name measured
    quantities are checked against them (``Project.check_against``)."""
    from yadecal.calibration.measurements import MeasurementError, read_text_file
    path = Path(path)
    try:
        text = read_text_file(path, "project file")
    except MeasurementError as exc:
        raise ParameterError(exc.problems[0]) from None
    data, lines = _parse_yaml(text, str(path))
    return project_from_mapping(data, str(path), lines, measurements)


def _parse_yaml(text: str, source: str) -> tuple[Any, dict]:
    """YAML -> (data, {field path: line}); a duplicate key anywhere is an error."""
    import yaml
    loader = yaml.SafeLoader(text)
    try:
        node = loader.get_single_node()
        lines: dict = {}

        def build(n, path):
            lines.setdefault(path, n.start_mark.line + 1)
            if isinstance(n, yaml.MappingNode):
                out = {}
                for k, v in n.value:
                    key = loader.construct_object(k, deep=True)
                    if not isinstance(key, (str, int, float, bool)) or key is None:
                        raise ParameterError(f"{source}:{k.start_mark.line + 1}: a key must be a name, "
                                             f"got {key!r}")
                    if key in out:
                        raise ParameterError(f"{source}:{k.start_mark.line + 1}: {_dotted(path + (key,))}: "
                                             f"duplicate key (first given at line {lines[path + (key,)]})")
                    lines[path + (key,)] = k.start_mark.line + 1
                    out[key] = build(v, path + (key,))
                return out
            if isinstance(n, yaml.SequenceNode):
                return [build(v, path + (i,)) for i, v in enumerate(n.value)]
            return loader.construct_object(n, deep=True)

        data = build(node, ()) if node is not None else {}
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"{source}:{mark.line + 1}" if mark else source
        raise ParameterError(f"{where}: not valid YAML: {getattr(exc, 'problem', None) or exc}") from None
    finally:
        loader.dispose()
    return data, lines


def _dotted(path) -> str:
    return ": ".join(map(str, path))


def _schema():
    """The shape of a project file (built on first use: pydantic is imported only here)."""
    global _SCHEMA
    if _SCHEMA is not None:
        return _SCHEMA
    from pydantic import BaseModel, ConfigDict, Field

    class Section(BaseModel):
        model_config = ConfigDict(extra="forbid", populate_by_name=True)

    class Design(Section):
        kind: str | None = None
        centre_points: int | None = None

    class Engine(Section):
        workers: int | None = None
        timeout: float | None = None
        scheduler: str | None = None
        cluster: str | None = None

    class Tie(Section):
        to: str
        factor: float = 1.0

    class ProjectFile(Section):
        model: str | None = None
        free: dict[str, tuple[float, float]] | None = None
        fixed: dict[str, float] | None = None
        tied: dict[str, Tie] | None = None
        specimen: dict[str, Any] | None = None
        design: Design | None = None
        tolerance: float | None = None
        budget: int | None = None
        validation_seeds: int | None = None
        unseen_packings: int | None = None
        max_iterations: int | None = None
        shrink: float | None = None
        importance: dict[str, float] | None = None
        engine: Engine | None = None
        effects: list[str] | None = Field(None, alias="with")
        engines: dict[str, str] | None = None
        liggghts: dict[str, bool | float | str] | None = None
        ranges_from: str | None = None

    _SCHEMA = ProjectFile
    return _SCHEMA


_SCHEMA = None


def _shape_error(err: dict, schema) -> tuple[tuple, str]:
    """A pydantic error -> (field path, one plain sentence)."""
    path, kind, got = tuple(err["loc"]), err["type"], err.get("input")
    if kind == "extra_forbidden":
        return path, f"unknown field {path[-1]!r}; known: {', '.join(_known_fields(schema, path[:-1]))}"
    if kind in ("dict_type", "model_type", "model_attributes_type"):
        return path, f"must be a mapping (name: value), got {got!r}"
    if kind in ("list_type", "tuple_type"):
        return path, f"must be a list, got {got!r}"
    if kind in ("too_long", "too_short") and path and path[0] == "free":
        return path, f"a range is [low, high], got {got!r}"
    if kind == "missing":
        return path, "missing"
    return path, f"{err['msg'][0].lower()}{err['msg'][1:]} (given: {got!r})"


def _known_fields(schema, path) -> list[str]:
    """The field names the schema allows at ``path`` (a section or a mapping's entry)."""
    import types
    import typing

    def unwrap(t):      # X | None -> X
        if typing.get_origin(t) in (typing.Union, types.UnionType):
            return next(a for a in typing.get_args(t) if a is not type(None))
        return t

    t = schema
    for part in path:
        t = unwrap(t)
        if hasattr(t, "model_fields"):
            t = next(f.annotation for n, f in t.model_fields.items() if part in (n, f.alias))
        elif typing.get_origin(t) is dict:
            t = typing.get_args(t)[1]
    t = unwrap(t)
    return [f.alias or n for n, f in t.model_fields.items()] if hasattr(t, "model_fields") else []


def project_from_mapping(data, source: str = "project", lines: dict | None = None, measurements=None) -> Project:
    """A Project from the YAML structure (also what ``Project.to_dict`` writes); every error is
    one ``ParameterError`` naming ``source``, the line (when known) and the field."""
    from pydantic import ValidationError
    lines = lines or {}

    def fail(path: tuple, message: str):
        line = next((lines[path[:i]] for i in range(len(path), 0, -1) if path[:i] in lines), None)
        where = f"{source}:{line}" if line else source
        shown = path[:-1] if path and message.startswith((f"{path[-1]} ", f"{path[-1]}:")) else path
        raise ParameterError(f"{where}: {_dotted(shown) + ': ' if shown else ''}{message}") from None

    if not isinstance(data, dict):
        fail((), f"the project must be a mapping of fields, got {type(data).__name__}")
    schema = _schema()
    try:
        f = schema.model_validate(data)
    except ValidationError as exc:
        fail(*_shape_error(exc.errors()[0], schema))
    kw: dict[str, Any] = {k: getattr(f, k) for k in ("model", "fixed", "tolerance", "budget", "validation_seeds",
                                                   "unseen_packings", "max_iterations", "shrink", "importance",
                                                   "engines")
                          if getattr(f, k) is not None}
    if f.free is not None:
        kw["free"] = dict(f.free)
    if f.tied is not None:
        kw["tied"] = {k: (t.to, t.factor) for k, t in f.tied.items()}
    if f.design is not None:
        kw.update({("design" if k == "kind" else k): v for k, v in f.design.model_dump(exclude_none=True).items()})
    if f.engine is not None:
        kw.update(f.engine.model_dump(exclude_none=True))
    if f.effects is not None:
        kw["effects"] = tuple(f.effects)
    if f.liggghts is not None:      # YAML 1.1 reads a bare off as False
        kw["liggghts"] = {k: ("off" if v is False else v) for k, v in f.liggghts.items()}
    kw["ranges_from"] = f.ranges_from or source
    # the default specimen, a prism where LIGGGHTS runs a test (its decks need one)
    base = default_specimen(shape=LIGGGHTS_SHAPE) if "liggghts" in (f.engines or {}).values() else default_specimen()
    if f.specimen is None:
        kw["specimen"] = base
    else:
        known = {x.name for x in fields(Specimen)}
        for k in f.specimen:
            if k not in known:
                fail(("specimen", k), f"unknown field {k!r}; known: {', '.join(sorted(known))}")
        try:      # the fields not given keep the project's default specimen
            kw["specimen"] = replace(base, **f.specimen)
        except (TypeError, ValueError) as exc:      # ParameterError included
            fail(("specimen",), str(exc))
    try:
        project = Project(**kw)
        if measurements is not None:
            project.check_against(measurements)
        return project
    except ProjectError as exc:
        fail(exc.field, exc.reason)
    except ParameterError as exc:
        fail((), str(exc))
