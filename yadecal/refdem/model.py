"""A small reference DEM for cross-checks against YADE (issue 6).

Not a replacement for YADE: a few hundred lines of vectorised numpy that implement the
same bonded-particle model as the ``cohfrict`` scene (``scenes/lab.py``), small enough to
check by hand.  It reads the same cached specimen files, so both engines load the identical
particle set, and it reports the same property names as the YADE lab, in SI units.

What it implements (each item follows YADE 2023.02a where YADE defines it):

* spheres with mass rho 4/3 pi r^3 and inertia 0.4 m r^2; leapfrog (central difference)
  integration ``v += a dt; x += v dt`` with non-viscous Cundall damping
  ``a_i *= 1 - c sign(a_i (v_i + a_i dt/2))`` on every translational and rotational DOF
  (NewtonIntegrator.cundallDamp2nd); time step ``safety * min_i r_i sqrt(rho/E_c)``
  (PWaveTimeStep);
* contact law of Law2_ScGeom6D_CohFrictPhys_CohesionMoment (incremental form):
  ``kn = 2 E_c R1 R2 / (R1 + R2)``, ``ks = kn / stiffness_ratio``;
  normal force ``Fn = kn (un - unp)`` (``un`` the overlap, ``unp`` the stress-free overlap
  of a bond); the shear force is rotated with the contact normal, then incremented by
  ``-ks dus`` with the relative tangential velocity of the contact point (sphere radii as
  lever arms); a bond breaks in tension when ``-Fn > pi sigma_t min(R)^2`` (the contact is
  removed) and in shear when ``|Fs| > pi tau_s min(R)^2 + Fn tan(phi)`` (without the friction
  term with ``cohesion_disables_friction``, as YADE's CohFrictPhys) (it then becomes a
  frictional contact, ``|Fs| <= max(0, Fn tan(phi))``, removed as soon as it goes into
  tension).  Unbonded contacts exist while the spheres overlap, with ``unp = 0``;
* optional rolling resistance (``rolling_stiffness`` > 0): bending moment increment
  ``-kr dtheta_bend`` with ``kr = alphaKr ks R1 R2``, capped at ``etaRoll min(R) |Fn|``;
  twisting likewise (``ktw = alphaKtw ks R1 R2``; as in YADE the twist moment is projected
  away at every step, so it never accumulates);
* bonding as the scene does it (stress-free, complete): every pair whose centre distance is
  at most ``bond_detection_factor (R1 + R2)`` (numerics, default 1.0: the packing's contacts
  only) is bonded with ``unp`` = its overlap at bonding, zero shear force and the strengths
  ``pi sigma_t min(R)^2``, ``pi tau_s min(R)^2`` (times the scatter factor), so no bond is
  lost.  The scene's bonding step, whose motion it undoes, is counted as one step (same
  ``iter`` and ``time`` as YADE's O.iter, O.time);
* frictionless rigid plane walls with ``kn = E_c R`` (Ig2_Box_Sphere_ScGeom gives both radii
  = R); velocity-controlled platens with TriaxialStressController's velocity relaxation
  (``strainDamping`` 0.99); the four lateral walls of the UCS stand 5 mean radii off the
  specimen and are held still, as in the scene (they never touch; the run reports
  ``lateral_wall_force_max``); the axial stress is the top platen's force over the initial
  cross-section (W^2 for a prism, pi D^2 / 4 for a cylinder);
* tests: ``ucs`` (platens, lateral strain from a least-squares strain gauge on the middle
  half, E as the tangent between 40 and 60 % of the intact peak: ``curves.compression_properties``), ``direct_tension`` (glued end
  layers moved apart).  The curve analysis - elastic window, strain gauge, cross-section and
  the post-peak stop rule (stress below stop_fraction x peak once at least
  curves.MIN_BROKEN_BONDS and MIN_BROKEN_FRACTION of the bonds are broken) - is the scene's own code,
  ``yadecal/lab/scenes/curves.py``, imported by both; the strain and step limits follow
  the scene's loops (``compression.py``, ``tension.py`` beside it).

Contact detection: a Verlet list from ``scipy.spatial.cKDTree`` with a skin of 0.2 r_min,
rebuilt once any sphere moved by half the skin.  Bond pairs and live contacts always stay
in the list.  See docs/refdem.md for the cross-check against YADE and the timing (numba
was measured and not needed at these sizes).

>>> res = run("ucs", "specimen.json", {"bond_tensile_strength": 20e6})   # doctest: +SKIP
>>> res["properties"]["peak_stress"]
"""
from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping

import numpy as np
from scipy.spatial import cKDTree

from yadecal.lab.parameters import MATERIAL, validate_conditions, validate_material, validate_numerics
from yadecal.lab.scenes.curves import (Peak, StrainGauge, compression_properties, cross_section_area,
                                       tension_modulus)

AXIS = 1                        # load axis y, as in the YADE scene
STRAIN_DAMPING = 0.99           # TriaxialStressController.strainDamping (2023.02a default)


def _cross(a, b):
    """Row-wise cross product (faster than np.cross for (n, 3) arrays)."""
    return np.stack([a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1],
                     a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2],
                     a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]], axis=1)


def _dot(a, b):
    return np.einsum("ij,ij->i", a, b)


@dataclass
class ContactModel:
    """Micro-parameters of the cohfrict model, in SI units; names and defaults are those of
    yadecal.lab.parameters.MATERIAL (friction angle in degrees)."""
    contact_modulus: float = MATERIAL["contact_modulus"].default
    stiffness_ratio: float = MATERIAL["stiffness_ratio"].default
    friction_angle: float = MATERIAL["friction_angle"].default
    bond_tensile_strength: float = MATERIAL["bond_tensile_strength"].default
    bond_shear_strength: float = MATERIAL["bond_shear_strength"].default
    density: float = MATERIAL["density"].default
    rolling_stiffness: float = MATERIAL["rolling_stiffness"].default
    rolling_strength: float = MATERIAL["rolling_strength"].default
    twisting_stiffness: float = MATERIAL["twisting_stiffness"].default
    twisting_strength: float = MATERIAL["twisting_strength"].default
    unbonded_fraction: float = MATERIAL["unbonded_fraction"].default
    strength_cv: float = MATERIAL["strength_cv"].default
    cohesion_disables_friction: float = MATERIAL["cohesion_disables_friction"].default

    @classmethod
    def from_material(cls, material: Mapping | None = None) -> "ContactModel":
        m = validate_material("cohfrict", material or {})
        return cls(**{k: m[k] for k in cls.__dataclass_fields__ if k in m})

    @property
    def moments(self) -> bool:
        return self.rolling_stiffness > 0


class Assembly:
    """Spheres, their pairs (bonds and contacts), plane walls and clamped particles."""

    def __init__(self, positions, radii, model: ContactModel, damping: float = 0.4,
                 timestep_safety: float = 0.5, bond_detection_factor: float = 1.0,
                 seed: int = 0):
        self.x = np.array(positions, dtype=float).reshape(-1, 3)
        self.r = np.array(radii, dtype=float).ravel()
        self.n = len(self.r)
        self.m = model
        self.damping = float(damping)
        rho, e = model.density, model.contact_modulus
        self.mass = rho * 4.0 / 3.0 * math.pi * self.r ** 3
        self.inertia = 0.4 * self.mass * self.r ** 2
        self.v = np.zeros((self.n, 3))
        self.w = np.zeros((self.n, 3))
        self.dt = float(timestep_safety) * float(np.min(self.r * math.sqrt(rho / e)))
        self.time = 0.0
        self.iter = 0
        self.tan_phi = math.tan(math.radians(model.friction_angle))
        self.cohesion_disables_friction = bool(model.cohesion_disables_friction)
        self.clamped = np.zeros(self.n, bool)     # all DOFs blocked, velocity prescribed
        self.walls: list[Wall] = []
        self.hooks: list = []
        self.broken_tensile = 0
        self.broken_shear = 0
        self.skin = 0.2 * float(self.r.min())
        self._rng = np.random.default_rng(seed)
        self._pairs_empty()
        self._bond(float(bond_detection_factor))

    # -- pair bookkeeping ------------------------------------------------------------------
    def _pairs_empty(self):
        z = np.zeros(0)
        self.I = np.zeros(0, np.int64)
        self.J = np.zeros(0, np.int64)
        self.bonded, self.active = np.zeros(0, bool), np.zeros(0, bool)
        self.unp, self.fn_adh, self.fs_adh = z.copy(), z.copy(), z.copy()
        self.fs, self.mb, self.mt, self.nprev = (np.zeros((0, 3)) for _ in range(4))

    _STATE = ("bonded", "active", "unp", "fn_adh", "fs_adh", "fs", "mb", "mt", "nprev")

    def _set_pairs(self, I, J, keep_state=True):
        """Replace the pair list by (I, J) (I < J), carrying the state of persisting pairs."""
        key_new = I * self.n + J
        order = np.argsort(key_new)
        I, J, key_new = I[order], J[order], key_new[order]
        old = {name: getattr(self, name) for name in self._STATE}
        key_old = self.I * self.n + self.J
        self.I, self.J = I, J
        k = len(I)
        self.bonded, self.active = np.zeros(k, bool), np.zeros(k, bool)
        self.unp, self.fn_adh, self.fs_adh = np.zeros(k), np.zeros(k), np.zeros(k)
        self.fs, self.mb, self.mt, self.nprev = (np.zeros((k, 3)) for _ in range(4))
        if keep_state and len(key_old):
            pos = np.searchsorted(key_new, key_old)
            pos = np.minimum(pos, k - 1)
            hit = key_new[pos] == key_old
            for name in self._STATE:
                getattr(self, name)[pos[hit]] = old[name][hit]
        ri, rj = self.r[I], self.r[J]
        self.kn = 2.0 * self.m.contact_modulus * ri * rj / (ri + rj)
        self.ks = self.kn / self.m.stiffness_ratio
        self.rmin = np.minimum(ri, rj)
        if self.m.moments:
            self.kr = self.m.rolling_stiffness * self.ks * ri * rj
            self.ktw = self.m.twisting_stiffness * self.ks * ri * rj

    def _rebuild(self):
        tree = cKDTree(self.x)
        cand = tree.query_pairs(2.0 * self.r.max() + self.skin, output_type="ndarray")
        if len(cand):
            i, j = cand[:, 0], cand[:, 1]
            gap = np.linalg.norm(self.x[j] - self.x[i], axis=1) - self.r[i] - self.r[j]
            cand = cand[gap < self.skin]
        keep = np.stack([self.I[self.bonded | self.active], self.J[self.bonded | self.active]], axis=1)
        allp = np.unique(np.concatenate([np.sort(cand, axis=1).reshape(-1, 2), keep]), axis=0)
        self._set_pairs(allp[:, 0].astype(np.int64), allp[:, 1].astype(np.int64))
        self.x_ref = self.x.copy()

    def _bond(self, factor: float):
        """scenes/lab.py's bonding step (cohfrict): every pair with |x2 - x1|^2 <= (factor (R1 + R2))^2
        (Ig2_Sphere_Sphere_ScGeom6D's test) becomes a bond at its current overlap (stress-free,
        zero shear force).  The scene computes this step with unbreakable bonds and then puts
        the spheres back, so nothing moves and no bond is lost; it still counts as a step."""
        tree = cKDTree(self.x)
        cand = tree.query_pairs(factor * 2.0 * self.r.max(), output_type="ndarray").reshape(-1, 2)
        i, j = np.sort(cand, axis=1).T
        d = self.x[j] - self.x[i]
        sel = d[:, 0] ** 2 + d[:, 1] ** 2 + d[:, 2] ** 2 <= (factor * (self.r[i] + self.r[j])) ** 2
        self._set_pairs(i[sel].astype(np.int64), j[sel].astype(np.int64), keep_state=False)
        self.bonded[:] = True
        self.active[:] = True
        area = math.pi * self.rmin ** 2          # bond cross-section pi min(R)^2
        self.fn_adh = self.m.bond_tensile_strength * area
        self.fs_adh = self.m.bond_shear_strength * area
        d = self.x[self.J] - self.x[self.I]
        dist = np.linalg.norm(d, axis=1)
        self.nprev = d / dist[:, None]
        self.unp = self.r[self.I] + self.r[self.J] - dist      # stress-free: Fn = 0 at bonding
        self.iter, self.time = 1, self.dt                       # the scene's bonding step
        self.broken_tensile = self.broken_shear = 0
        # scatter and crack density, as the scene applies them after bonding
        if self.m.strength_cv > 0:
            f = np.maximum(0.05, self._rng.normal(1.0, self.m.strength_cv, len(self.I)))
            self.fn_adh, self.fs_adh = self.fn_adh * f, self.fs_adh * f
        if self.m.unbonded_fraction > 0:
            off = self.bonded & (self._rng.random(len(self.I)) < self.m.unbonded_fraction)
            self.bonded[off] = False
            self.fn_adh[off] = self.fs_adh[off] = 0.0
        self.fn_adh[~self.bonded] = 0.0
        self.fs_adh[~self.bonded] = 0.0
        self.n_bonds = int(self.bonded.sum())
        self._rebuild()

    # -- one time step ---------------------------------------------------------------------
    def contact_forces(self):
        """Forces and torques on the spheres from all pairs; updates the pair state."""
        n, dt = self.n, self.dt
        F = np.zeros((n, 3))
        T = np.zeros((n, 3))
        I, J = self.I, self.J
        d = self.x[J] - self.x[I]
        dist = np.sqrt(_dot(d, d))
        nrm = d / dist[:, None]
        un = self.r[I] + self.r[J] - dist
        fresh = ~self.active & (un >= 0.0)
        if fresh.any():                      # a new (unbonded) contact: YADE's isFresh
            self.active |= fresh
            self.unp[fresh] = 0.0
            self.fs[fresh] = self.mb[fresh] = self.mt[fresh] = 0.0
            self.nprev[fresh] = nrm[fresh]
        a = np.nonzero(self.active)[0]
        if len(a) == 0:
            self.forces_on_pairs = (a, np.zeros(0), np.zeros((0, 3)))
            return F, T
        I, J, nrm, un = I[a], J[a], nrm[a], un[a]
        kn, ks = self.kn[a], self.ks[a]
        fn = kn * (un - self.unp[a])
        # tension beyond the normal strength (0 for a broken bond or a plain contact): removed
        gone = -fn > self.fn_adh[a]
        if gone.any():
            g = a[gone]
            self.broken_tensile += int(self.bonded[g].sum())
            self.bonded[g] = self.active[g] = False
            self.unp[g] = self.fn_adh[g] = self.fs_adh[g] = 0.0
            self.fs[g] = self.mb[g] = self.mt[g] = 0.0
            keep = ~gone
            a, I, J, nrm, un, kn, ks, fn = a[keep], I[keep], J[keep], nrm[keep], un[keep], kn[keep], ks[keep], fn[keep]
        w1, w2 = self.w[I], self.w[J]
        npv = self.nprev[a]
        # shear force: rotate with the contact normal (ScGeom::rotate), then increment
        fs = self.fs[a]
        fs = fs - _cross(fs, _cross(npv, nrm))
        twist = (dt * 0.5 * _dot(npv, w1 + w2))[:, None] * npv
        fs = fs - _cross(fs, twist)
        fs = fs - _dot(fs, nrm)[:, None] * nrm
        r1, r2 = self.r[I][:, None], self.r[J][:, None]
        vrel = (self.v[J] + _cross(w2, -r2 * nrm)) - (self.v[I] + _cross(w1, r1 * nrm))
        vrel = vrel - _dot(vrel, nrm)[:, None] * nrm
        fs = fs - ks[:, None] * vrel * dt
        fs_norm = np.sqrt(_dot(fs, fs))
        friction = fn * self.tan_phi
        if self.cohesion_disables_friction:         # YADE: friction only once the bond is gone
            friction = np.where(self.fs_adh[a] > 0, 0.0, friction)
        max_fs = np.maximum(0.0, self.fs_adh[a] + friction)
        slip = fs_norm > max_fs
        if slip.any():
            s = a[slip]
            newly = self.bonded[s]
            if newly.any():
                b = s[newly]
                self.broken_shear += int(len(b))
                self.bonded[b] = False
                self.fn_adh[b] = self.fs_adh[b] = 0.0
            cap = np.where(newly, np.maximum(0.0, fn[slip] * self.tan_phi), max_fs[slip])
            fs[slip] *= (cap / fs_norm[slip])[:, None]
            fn = np.where(slip & (fn < 0), 0.0, fn)
        self.fs[a] = fs
        self.nprev[a] = nrm
        # forces: YADE applies -Fn n - Fs to sphere 1 at the contact point
        f1 = -fn[:, None] * nrm - fs
        arm1 = (r1[:, 0] - 0.5 * un)[:, None] * nrm
        arm2 = -(r2[:, 0] - 0.5 * un)[:, None] * nrm
        t1 = _cross(arm1, f1)
        t2 = -_cross(arm2, f1)
        if self.m.moments:
            rel = w2 - w1
            rel_tw = _dot(nrm, rel)[:, None] * nrm
            mb = self.mb[a]
            mb = mb - _cross(mb, _cross(npv, nrm))
            mb = mb - _cross(mb, twist)
            mb = mb - _dot(mb, nrm)[:, None] * nrm
            mb = mb - self.kr[a][:, None] * (rel - rel_tw) * dt
            mt = self.mt[a]
            mt = mt - _cross(mt, _cross(npv, nrm))
            mt = mt - _cross(mt, twist)
            mt = mt - _dot(mt, nrm)[:, None] * nrm      # as YADE: the twist does not accumulate
            mt = mt - self.ktw[a][:, None] * rel_tw * dt
            afn = np.abs(fn)
            if self.m.rolling_strength >= 0:
                lim = self.m.rolling_strength * self.rmin[a] * afn
                mag = np.sqrt(_dot(mb, mb))
                over = mag > lim
                mb[over] *= (lim[over] / mag[over])[:, None]
            if self.m.twisting_strength >= 0:
                lim = self.m.twisting_strength * self.rmin[a] * afn
                mag = np.sqrt(_dot(mt, mt))
                over = mag > lim
                mt[over] *= (lim[over] / mag[over])[:, None]
            self.mb[a], self.mt[a] = mb, mt
            t1 = t1 - (mb + mt)
            t2 = t2 + (mb + mt)
        for k in range(3):
            F[:, k] = np.bincount(I, f1[:, k], n) - np.bincount(J, f1[:, k], n)
            T[:, k] = np.bincount(I, t1[:, k], n) + np.bincount(J, t2[:, k], n)
        self.forces_on_pairs = (a, fn, fs)
        return F, T

    def wall_forces(self, F):
        for wall in self.walls:
            wall.force = 0.0
            k, s = wall.axis, wall.sign
            pen = self.r - s * (self.x[:, k] - wall.pos)
            c = pen >= 0.0
            if c.any():
                f = self.m.contact_modulus * self.r[c] * pen[c]     # kn = E R, frictionless
                F[c, k] += s * f
                wall.force = -s * float(f.sum())                    # force on the wall along +axis

    def step(self):
        if self.iter and (np.max(np.sum((self.x - self.x_ref) ** 2, axis=1)) > (0.5 * self.skin) ** 2):
            self._rebuild()
        F, T = self.contact_forces()
        self.wall_forces(F)
        self.force = F
        for hook in self.hooks:         # wall control between force computation and motion
            hook()
        dt, c = self.dt, self.damping
        acc = F / self.mass[:, None]
        acc *= 1.0 - c * np.sign(acc * (self.v + 0.5 * dt * acc))
        ang = T / self.inertia[:, None]
        ang *= 1.0 - c * np.sign(ang * (self.w + 0.5 * dt * ang))
        free = ~self.clamped
        self.v[free] += dt * acc[free]
        self.w[free] += dt * ang[free]
        self.x += self.v * dt
        for wall in self.walls:
            wall.pos += wall.vel * dt
        self.time += dt
        self.iter += 1

    def run(self, steps: int):
        for _ in range(int(steps)):
            self.step()

    def extent(self, k):
        return float((self.x[:, k] - self.r).min()), float((self.x[:, k] + self.r).max())


@dataclass
class Wall:
    axis: int
    sign: int           # +1: the wall's normal points to +axis (bottom/left/back walls)
    pos: float
    vel: float = 0.0
    force: float = 0.0              # contact force on the wall along +axis (last step)


# ------------------------------------------------------------------------------------------
# Tests, following scenes/lab.py step by step
# ------------------------------------------------------------------------------------------
def _gauge(asm: Assembly, box_min, box_max) -> StrainGauge:
    """The scene's strain gauge (least-squares homogeneous strain of the middle half)."""
    return StrainGauge(asm.x.tolist(), box_min, box_max, AXIS)


def _gauge_strain(asm: Assembly, gauge: StrainGauge, k: int) -> float:
    return gauge.strain(k, asm.x[gauge.select, k].tolist())


def _ucs(asm: Assembly, spec: dict, cond: dict, numerics: dict, every: int, rows: list) -> dict:
    """scenes/lab.py compression_test() for ``ucs``: platens at the sphere extent driven at the
    strain rate by TriaxialStressController's rule; the four lateral walls 5 mean radii off the
    specimen, held still (stressMask 0, goal 0); sigma1 = top-platen force / initial area."""
    rate = float(cond["strain_rate"])
    stop_fraction = float(cond["stop_fraction"])
    max_strain = float(cond["max_strain"])
    lo = [asm.extent(k)[0] for k in range(3)]
    hi = [asm.extent(k)[1] for k in range(3)]
    off = 5.0 * float(asm.r.mean())
    bottom, top = Wall(AXIS, +1, lo[AXIS]), Wall(AXIS, -1, hi[AXIS])
    lateral = [Wall(k, s, lo[k] - off if s > 0 else hi[k] + off) for k in (0, 2) for s in (1, -1)]
    asm.walls = [bottom, top] + lateral
    area0 = cross_section_area(spec)
    lateral_force_max = 0.0

    def drive():        # TriaxialStressController, strain-controlled: axial rate, lateral rate 0
        nonlocal lateral_force_max
        height = top.pos - bottom.pos
        bottom.vel += (0.5 * rate * height - bottom.vel) * (1 - STRAIN_DAMPING)
        top.vel += (-0.5 * rate * height - top.vel) * (1 - STRAIN_DAMPING)
        lateral_force_max = max(lateral_force_max, *(abs(w.force) for w in lateral))

    asm.hooks = [drive]
    asm.step()
    h0 = top.pos - bottom.pos
    gauge = _gauge(asm, spec["box_min"], spec["box_max"])
    n_max = int(max_strain / rate / asm.dt) + 1
    peak = Peak()
    while asm.iter < n_max + 10:                    # the scene's O.iter < n_max + 10
        asm.run(every)
        ax = -math.log((top.pos - bottom.pos) / h0)
        s1 = top.force / area0
        q = s1                                      # no lateral stress
        lat = 0.5 * (_gauge_strain(asm, gauge, 0) + _gauge_strain(asm, gauge, 2))
        rows.append({"axial_strain": ax, "lateral_strain": lat, "volumetric_strain": ax + 2 * lat,
                     "axial_stress": s1, "lateral_stress": 0.0, "deviatoric_stress": q,
                     "broken_bonds_tensile": asm.broken_tensile, "broken_bonds_shear": asm.broken_shear})
        if not math.isfinite(q):
            raise FloatingPointError("non-finite stress")
        peak.update(q, len(rows) - 1)
        if peak.should_stop(q, stop_fraction, asm.broken_tensile + asm.broken_shear, asm.n_bonds):
            break
        if ax > max_strain:
            break
    return {**compression_properties(rows, asm.n_bonds), "lateral_wall_force_max": lateral_force_max}


def _direct_tension(asm: Assembly, spec: dict, cond: dict, numerics: dict, every: int, rows: list) -> dict:
    rate = float(cond["strain_rate"])
    stop_fraction = float(cond["stop_fraction"])
    box_min, box_max = spec["box_min"], spec["box_max"]
    thick = float(numerics["clamp_thickness_radii"]) * float(asm.r.mean())
    y = asm.x[:, AXIS]
    lo = y - box_min[AXIS] < thick
    hi = box_max[AXIS] - y < thick
    length = box_max[AXIS] - box_min[AXIS]
    v = 0.5 * rate * length
    asm.clamped[lo | hi] = True
    asm.v[lo | hi] = 0.0
    asm.w[lo | hi] = 0.0
    asm.v[lo, AXIS] = -v
    asm.v[hi, AXIS] = v
    area = cross_section_area(spec)
    n_max = int(float(cond["max_strain"]) / rate / asm.dt) + 1
    peak = Peak(floor=0.0)
    while asm.iter < n_max:                    # the scene's O.iter (the bonding step included)
        for _ in range(every):
            asm.step()
        f_top = float(asm.force[hi, AXIS].sum())
        f_bot = float(asm.force[lo, AXIS].sum())
        stress = 0.5 * (f_bot - f_top) / area
        strain = 2 * v * asm.time / length    # the scene's O.time
        rows.append({"axial_strain": strain, "axial_stress": stress,
                     "broken_bonds_tensile": asm.broken_tensile, "broken_bonds_shear": asm.broken_shear})
        if not math.isfinite(stress):
            raise FloatingPointError("non-finite stress")
        peak.update(stress, len(rows) - 1)
        if peak.should_stop(stress, stop_fraction, asm.broken_tensile + asm.broken_shear, asm.n_bonds):
            break
    ipk = peak.index
    return {"tensile_strength": peak.value, "strain_at_peak": rows[ipk]["axial_strain"],
            "youngs_modulus_tension": tension_modulus(rows, ipk, peak.value)}


TESTS = {"ucs": _ucs, "direct_tension": _direct_tension}


def load_specimen(specimen) -> dict:
    if isinstance(specimen, (str, Path)):
        return json.loads(Path(specimen).read_text())
    return dict(specimen)


def run(test: str, specimen, material: Mapping | None = None, conditions: Mapping | None = None,
        numerics: Mapping | None = None, seed: int = 0) -> dict:
    """One virtual test on a specimen (path of a yadecal specimen JSON, or its dict).

    Conditions default as in ``Laboratory.request``; returns ``{"status", "properties",
    "curve" (list of rows), "n_particles", "n_bonds", "timestep", "steps", "wall_time_s"}``
    with the property names of the YADE lab (SI units, compression positive).  Bonding is
    stress-free within ``numerics["bond_detection_factor"]`` (R1 + R2), default 1.0."""
    from yadecal.lab.laboratory import DEFAULT_STRAIN_RATE, TEST_DEFAULTS
    if test not in TESTS:
        raise ValueError(f"reference DEM test {test!r} not implemented; choose one of {', '.join(TESTS)}")
    t0 = time.perf_counter()
    cond = dict(TEST_DEFAULTS.get(test, {}))
    cond.setdefault("strain_rate", DEFAULT_STRAIN_RATE)
    cond.update(conditions or {})
    cond = validate_conditions(test, cond)
    num = validate_numerics(numerics or {})
    spec = load_specimen(specimen)
    s = np.asarray(spec["spheres"], float)
    model = ContactModel.from_material(material)
    asm = Assembly(s[:, :3], s[:, 3], model, damping=num["damping"],
                   timestep_safety=num["timestep_safety"],
                   bond_detection_factor=num["bond_detection_factor"], seed=seed)
    rows: list = []
    every = int(num["record_every"])
    if test == "ucs":
        props = _ucs(asm, spec, cond, num, every, rows)
    else:
        props = _direct_tension(asm, spec, cond, num, every, rows)
    props.update(broken_bonds_tensile=asm.broken_tensile, broken_bonds_shear=asm.broken_shear,
                 porosity=spec.get("porosity"), n_particles=asm.n, n_bonds=asm.n_bonds,
                 mean_radius=float(asm.r.mean()), timestep=asm.dt, steps=asm.iter)
    return {"status": "ok", "properties": props, "curve": rows, "n_particles": asm.n,
            "n_bonds": asm.n_bonds, "timestep": asm.dt, "steps": asm.iter,
            "wall_time_s": time.perf_counter() - t0}


# ------------------------------------------------------------------------------------------
# Regular packings and their closed forms
# ------------------------------------------------------------------------------------------
def fcc_specimen(radius: float, nx: int, ny: int, nz: int) -> dict:
    """A face-centred cubic block of equal spheres touching along <110>, cube axes along
    x, y, z: sites (i, j, k) a/2 with i + j + k even, a = 2 sqrt(2) R.  Same layout as a
    yadecal specimen file (``spheres``, ``box_min``, ``box_max``, ``shape``, ``porosity``)."""
    h = math.sqrt(2.0) * radius                       # a/2: spacing of the (100) layers
    pts = [(i * h + radius, j * h + radius, k * h + radius)
           for i in range(nx) for j in range(ny) for k in range(nz) if (i + j + k) % 2 == 0]
    box_max = [(nx - 1) * h + 2 * radius, (ny - 1) * h + 2 * radius, (nz - 1) * h + 2 * radius]
    vol = box_max[0] * box_max[1] * box_max[2]
    solid = len(pts) * 4.0 / 3.0 * math.pi * radius ** 3
    return {"shape": "prism", "box_min": [0.0, 0.0, 0.0], "box_max": box_max,
            "spheres": [[x, y, z, radius] for x, y, z in pts], "porosity": 1 - solid / vol,
            "n_particles": len(pts), "mean_radius": radius, "lattice": {"type": "fcc", "n": [nx, ny, nz]}}


def sc_specimen(radius: float, nx: int, ny: int, nz: int) -> dict:
    """A simple cubic block of equal touching spheres (spacing 2R), same layout as a specimen file."""
    d = 2.0 * radius
    pts = [(i * d + radius, j * d + radius, k * d + radius)
           for i in range(nx) for j in range(ny) for k in range(nz)]
    box_max = [nx * d, ny * d, nz * d]
    solid = len(pts) * 4.0 / 3.0 * math.pi * radius ** 3
    return {"shape": "prism", "box_min": [0.0, 0.0, 0.0], "box_max": box_max,
            "spheres": [[x, y, z, radius] for x, y, z in pts],
            "porosity": 1 - solid / (box_max[0] * box_max[1] * box_max[2]),
            "n_particles": len(pts), "mean_radius": radius, "lattice": {"type": "sc", "n": [nx, ny, nz]}}


def sc_ucs_between_walls(contact_modulus: float, ny: int) -> dict:
    """Simple cubic lattice loaded along a cube axis between frictionless platens: independent
    columns of ny spheres, each a chain wall - kn_w - sphere - kn - ... - kn_w - wall with
    kn = kn_w = E_c R, so E = E_c ny / (2 (ny + 1)) on the platen strain (E_c / 2 for the
    lattice itself) and nu = 0 (no lateral force, the shear springs are not loaded)."""
    return {"youngs_modulus": contact_modulus * ny / (2.0 * (ny + 1)), "poissons_ratio": 0.0,
            "lattice_youngs_modulus": contact_modulus / 2.0, "lattice_poissons_ratio": 0.0}


def fcc_elastic_constants(contact_modulus: float, stiffness_ratio: float) -> dict:
    """Closed form for an FCC lattice of equal bonded spheres (kn = E_c R, ks = kn/alpha) under
    affine strain (exact: every site is a centre of symmetry), cube axes as loading axes:
    C11 = (E_c/sqrt2)(1 + 1/alpha), C12 = (E_c/(2 sqrt2))(1 - 1/alpha); uniaxial stress along
    a cube axis: E = (C11 - C12)(C11 + 2 C12)/(C11 + C12), nu = C12/(C11 + C12)
    = (alpha - 1)/(3 alpha + 1).  Independent of the sphere size."""
    a = float(stiffness_ratio)
    c11 = contact_modulus / math.sqrt(2.0) * (1 + 1 / a)
    c12 = contact_modulus / (2 * math.sqrt(2.0)) * (1 - 1 / a)
    return {"C11": c11, "C12": c12, "youngs_modulus": (c11 - c12) * (c11 + 2 * c12) / (c11 + c12),
            "poissons_ratio": c12 / (c11 + c12)}


def fcc_ucs_between_walls(contact_modulus: float, stiffness_ratio: float, radius: float,
                          nx: int, ny: int, nz: int) -> dict:
    """What the UCS protocol of the lab (strain from the platen positions, stress = platen force
    over the specimen's extent, lateral strain from the middle half) should measure on
    ``fcc_specimen``: the lattice in series with the sphere-platen contacts (kn = E_c R for
    each sphere of the end layers).  Load per <110> contact crossing a (100) plane:
    f_y = eps 2R (kn (1 - nu) + ks (1 + nu)) / (2 sqrt 2) -- there are (nx-1) nz + nx (nz-1)
    of them (the relative displacement of a contact is eps . (2R n)) -- and the end layers
    hold the sites with j = 0 and j = ny - 1.  Edges of the block are not affine: expect
    agreement to a few per cent, better for larger blocks."""
    c = fcc_elastic_constants(contact_modulus, stiffness_ratio)
    nu = c["poissons_ratio"]
    kn = contact_modulus * radius
    ks = kn / stiffness_ratio
    h = math.sqrt(2.0) * radius
    crossing = (nx - 1) * nz + nx * (nz - 1)
    force_per_strain = crossing * 2 * radius * (kn * (1 - nu) + ks * (1 + nu)) / (2 * math.sqrt(2.0))
    layer = lambda j: sum(1 for i in range(nx) for k in range(nz) if (i + j + k) % 2 == 0)
    wall_compliance = 1 / (layer(0) * kn) + 1 / (layer(ny - 1) * kn)          # per unit force
    lattice_compliance = (ny - 1) * h / force_per_strain                      # per unit force
    height = (ny - 1) * h + 2 * radius
    area = ((nx - 1) * h + 2 * radius) * ((nz - 1) * h + 2 * radius)
    stiffness = 1 / (wall_compliance + lattice_compliance)                    # force / shortening
    e_apparent = stiffness * height / area
    strain_ratio = lattice_compliance / (wall_compliance + lattice_compliance) * height / ((ny - 1) * h)
    return {"youngs_modulus": e_apparent, "poissons_ratio": nu * strain_ratio,
            "lattice_youngs_modulus": c["youngs_modulus"], "lattice_poissons_ratio": nu}


# ------------------------------------------------------------------------------------------
# Two bonded spheres (the analytic check; scenes/two_spheres.py is the YADE twin)
# ------------------------------------------------------------------------------------------
def two_spheres(material: Mapping | None, radii, mode: str, velocity: float, steps: int) -> dict:
    """Sphere 1 at the origin, sphere 2 touching it along +x, both with every DOF blocked;
    sphere 2 moves at ``velocity`` along x (``mode="normal"``) or y (``"shear"``).  Returns
    the same record as scenes/two_spheres.py: per step the displacement of sphere 2, the force
    on it, the normal force (compression positive), the shear force magnitude, bond state."""
    r1, r2 = radii
    asm = Assembly([[0, 0, 0], [r1 + r2, 0, 0]], [r1, r2], ContactModel.from_material(material))
    asm.clamped[:] = True
    k = 0 if mode == "normal" else 1
    asm.v[1, k] = velocity
    x0 = asm.x[1].copy()
    out = {"kn": float(asm.kn[0]), "ks": float(asm.ks[0]), "normal_adhesion": float(asm.fn_adh[0]),
           "shear_adhesion": float(asm.fs_adh[0]), "tan_phi": asm.tan_phi, "dt": asm.dt,
           "displacement": [], "force_x": [], "force_y": [], "fn": [], "fs": [], "bonded": [], "exists": []}
    for _ in range(int(steps)):
        asm.step()
        a, fn, fs = asm.forces_on_pairs
        live = len(a) > 0
        out["displacement"].append(float(asm.x[1, k] - x0[k]))
        out["force_x"].append(float(asm.force[1, 0]))
        out["force_y"].append(float(asm.force[1, 1]))
        out["fn"].append(float(fn[0]) if live else 0.0)
        out["fs"].append(float(np.linalg.norm(fs[0])) if live else 0.0)
        out["bonded"].append(bool(asm.bonded[0]) if len(asm.bonded) else False)
        out["exists"].append(bool(live and asm.active[0]))
    return out
