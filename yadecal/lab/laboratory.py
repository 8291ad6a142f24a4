"""The YADE virtual laboratory: ask for a test, get its properties and curves.

>>> lab = Laboratory()                                            # doctest: +SKIP
>>> req = lab.request("ucs", material={"bond_tensile_strength": 30e6})
>>> res = lab.run(req)
>>> res.properties["peak_stress"], res.cached

Each request is validated once (names and ranges, see ``parameters``), hashed, and looked
up in the run store; only new requests start YADE.  Batches run in parallel on the local
machine (one YADE process per worker) or on a Dask cluster given a ``dask.distributed.Client``.
A run that crashes, diverges or hangs becomes a stored failure with its reason; it never
raises out of a batch.  The store lookup, claims, timing, failure kinds and batches are
shared with the LIGGGHTS laboratory (``runs.RunLab``).
"""
from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Mapping

from yadecal.lab import specimen as specimens
from yadecal.lab.engines.yade import YadeEngine, scene_code_hash
from yadecal.lab.parameters import (CONDITIONS, ParameterError, validate_conditions, validate_material,
                         validate_numerics)
from yadecal.lab.specimen import Specimen
from yadecal.lab.runs import Computed, RunLab, RunResult
from yadecal.lab.store import RunStore, content_key
from yadecal.lab import resources

__all__ = ["Laboratory", "LabRequest", "RunResult", "parse_result", "LAB_SCENE", "TEST_DEFAULTS",
           "DEFAULT_STRAIN_RATE"]

LAB_SCENE = resources.scene("lab.py")

# Test-specific defaults of the loading protocol (documented in README, "Virtual lab tests").
TEST_DEFAULTS = {
    "ucs": {"stop_fraction": 0.8, "max_strain": 0.03},
    "triaxial_compression": {"stop_fraction": 0.8, "max_strain": 0.03},
    "triaxial_extension": {"stop_fraction": 0.8, "max_strain": 0.03},
    "uniaxial_strain": {"max_strain": 0.001, "confining_pressure": 1e6},   # seating stress
    "direct_tension": {"stop_fraction": 0.5, "max_strain": 0.01},
    "brazilian": {"stop_fraction": 0.7, "max_strain": 0.05},
    "direct_shear": {"confining_pressure": 1e6},
}
MIN_DISC_PARTICLES = 50     # a coarser Brazilian disc crushes at the platens (39 spheres did)
DEFAULT_STRAIN_RATE = CONDITIONS["strain_rate"].default   # 1/s; its one home and reason: lab/parameters.py


@dataclass(frozen=True)
class LabRequest:
    """Everything that determines one DEM run (and so its store key)."""
    test: str
    model: str
    material: dict
    conditions: dict
    specimen: Specimen
    numerics: dict
    seed: int = 0               # random choices in the scene (unbonded contacts, strengths)
    # Extra joints (jcfpm only), each {"normal": [x, y, z]} or {"dip", "dip_direction"} (deg),
    # "centre": [x, y, z] (m, scene axes; None = specimen centre), "radius": m or None (plane);
    # e.g. DFN discs from yadecal.rockmass.dfn.DFN.scene_joints().  Part of the store key when given.
    joints: tuple = ()

    @property
    def joint(self) -> list[dict] | None:
        """Every joint of the run (the joint_dip plane first), or None (no joints / not jcfpm)."""
        if self.model != "jcfpm":
            return None
        out = []
        if "joint_dip" in self.conditions:
            out.append({"dip": self.conditions["joint_dip"],
                        "dip_direction": self.conditions.get("joint_dip_direction", 0.0),
                        "centre": None, "radius": None})
        out.extend(dict(j) for j in self.joints)
        return out or None

    def with_joints(self, joints) -> "LabRequest":
        """This request with these extra joints (see ``joints``); jcfpm only."""
        if self.model != "jcfpm":
            raise ParameterError("joints need the jcfpm model (smooth-joint contacts)")
        clean = []
        for j in joints:
            if j.get("normal") is None and "dip" not in j:
                raise ParameterError(f"joint {j!r} has neither a normal nor a dip")
            if j.get("radius") is not None and not float(j["radius"]) > 0:
                raise ParameterError(f"joint radius {j['radius']!r} must be > 0 m (or None for a plane)")
            clean.append(json.loads(json.dumps(dict(j))))
        return replace(self, joints=tuple(clean))

    def key(self, engine_version: str) -> str:
        return content_key({
            "scene": scene_code_hash(LAB_SCENE), "test": self.test, "model": self.model,
            "material": self.material, "conditions": self.conditions,
            "specimen": self.specimen.key(), "numerics": self.numerics, "seed": self.seed,
            "engine": engine_version, **({"joints": list(self.joints)} if self.joints else {})})

    def as_dict(self) -> dict:
        d = asdict(self)
        d["specimen"] = self.specimen.as_dict()
        return d


class Laboratory(RunLab):
    """The YADE laboratory (see the module docstring)."""

    engine_name = "yade"

    def __init__(self, store: RunStore | str | Path | None = None, engine: YadeEngine | None = None):
        super().__init__(store, engine or YadeEngine())

    # -- requests ------------------------------------------------------------------------
    def request(self, test: str, model: str = "cohfrict", material: Mapping | None = None,
                conditions: Mapping | None = None, specimen: Specimen | None = None,
                numerics: Mapping | None = None, seed: int | None = None) -> LabRequest:
        cond = dict(TEST_DEFAULTS.get(test, {}))
        cond.setdefault("strain_rate", DEFAULT_STRAIN_RATE)
        cond.update(conditions or {})
        if model != "jcfpm":          # no joint without smooth-joint contacts: one run, whatever the dip
            cond.pop("joint_dip", None)
            cond.pop("joint_dip_direction", None)
        cond = validate_conditions(test, cond)
        if test == "direct_shear" and model != "jcfpm":
            raise ParameterError("direct_shear tests a joint: use the jcfpm model")
        spec = specimen or Specimen()
        if spec.clumped and model != "cohfrict":      # known here, not only once the scene has packed
            raise ParameterError(f"grain shape (clump_aspect = {spec.clump_aspect}) needs the cohfrict model, "
                                 f"not {model}")
        if test == "brazilian" and spec.shape != "disc":
            spec = spec.brazilian_disc()
        if test == "brazilian" and spec.n_particles < MIN_DISC_PARTICLES:
            main = (specimen or spec).n_particles
            needed = math.ceil(main * MIN_DISC_PARTICLES / spec.n_particles)
            raise ParameterError(
                f"brazilian: the disc would hold only {spec.n_particles} spheres; below {MIN_DISC_PARTICLES} "
                f"it crushes instead of splitting (use a specimen of at least {needed} spheres)")
        return LabRequest(test=test, model=model, material=validate_material(model, material or {}),
                          conditions=cond, specimen=spec, numerics=validate_numerics(numerics or {}),
                          seed=int(spec.seed if seed is None else seed))

    def request_from_record(self, request: dict) -> LabRequest:
        """The request a stored record was made from (``yadecal store retry``)."""
        d = dict(request)
        return LabRequest(test=d["test"], model=d["model"], material=d["material"],
                          conditions=d["conditions"], specimen=Specimen(**d["specimen"]),
                          numerics=d["numerics"], seed=int(d.get("seed", 0)),
                          joints=tuple(d.get("joints") or ()))

    # -- running -------------------------------------------------------------------------
    def execute(self, req: LabRequest, key: str, timeout: float | None) -> Computed:
        run_dir = self.store.run_dir(key)
        spec_path = specimens.prepare(req.specimen, self.store.root, self.engine)
        run_file = run_dir / "run.json"
        run_file.write_text(json.dumps({
            "model": req.model, "material": req.material, "test": req.test,
            "conditions": scene_conditions(req.conditions), "specimen": str(spec_path),
            "numerics": dict(req.numerics, seed=req.seed), "joint": req.joint,
            "out_dir": str(run_dir)}, indent=1))
        outcome = self.engine.run_script(LAB_SCENE, run_file, run_dir, timeout=timeout)
        if outcome.stalled and not self.cancelled():     # a hung YADE (see engines/yade.py): one more try
            outcome = self.engine.run_script(LAB_SCENE, run_file, run_dir, timeout=timeout)
        status, props, message, dem_time = parse_result(run_dir, outcome)
        curve = str(run_dir / "curve.csv") if (run_dir / "curve.csv").exists() else None
        return Computed(status, props, message, outcome.log_tail, curve, dem_time)


def scene_conditions(conditions: Mapping) -> dict:
    """Every test condition the scene may read (it has no defaults of its own): the
    parameter defaults, overlaid with the request's conditions."""
    return {**{n: p.default for n, p in CONDITIONS.items()}, **conditions}


def parse_result(run_dir: Path, outcome) -> tuple[str, dict, str, float]:
    """(status, properties, message, dem_time_s) from a scene's result.json and exit code."""
    path = Path(run_dir) / "result.json"
    if outcome.stalled:
        return "failed", {}, ("YADE stalled twice (hung: almost no CPU used over the watchdog window; "
                              f"killed after {outcome.wall_time_s:.0f} s)"), 0.0
    if outcome.timed_out:
        return "failed", {}, f"timed out after {outcome.wall_time_s:.0f} s (killed)", 0.0
    if not path.exists():
        return "failed", {}, (f"YADE exited with code {outcome.returncode} without writing "
                              "result.json (crash or abort; see log tail)"), 0.0
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        return "failed", {}, f"unreadable result.json: {exc}", 0.0
    props = data.get("properties", {})
    bad = [k for k, v in props.items() if isinstance(v, float) and not math.isfinite(v)]
    if data.get("status") == "ok" and bad:
        return "failed", props, "non-finite properties: " + ", ".join(bad), data.get("dem_time_s", 0.0)
    if data.get("status") == "ok" and outcome.returncode not in (0, None):
        return "failed", props, f"YADE exited with code {outcome.returncode}", data.get("dem_time_s", 0.0)
    props.update(n_particles=data.get("n_particles"), n_bonds=data.get("n_bonds"),
                 mean_radius=data.get("mean_radius"), timestep=data.get("timestep"),
                 steps=data.get("steps"))
    return data.get("status", "failed"), props, data.get("message", ""), data.get("dem_time_s", 0.0)
