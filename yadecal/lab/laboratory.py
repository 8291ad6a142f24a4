"""The YADE virtual laboratory: ask for a test, get its properties and curves.

>>> lab = Laboratory()                                            # doctest: +SKIP
>>> req = lab.request("ucs", material={"bond_tensile_strength": 30e6})
>>> res = lab.run(req)
>>> res.properties["peak_stress"], res.cached

Each request is validated once (names and ranges, see ``parameters``), hashed, and looked
up in the run store; only new requests start YADE.  Batches run in parallel on the local
machine (one YADE process per worker) or on a Dask cluster given a ``dask.distributed.Client``.
A run that crashes, diverges or hangs becomes a stored failure with its reason; it never
raises out of a batch.
"""
from __future__ import annotations

import json
import math
import time
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Iterable, Mapping

from yadecal.lab import specimen as specimens
from yadecal.lab.engines.yade import YadeEngine, scene_code_hash
from yadecal.lab.parameters import (CONDITIONS, ParameterError, validate_conditions, validate_material,
                         validate_numerics)
from yadecal.lab.specimen import Specimen
from yadecal.lab.store import RunStore, content_key
from yadecal.lab import resources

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
DEFAULT_STRAIN_RATE = 0.4   # 1/s: halving it moves the UCS peak by < 2 % (workflows/quasi_static.py)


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


@dataclass
class RunResult:
    key: str
    status: str                  # ok | failed
    properties: dict
    curve: str | None
    message: str
    wall_time_s: float
    dem_time_s: float
    cached: bool
    request: LabRequest | None = field(default=None, repr=False)

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    @classmethod
    def from_record(cls, key: str, rec: dict, request=None) -> "RunResult":
        """A result served from the run store."""
        return cls(key, rec["status"], rec["properties"], rec["curve"], rec["message"] or "",
                   rec["wall_time_s"], rec["dem_time_s"], True, request)

    def to_json(self) -> dict:
        return {"run_id": self.key, "status": self.status, "properties": self.properties,
                "curve": self.curve, "message": self.message, "wall_time_s": self.wall_time_s,
                "dem_time_s": self.dem_time_s, "cached": self.cached}


class Laboratory:
    def __init__(self, store: RunStore | str | Path | None = None, engine: YadeEngine | None = None):
        self.store = store if isinstance(store, RunStore) else RunStore(store)
        self.engine = engine or YadeEngine()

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

    # -- running -------------------------------------------------------------------------
    def run(self, req: LabRequest, timeout: float | None = None) -> RunResult:
        key = req.key(self.engine.version)
        rec = self.store.get(key)
        if rec is not None:
            return RunResult.from_record(key, rec, req)
        t0 = time.perf_counter()
        status, props, message, log_tail, dem_time = "failed", {}, "", "", 0.0
        curve = None
        run_dir = self.store.run_dir(key)
        try:
            spec_path = specimens.prepare(req.specimen, self.store.root, self.engine)
            run_file = run_dir / "run.json"
            run_file.write_text(json.dumps({
                "model": req.model, "material": req.material, "test": req.test,
                "conditions": scene_conditions(req.conditions), "specimen": str(spec_path),
                "numerics": dict(req.numerics, seed=req.seed), "joint": req.joint,
                "out_dir": str(run_dir)}, indent=1))
            outcome = self.engine.run_script(LAB_SCENE, run_file, run_dir, timeout=timeout)
            if outcome.stalled:         # a hung YADE (see engines/yade.py): one more try
                outcome = self.engine.run_script(LAB_SCENE, run_file, run_dir, timeout=timeout)
            log_tail = outcome.log_tail
            status, props, message, dem_time = parse_result(run_dir, outcome)
            if (run_dir / "curve.csv").exists():
                curve = str(run_dir / "curve.csv")
        except Exception as exc:        # specimen generation or I/O: still a recorded failure
            message = f"{type(exc).__name__}: {exc}"
        wall = time.perf_counter() - t0
        self.store.put(key, status=status, request=req.as_dict(), properties=props, curve=curve,
                       message=message, log_tail=log_tail, wall_time_s=wall, dem_time_s=dem_time,
                       engine=f"yade {self.engine.version}")
        return RunResult(key, status, props, curve, message, wall, dem_time, False, req)

    def run_many(self, requests: Iterable[LabRequest], workers: int = 1, client=None,
                 progress: bool = True, desc: str = "DEM runs") -> list[RunResult]:
        """Run a batch; results in request order.  ``client``: a dask.distributed.Client."""
        requests = list(requests)
        results: list[RunResult | None] = [None] * len(requests)
        bar = _Progress(len(requests), desc, enabled=progress)
        if client is not None:
            from dask.distributed import as_completed as dask_completed
            futures = {client.submit(_run_remote, str(self.store.root), self.engine, r, pure=False): n
                       for n, r in enumerate(requests)}
            for fut in dask_completed(futures):
                n = futures[fut]
                results[n] = _attach(fut.result(), requests[n])
                bar.update(results[n])
        else:
            with ThreadPoolExecutor(max_workers=max(1, int(workers))) as pool:
                futures = {pool.submit(self.run, r): n for n, r in enumerate(requests)}
                for fut in as_completed(futures):
                    n = futures[fut]
                    results[n] = fut.result()
                    bar.update(results[n])
        bar.close()
        return results  # type: ignore[return-value]


def scene_conditions(conditions: Mapping) -> dict:
    """Every test condition the scene may read (it has no defaults of its own): the
    parameter defaults, overlaid with the request's conditions."""
    return {**{n: p.default for n, p in CONDITIONS.items()}, **conditions}


def _run_remote(store_root: str, engine: YadeEngine, req: LabRequest) -> RunResult:
    res = Laboratory(store_root, engine).run(req)
    res.request = None
    return res


def _attach(res: RunResult, req: LabRequest) -> RunResult:
    res.request = req
    return res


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


class _Progress:
    """A tqdm bar showing runs done, failed, cached and the ETA."""

    def __init__(self, total: int, desc: str, enabled: bool = True):
        from tqdm import tqdm
        self.failed = self.cached = 0
        self.bar = tqdm(total=total, desc=desc, disable=not enabled, unit="run", leave=True)

    def update(self, res: RunResult):
        self.failed += not res.ok
        self.cached += res.cached
        self.bar.set_postfix(failed=self.failed, cached=self.cached, refresh=False)
        self.bar.update(1)

    def close(self):
        self.bar.close()
