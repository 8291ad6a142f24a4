"""The LIGGGHTS granular laboratory: cohesionless and weakly cohesive (non-bonded) tests.

>>> lab = GranularLab()                                                   # doctest: +SKIP
>>> req = lab.request("triaxial_compression", material={"friction_angle": 26.6},
...                   conditions={"confining_pressure": 1e5})
>>> res = lab.run(req)
>>> res.properties["peak_stress"], res.properties["friction_angle_peak"]

It shares ``yadecal.lab.runs.RunLab`` with the YADE laboratory: a request is validated once
(names and ranges through ``parameters``, errors name the parameter), hashed with the deck
texts and the engine version, and looked up in the same run store (claims, failure kinds,
interrupts, batches local or on Dask); a failed run is stored with its reason and the tail
of the screen output.

Tests (load axis z, gravity along -z while settling):

* ``pack``: insertion of ``n_particles`` grains (uniform-by-number radii, Rmax/Rmin =
  ``size_ratio``) into a W x W container and gravity settling at the compaction friction;
  reports the solid fraction.  Each other test starts from this (cached) packing.
* ``triaxial_compression``: isotropic consolidation to ``confining_pressure`` by six plates
  (bottom fixed, five PI-servo plates, frictionless), then drained compression: the top
  plate moves at ``strain_rate`` x height while the four lateral servo plates hold sigma3.
  Reports peak_stress (sigma1 at peak, Pa), friction_angle_peak and friction_angle_critical
  (deg, sin phi = (s1 - s3)/(s1 + s3)) and the measured servo deviation.
* ``oedometer`` (alias ``uniaxial_strain``): consolidation as above, then the lateral plates
  are stopped and the top plate compresses the sample: constrained_modulus, k0.

``friction_envelope`` fits a Mohr-Coulomb line through the peak (or critical) states of a set
of triaxial runs at different confining pressures (``stats.strength.mohr_coulomb_triaxial``).
"""
from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Mapping

import numpy as np

from yadecal.lab.engines.liggghts import DECK_DIR, LiggghtsEngine, box_plates
from yadecal.lab.parameters import CONDITIONS, MATERIAL, Parameter, ParameterError, validate_table
from yadecal.lab.runs import Computed, RunLab, RunResult
from yadecal.lab.store import RunStore, content_key
from yadecal.stats.strength import mohr_coulomb_triaxial

ENGINE_NAME = "liggghts"
TESTS = ("pack", "triaxial_compression", "oedometer")
ALIASES = {"uniaxial_strain": "oedometer", "triaxial": "triaxial_compression"}
DECKS = {"pack": ("pack.in", "material.in"),
         "triaxial_compression": ("triaxial.in", "servo_box.in", "consolidate.in", "material.in"),
         "oedometer": ("oedometer.in", "servo_box.in", "consolidate.in", "material.in")}
ROLLING_MODELS = ("off", "cdt", "epsd", "epsd2", "epsd3")
COHESION_MODELS = ("off", "sjkr", "sjkr2")

_P = Parameter
# Shared names keep their meaning and unit (parameters.MATERIAL); the defaults suit granular
# tests (a soft Hertz modulus keeps the time step large; 1e8 Pa gives overlaps ~1 % of d at 100 kPa).
MATERIAL_LG = {p.name: p for p in [
    replace(MATERIAL["contact_modulus"], default=1e8, low=1e6, high=1e11,
            meaning="Young's modulus of the grains in the Hertz contact law (LIGGGHTS youngsModulus)"),
    replace(MATERIAL["friction_angle"], meaning="grain-grain friction angle, coefficient = tan(angle)"),
    replace(MATERIAL["rolling_strength"], default=0.1, high=1.0,
            meaning="coefficient of rolling friction mu_r (LIGGGHTS coefficientRollingFriction): "
                    "max rolling torque = mu_r R_eff |Fn|, R_eff = R1 R2/(R1 + R2); "
                    "used only when rolling_model is not off"),
    MATERIAL["density"],
    _P("poisson_ratio", "-", 0.3, 0.0, 0.49, "Poisson's ratio of the grains (Hertz contact)", ("liggghts",)),
    _P("restitution", "-", 0.5, 0.05, 0.99, "coefficient of restitution (normal damping)", ("liggghts",)),
    _P("cohesion_energy_density", "J/m3", 0.0, 0.0, 1e6,
       "cohesion energy density of the sjkr/sjkr2 models (sticky contact, acts only while "
       "overlapping); used only when cohesion_model is not off", ("liggghts",)),
]}
CHOICES_LG = {"rolling_model": (ROLLING_MODELS, "off",
                                "rolling resistance model: off | cdt | epsd | epsd2 | epsd3 "
                                "(epsd2: elastic-plastic spring, kr = kt R_eff^2)"),
              "cohesion_model": (COHESION_MODELS, "off", "cohesion model: off | sjkr | sjkr2")}
CONDITIONS_LG = {"confining_pressure": replace(CONDITIONS["confining_pressure"], default=1e5, low=1e3, high=1e7),
                 "strain_rate": replace(CONDITIONS["strain_rate"], default=0.5, high=5.0),
                 "max_strain": replace(CONDITIONS["max_strain"], default=0.15)}
TEST_DEFAULTS = {"pack": {}, "triaxial_compression": {"max_strain": 0.15},
                 "oedometer": {"max_strain": 0.05}}
NUMERICS_LG = {p.name: p for p in [
    _P("timestep_fraction", "-", 0.2, 0.01, 0.5, "time step as a fraction of the Rayleigh time of the smallest grain", ("liggghts",)),
    _P("record_every", "steps", 200, 10, 100000, "steps averaged per recorded curve point", ("liggghts",)),
    _P("servo_speed", "1/s", 2.0, 0.01, 100.0, "servo plate speed limit as a multiple of the sample width per second", ("liggghts",)),
    _P("servo_kp", "-", 5.0, 0.0, 100.0, "proportional gain of the PI servo (on the relative force error)", ("liggghts",)),
    _P("servo_ki", "1/s", 3000.0, 0.0, 1e5, "integral gain of the PI servo", ("liggghts",)),
    _P("consolidation_tolerance", "-", 0.005, 1e-4, 0.1, "relative stress error that ends consolidation", ("liggghts",)),
    _P("consolidation_chunks", "-", 60, 1, 10000, "max consolidation chunks (of 5 x record_every steps)", ("liggghts",)),
    _P("settle_kinetic_energy", "J", 1e-8, 0.0, 1.0, "kinetic energy per grain that ends settling", ("liggghts",)),
]}


@dataclass(frozen=True)
class GranularSpecimen:
    """A W x W x H granular sample (load axis z) of ``n_particles`` grains."""
    width: float = 0.05
    height: float = 0.10
    n_particles: int = 1000
    size_ratio: float = 1.66
    seed: int = 1
    compaction_friction_deg: float = 0.0     # friction while settling and consolidating
    nominal_solid_fraction: float = 0.6      # only to size the grains

    def __post_init__(self):
        if not (0 < self.width < 10 and 0 < self.height < 10):
            raise ParameterError(f"specimen size {self.width} x {self.height} m is not plausible")
        if not 20 <= int(self.n_particles) <= 200_000:
            raise ParameterError(f"n_particles = {self.n_particles} outside [20, 200000]")
        if not 1.0 <= self.size_ratio <= 5.0:
            raise ParameterError(f"size_ratio (Rmax/Rmin) = {self.size_ratio} outside [1, 5]")
        if not 0.0 <= self.compaction_friction_deg <= 60.0:
            raise ParameterError(f"compaction_friction_deg = {self.compaction_friction_deg} outside [0, 60]")
        if not 0.3 <= self.nominal_solid_fraction <= 0.7:
            raise ParameterError(f"nominal_solid_fraction = {self.nominal_solid_fraction} outside [0.3, 0.7]")

    def radii(self) -> list[float]:
        """Five equally likely radii spanning [Rmin, Rmax] (uniform by number)."""
        x = (np.arange(5) + 0.5) / 5
        rel = 1.0 + (self.size_ratio - 1.0) * x           # in units of Rmin
        v_solid = self.nominal_solid_fraction * self.width ** 2 * self.height
        rmin = (v_solid / (self.n_particles * 4 / 3 * math.pi * np.mean(rel ** 3))) ** (1 / 3)
        return [float(rmin * r) for r in rel]

    def as_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class GranularRequest:
    test: str
    material: dict
    conditions: dict
    specimen: GranularSpecimen
    numerics: dict

    @property
    def model(self) -> str:
        return "granular"

    def decks_text(self) -> dict:
        return {name: (DECK_DIR / name).read_text() for name in DECKS[self.test]}

    def key(self, engine_version: str) -> str:
        payload = {"decks": self.decks_text(), "test": self.test, "material": self.material,
                   "conditions": self.conditions, "specimen": self.specimen.as_dict(),
                   "numerics": self.numerics, "engine": f"{ENGINE_NAME} {engine_version}"}
        if self.test != "pack":       # a test is only as good as the packing it starts from
            payload["pack"] = self.pack_request().key(engine_version)
        return content_key(payload)

    def pack_request(self) -> "GranularRequest":
        """The packing this test starts from: only what the settling depends on."""
        # the rolling and cohesion models set the contact-history layout of the restart file:
        # a packing is only reusable by tests with the same models (their coefficients are 0 here)
        mat = {k: self.material[k] for k in ("contact_modulus", "poisson_ratio", "restitution", "density",
                                             "rolling_model", "cohesion_model")}
        num = {k: self.numerics[k] for k in ("timestep_fraction", "settle_kinetic_energy")}
        return GranularRequest("pack", mat, {}, self.specimen, num)

    def as_dict(self) -> dict:
        d = asdict(self)
        d["model"] = self.model
        d["engine"] = ENGINE_NAME
        return d


# ------------------------------------------------------------------------------------------
# Validation
# ------------------------------------------------------------------------------------------
def validate_material(values: Mapping) -> dict:
    """Defaults overlaid with ``values``: the sub-model choices and the numbers of MATERIAL_LG."""
    known = ", ".join(list(MATERIAL_LG) + list(CHOICES_LG))
    choices = {n: c[1] for n, c in CHOICES_LG.items()}
    numbers = {}
    for name, v in values.items():
        if name in CHOICES_LG:
            if v not in CHOICES_LG[name][0]:
                raise ParameterError(f"{name} = {v!r} is not one of {', '.join(CHOICES_LG[name][0])} "
                                     f"({CHOICES_LG[name][2]})")
            choices[name] = v
        elif name in MATERIAL and name not in MATERIAL_LG:
            raise ParameterError(f"micro-parameter {name!r} does not exist in the LIGGGHTS granular "
                                 f"model (no bonds); known: {known}")
        elif name not in MATERIAL_LG:
            raise ParameterError(f"unknown micro-parameter {name!r}; known: {known}")
        else:
            numbers[name] = v
    return {**validate_table(numbers, MATERIAL_LG, "micro-parameter"), **choices}


def validate_conditions(test: str, values: Mapping) -> dict:
    return validate_table(values, CONDITIONS_LG, f"test condition for the LIGGGHTS {test} test",
                          defaults=False)


def validate_numerics(values: Mapping) -> dict:
    return validate_table(values, NUMERICS_LG, "numerical setting for LIGGGHTS")


def rayleigh_time(r: float, density: float, young: float, poisson: float) -> float:
    g = young / (2 * (1 + poisson))
    return math.pi * r * math.sqrt(density / g) / (0.1631 * poisson + 0.8766)


def primes_from(seed: int, count: int) -> list[int]:
    """``count`` primes > 10000 chosen by ``seed`` (LIGGGHTS wants prime seeds)."""
    out, n = [], 10007 + 7919 * int(seed)
    while len(out) < count:
        n += 1
        if n % 2 and all(n % d for d in range(3, int(n ** 0.5) + 1, 2)):
            out.append(n)
            n += 101
    return out


# ------------------------------------------------------------------------------------------
# The laboratory
# ------------------------------------------------------------------------------------------
class GranularLab(RunLab):
    """The LIGGGHTS granular laboratory (see the module docstring)."""

    engine_name = ENGINE_NAME

    def __init__(self, store: RunStore | str | Path | None = None, engine: LiggghtsEngine | None = None):
        super().__init__(store, engine or LiggghtsEngine())

    def request(self, test: str, material: Mapping | None = None, conditions: Mapping | None = None,
                specimen: GranularSpecimen | None = None, numerics: Mapping | None = None,
                **specimen_args) -> GranularRequest:
        test = ALIASES.get(test, test)
        if test not in TESTS:
            raise ParameterError(f"test {test!r} is not available with LIGGGHTS (no bonds); "
                                 f"choose one of {', '.join(TESTS)} (or uniaxial_strain)")
        cond = {"confining_pressure": CONDITIONS_LG["confining_pressure"].default,
                "strain_rate": CONDITIONS_LG["strain_rate"].default}
        cond.update(TEST_DEFAULTS[test])
        cond.update(conditions or {})
        if test == "pack":
            cond = {}
        spec = specimen or GranularSpecimen(**specimen_args)
        if specimen is not None and specimen_args:
            spec = replace(specimen, **specimen_args)
        req = GranularRequest(test, validate_material(material or {}), validate_conditions(test, cond),
                              spec, validate_numerics(numerics or {}))
        return req.pack_request() if test == "pack" else req   # the packing a test would share

    def request_from_record(self, request: dict) -> GranularRequest:
        """The request a stored record was made from (``yadecal store retry``)."""
        return GranularRequest(request["test"], request["material"], request["conditions"],
                               GranularSpecimen(**request["specimen"]), request["numerics"])

    # -- running -------------------------------------------------------------------------
    def stages(self, requests: list) -> list[list]:
        """A batch's packings run first (one per distinct packing), then the batch."""
        packs = {self.key(r.pack_request()): r.pack_request() for r in requests if r.test != "pack"}
        return [list(packs.values()), requests]

    def execute(self, req: GranularRequest, key: str, timeout) -> Computed:
        if req.test == "pack":
            status, props, message, log_tail = self._pack(req, key, timeout)
            return Computed(status, props, message, log_tail)
        pack = self.compute(req.pack_request(), timeout=timeout)
        if not pack.ok:
            return Computed("failed", message=f"packing failed: {pack.message}",
                            reason=pack.reason if pack.failure_kind == "environment" else None)
        status, props, message, log_tail, curve = self._test(req, key, pack, timeout)
        return Computed(status, props, message, log_tail, curve)

    # -- stages --------------------------------------------------------------------------
    def _common_vars(self, req: GranularRequest, r_min: float) -> dict:
        m = req.material
        dt = req.numerics["timestep_fraction"] * rayleigh_time(r_min, m["density"], m["contact_modulus"],
                                                               m["poisson_ratio"])
        return {"E": m["contact_modulus"], "nu": m["poisson_ratio"], "restitution": m["restitution"],
                "mu": math.tan(math.radians(req.specimen.compaction_friction_deg)), "mur": 0.0,
                "rolling": "off", "ced": 0.0, "cohesion": "off", "dt": dt, "skin": 0.6 * r_min}

    def _pack(self, req: GranularRequest, key: str, timeout):
        spec = req.specimen
        run_dir = self.store.run_dir(key)
        radii = spec.radii()
        W, H = spec.width, spec.height
        v = self._common_vars(req, radii[0])
        v["rolling"], v["cohesion"] = req.material["rolling_model"], req.material["cohesion_model"]
        ins_fraction = 0.25
        ins_h = H * spec.nominal_solid_fraction / ins_fraction
        mx = 0.5 * W
        stl = box_plates(run_dir / "stl", (0, 0, 0), (W, W, ins_h + 2 * radii[-1]), 0.25 * W, 0.1 * H,
                         names=("bot", "xlo", "xhi", "ylo", "yhi"))
        seeds = primes_from(spec.seed, 7)
        v.update({f"stl_{n}": str(p) for n, p in stl.items()})
        v.update({"box_xlo": -mx, "box_xhi": W + mx, "box_ylo": -mx, "box_yhi": W + mx,
                  "box_zlo": -0.25 * W, "box_zhi": ins_h + 2 * radii[-1] + 0.2 * H,
                  "W": W, "ins_zlo": radii[-1] * 1.01, "ins_zhi": ins_h, "n": int(spec.n_particles),
                  "rho": req.material["density"], "ins_vz": 0.0,
                  "settle_chunk": 2000, "settle_max": 100,
                  "settle_ke": req.numerics["settle_kinetic_energy"],
                  "restart": str(run_dir / "pack.restart"), "dump": str(run_dir / "pack.dump")})
        v.update({f"r{i + 1}": r for i, r in enumerate(radii)})
        v.update({f"seed{i + 1}": s for i, s in enumerate(seeds)})
        out = self.engine.run_deck("pack.in", v, run_dir, timeout=timeout, atoms_expected=int(spec.n_particles))
        if not out.ok:
            return "failed", {}, out.failure, out.log_tail
        inserted = int(out.atoms_inserted or 0)
        if inserted < 0.95 * spec.n_particles:
            return "failed", {}, (f"insert/pack placed only {inserted} of {spec.n_particles} grains "
                                  "(insertion region too small)"), out.log_tail
        grains = read_dump(run_dir / "pack.dump")
        props = packing_properties(grains, W, W)
        props.update(n_particles=int(len(grains)), timestep=v["dt"], steps=out.steps,
                     settle_chunks=out.marks.get("settled", {}).get("chunks"),
                     wall_time_liggghts_s=out.wall_time_s)
        (run_dir / "pack.json").write_text(json.dumps({"restart": str(run_dir / "pack.restart"),
                                                       "top": props["bed_top"], "width": W,
                                                       "r_min": radii[0], "radii": radii}))
        return "ok", props, "", out.log_tail

    def _test(self, req: GranularRequest, key: str, pack: RunResult, timeout):
        pack_dir = self.store.run_dir(pack.key)
        info = json.loads((pack_dir / "pack.json").read_text())
        run_dir = self.store.run_dir(key)
        W, z1, r_min = info["width"], info["top"], info["r_min"]
        m, c, num = req.material, req.conditions, req.numerics
        v = self._common_vars(req, r_min)
        v["rolling"], v["cohesion"] = m["rolling_model"], m["cohesion_model"]
        v["ced"] = m["cohesion_energy_density"]
        stl = box_plates(run_dir / "stl", (0, 0, 0), (W, W, z1), 0.25 * W, 0.1 * z1)
        v.update({f"stl_{n}": str(p) for n, p in stl.items()})
        avg = int(num["record_every"])
        vmax = num["servo_speed"] * W
        if vmax >= v["skin"] / (2 * v["dt"]):
            vmax = 0.9 * v["skin"] / (2 * v["dt"])
        # the shear stage runs max_strain at strain_rate of the consolidated height (~ z1)
        t_test = c["max_strain"] / c["strain_rate"]
        nshear = int(math.ceil(t_test / v["dt"] / avg)) * avg
        v.update({"restart": info["restart"], "x0": 0.0, "x1": W, "y0": 0.0, "y1": W, "z1": z1,
                  "s3": c["confining_pressure"], "vmax": vmax, "kp": num["servo_kp"], "ki": num["servo_ki"],
                  "cons_chunk": 5 * avg, "cons_max": int(num["consolidation_chunks"]),
                  "cons_tol": num["consolidation_tolerance"], "avg": avg,
                  "cons_tol_a": max(0.05, num["consolidation_tolerance"]),
                  "mu_test": math.tan(math.radians(m["friction_angle"])),
                  "mur_test": m["rolling_strength"] if m["rolling_model"] != "off" else 0.0,
                  "ced_test": m["cohesion_energy_density"] if m["cohesion_model"] != "off" else 0.0,
                  "vtop": c["strain_rate"] * z1, "nshear": nshear, "curve": str(run_dir / "curve.txt")})
        deck = DECKS[req.test][0]
        n = int(pack.properties["n_particles"])
        out = self.engine.run_deck(deck, v, run_dir, timeout=timeout, atoms_expected=n)
        if not out.ok:
            return "failed", {}, out.failure, out.log_tail, None
        cons = out.marks.get("consolidated", {})
        cons_err = float(cons.get("err", float("nan")))
        curve = read_curve(run_dir / "curve.txt")
        if len(curve["time"]) < 5:
            return "failed", {}, "too few curve points recorded", out.log_tail, None
        solid = float(np.sum(4 / 3 * math.pi * read_dump(pack_dir / "pack.dump")[:, 0] ** 3))
        lx0, ly0, lz0 = cons["Lx"], cons["Ly"], cons["Lz"]
        props = {"porosity": 1 - solid / (lx0 * ly0 * lz0), "consolidation_error": cons_err,
                 "n_particles": n, "timestep": v["dt"], "steps": out.steps,
                 "wall_time_liggghts_s": out.wall_time_s}
        ok, msg = "ok", ""
        if not (cons_err <= 0.05):
            ok, msg = "failed", (f"consolidation did not reach the confining pressure within "
                                 f"{int(num['consolidation_chunks'])} chunks (relative error {cons_err:.3g})")
        if req.test == "triaxial_compression":
            props.update(triaxial_properties(curve, (lx0, ly0, lz0), c["confining_pressure"]))
        else:
            props.update(oedometer_properties(curve, lz0))
        csv = run_dir / "curve.csv"
        write_curve_csv(csv, curve, (lx0, ly0, lz0))
        bad = [k for k, val in props.items() if isinstance(val, float) and not math.isfinite(val)
               and k != "consolidation_error"]
        if bad and ok == "ok":
            ok, msg = "failed", "non-finite properties: " + ", ".join(bad)
        return ok, props, msg, out.log_tail, str(csv)


# ------------------------------------------------------------------------------------------
# Output parsing and properties
# ------------------------------------------------------------------------------------------
def read_dump(path) -> np.ndarray:
    """``write_dump custom id type radius x y z`` -> array of (radius, x, y, z)."""
    lines = Path(path).read_text(errors="replace").splitlines()
    start = next(i for i, ln in enumerate(lines) if ln.startswith("ITEM: ATOMS")) + 1
    data = np.array([[float(x) for x in ln.split()] for ln in lines[start:] if ln.strip()])
    return data[:, 2:6]


def packing_properties(grains: np.ndarray, lx: float, ly: float) -> dict:
    """Solid fraction of a settled bed in a W x W container: in the bulk (up to the mean
    height of the top layer) and in an interior probe one mean diameter from walls and top."""
    r, z = grains[:, 0], grains[:, 3]
    d = 2 * r.mean()
    top = z + r
    h = float(np.mean(np.sort(top)[-max(5, len(top) // 20):]))    # mean top of the highest 5 %
    solid = float(np.sum(4 / 3 * math.pi * r ** 3))
    bulk = solid / (lx * ly * h)
    lo = np.array([d, d, d])
    hi = np.array([lx - d, ly - d, h - 2 * d])
    probe = float("nan")
    if np.all(hi > lo):
        from scipy.spatial import cKDTree
        rng = np.random.default_rng(0)
        pts = lo + (hi - lo) * rng.random((60000, 3))
        tree = cKDTree(grains[:, 1:4])
        idx = tree.query_ball_point(pts, r=r.max())
        xyz = grains[:, 1:4]
        inside = [any(np.sum((xyz[j] - p) ** 2) <= r[j] ** 2 for j in near) for p, near in zip(pts, idx)]
        probe = float(np.mean(inside))
    return {"solid_fraction": probe, "solid_fraction_bulk": bulk, "porosity": 1 - probe,
            "bed_height": h, "bed_top": float(top.max()), "mean_radius": float(r.mean())}


def read_curve(path) -> dict:
    rows = []
    for ln in Path(path).read_text(errors="replace").splitlines():
        if not ln.strip() or ln.lstrip().startswith("#") or ln.lstrip()[0].isalpha():
            continue
        try:
            rows.append([float(x) for x in ln.split()])
        except ValueError:
            continue
    a = np.array(rows) if rows else np.zeros((0, 9))
    names = ("time", "atoms", "Lx", "Ly", "Lz", "sx", "sy", "sz", "sb")
    return {n: a[:, i] for i, n in enumerate(names)}


def _strains(curve, l0):
    ex = 1 - curve["Lx"] / l0[0]
    ey = 1 - curve["Ly"] / l0[1]
    ez = 1 - curve["Lz"] / l0[2]
    ev = 1 - (curve["Lx"] * curve["Ly"] * curve["Lz"]) / (l0[0] * l0[1] * l0[2])
    return ex, ey, ez, ev


def write_curve_csv(path, curve, l0):
    ex, ey, ez, ev = _strains(curve, l0)
    s1 = 0.5 * (curve["sz"] + curve["sb"])
    s3 = 0.5 * (curve["sx"] + curve["sy"])
    cols = {"time": curve["time"], "axial_strain": ez, "lateral_strain": 0.5 * (ex + ey),
            "volumetric_strain": ev, "axial_stress": s1, "lateral_stress": s3,
            "deviatoric_stress": s1 - s3, "stress_x": curve["sx"], "stress_y": curve["sy"],
            "stress_top": curve["sz"], "stress_bottom": curve["sb"], "atoms": curve["atoms"]}
    with open(path, "w") as f:
        f.write(",".join(cols) + "\n")
        for row in zip(*cols.values()):
            f.write(",".join(repr(float(x)) for x in row) + "\n")


def mobilised_angle(s1, s3):
    """Mobilised friction angle (deg) from sin phi = (s1 - s3)/(s1 + s3)."""
    s1, s3 = np.asarray(s1, float), np.asarray(s3, float)
    return np.degrees(np.arcsin(np.clip((s1 - s3) / np.maximum(s1 + s3, 1e-30), -1, 1)))


def triaxial_properties(curve, l0, s3_target, critical_window: float = 0.2) -> dict:
    ex, ey, ez, ev = _strains(curve, l0)
    s1 = 0.5 * (curve["sz"] + curve["sb"])
    s3 = 0.5 * (curve["sx"] + curve["sy"])
    phi = mobilised_angle(s1, s3)
    ipk = int(np.argmax(s1 - s3))
    # servo accuracy on the averaged lateral stresses, after the first 0.5 % of axial strain
    shear = ez > 0.005
    dev_x = np.abs(curve["sx"][shear] / s3_target - 1)
    dev_y = np.abs(curve["sy"][shear] / s3_target - 1)
    dev = np.concatenate([dev_x, dev_y]) if shear.any() else np.array([np.nan])
    dev_mean_lat = np.abs(s3[shear] / s3_target - 1) if shear.any() else np.array([np.nan])
    # critical state: the last `critical_window` of the strain range
    emax = float(ez.max())
    late = ez >= (1 - critical_window) * emax
    half = (s1 - s3) >= 0.0
    win = [i for i in range(ipk + 1) if 0.4 <= (s1[i] - s3[i]) / max(s1[ipk] - s3[ipk], 1e-30) <= 0.6 and half[i]]
    e50 = (s1[win] - s3[win]).mean() / ez[win].mean() if win and ez[win].mean() > 0 else float("nan")
    return {"peak_stress": float(s1[ipk]), "deviatoric_peak": float(s1[ipk] - s3[ipk]),
            "confining_pressure": float(s3[ipk]), "strain_at_peak": float(ez[ipk]),
            "friction_angle_peak": float(phi[ipk]),
            "friction_angle_critical": float(np.mean(phi[late])),
            "volumetric_strain_at_peak": float(ev[ipk]), "volumetric_strain_final": float(ev[-1]),
            "axial_strain_final": emax, "youngs_modulus_secant": float(e50),
            "servo_deviation_max": float(np.max(dev)), "servo_deviation_mean": float(np.mean(dev)),
            "servo_deviation_lateral_mean_max": float(np.max(dev_mean_lat))}


def oedometer_properties(curve, lz0) -> dict:
    ez = 1 - curve["Lz"] / lz0
    sv = 0.5 * (curve["sz"] + curve["sb"])
    sh = 0.5 * (curve["sx"] + curve["sy"])
    late = slice(len(ez) // 2, None)         # past the seating of the top plate
    m = float(np.polyfit(ez[late], sv[late], 1)[0])
    k0 = float(np.polyfit(sv[late], sh[late], 1)[0])
    return {"constrained_modulus": m, "k0": k0, "k0_secant": float(sh[-1] / sv[-1]),
            "axial_stress_final": float(sv[-1]), "lateral_stress_final": float(sh[-1]),
            "axial_strain_final": float(ez[-1])}


# ------------------------------------------------------------------------------------------
# Envelopes
# ------------------------------------------------------------------------------------------
def friction_envelope(s3, s1) -> dict:
    """Mohr-Coulomb fit s1 = N s3 + 2 c sqrt(N), N = (1 + sin phi)/(1 - sin phi): friction
    angle (deg) and cohesion (Pa) of the line through (s3, s1) (``stats.strength``); a single
    point gives the cohesionless angle."""
    s3, s1 = np.asarray(s3, float), np.asarray(s1, float)
    if len(s3) == 1:
        return {"friction_angle": float(mobilised_angle(s1, s3)[0]), "cohesion": 0.0, "n_points": 1}
    fit = mohr_coulomb_triaxial(s3, s1)
    resid = fit["intercept_ucs"] + fit["slope_q"] * s3 - s1
    return {"friction_angle": fit["friction_angle"], "cohesion": float(fit["cohesion"]),
            "n_points": int(len(s3)), "rms_residual": float(np.sqrt(np.mean(resid ** 2)))}
