# Broken-bond bookkeeping, split by mode, with where and when each break happened.
import bisect
import operator
import os

from yade.wrapper import O

# CohFrictMat: the load of every intact bond is sampled (which limit it is closer to) once every
# FULL_SAMPLE_EVERY samples; a bond that was at least NEAR_LIMIT of a limit then is sampled at
# every sample, and so are the other bonds of the spheres of a bond that breaks.  Measured
# against sampling every bond at every sample, both watching one run (workflows/
# crack_bookkeeping.py): 0 of 80 cracks changed mode in a UCS test of 1000 spheres, 0 of 362 in
# a triaxial one at 5 MPa, 13 of 510 in a UCS test of 4000 spheres, for 3.1-3.9x less
# bookkeeping time (without the neighbours: 1 of 80, 1 of 362, about 20 of 510; 20 / 0.3 changed
# 5 of 80, 10 / 0.5 5 of 362).  tests/test_scene_equivalence.py bounds the change.
FULL_SAMPLE_EVERY = 10
NEAR_LIMIT = 0.3
_COHESION_BROKEN = operator.attrgetter("cohesionBroken")
_IS_REAL = operator.attrgetter("isReal")


class CrackCounter:
    """Every bond breakage, by mode, with where and when it happened.

    JCFpm: its Law2 counts cracks by mode (nbTensCracks, nbShearCracks) and, with
    recordCracks, writes each one (iteration, contact point, type 1 tensile / 0 shear) to
    cracks_<Key>.txt in the run directory, from C++ (no Python cost).

    CohFrictMat counts nothing, so the bonds are watched from Python, as cheaply as the law
    allows (YADE 2023.02a, Law2_ScGeom6D_CohFrictPhys_CohesionMoment): a bond that breaks in
    tension is erased at once (its Interaction is no longer real); one that breaks in shear
    becomes cohesionBroken, and is erased in the next step if it is in tension.  So a sample
    asks each intact bond two questions through the Python objects held since bonding
    (``phys.cohesionBroken``, ``interaction.isReal``), with no look-up in the interaction
    container and no force read.  Which limit broke it cannot be told afterwards (a shear
    break under tension vanishes as a tensile one does), so the mode is the limit it was
    closer to (normal tension / normalAdhesion vs shear / (shearAdhesion + compression x tan
    phi)) at its last load sample; the loads are sampled only where a break can be near:
    every FULL_SAMPLE_EVERY-th sample every bond, in between only the bonds that were at
    least NEAR_LIMIT of a limit at the last full sample and the other bonds of the spheres of
    every bond that broke since (a break loads them).  The count of broken bonds at each
    sample, which the post-peak stop reads, is exact; only the mode of a bond that broke
    while far from both limits at its last sample can differ from a sample at every record.
    A bond's position is the contact point estimated from the sphere centres when the break
    is found (x1 + (x2 - x1) R1 / (R1 + R2)) and its iteration is that of the sample that
    found it (at most record_every steps late).  A bond's strengths do not change while it is
    intact, so they are read once.

    Each update() also notes (iteration, index of the curve row recorded next): the axial
    strain of a crack is interpolated in iteration between the curve rows (write())."""

    def __init__(self, ctx):
        self.model = ctx.model
        self.tensile = self.shear = 0
        # (id1, id2) -> [interaction, phys, mode at the last load sample, normalAdhesion,
        #                shearAdhesion, tan phi, geometry, kn, unp, (id1, id2)]
        self.alive = {}
        self.of_body = {}           # body id -> records of its bonds (intact when the list was made)
        self.near = []              # records of the bonds whose load is sampled at every sample
        self.n_samples = 0
        self.events = []            # (iteration, x, y, z, mode)
        self.samples = []           # (iteration, index of the curve row recorded after it)
        if self.model == "cohfrict":
            for i in O.interactions:
                if i.isReal and not i.phys.cohesionBroken:
                    p = i.phys
                    key = (i.id1, i.id2)
                    rec = [i, p, "tensile", p.normalAdhesion, p.shearAdhesion, p.tangensOfFrictionAngle,
                           i.geom, p.kn, p.unp, key]
                    self.alive[key] = rec
                    for b in key:
                        self.of_body.setdefault(b, []).append(rec)
            self._index()
        else:
            self.law = ctx.law
            self.law.Key = "lab"
            self.law.recordCracks = True
            self.file = "cracks_lab.txt"
            if os.path.exists(self.file):
                os.remove(self.file)

    def _index(self):
        """Parallel lists of the intact bonds' keys, interactions and phys objects."""
        self._keys = list(self.alive)
        self._interactions = [rec[0] for rec in self.alive.values()]
        self._phys = [rec[1] for rec in self.alive.values()]

    @property
    def broken(self):
        return self.tensile + self.shear

    def update(self, iteration, n_rows):
        """Sample at `iteration` (the state after that many steps); n_rows curve rows so far."""
        self.samples.append((iteration, n_rows))
        if self.model == "jcfpm":
            self.tensile, self.shear = int(self.law.nbTensCracks), int(self.law.nbShearCracks)
            return
        broken = list(map(_COHESION_BROKEN, self._phys))      # the two questions, asked
        real = list(map(_IS_REAL, self._interactions))         # of every intact bond at C speed
        gone = [k for k in range(len(broken)) if broken[k] or not real[k]]
        self._gone_keys = {k: self._keys[k] for k in gone}
        if gone:
            gone_records = set()
            for k in gone:
                key = self._keys[k]
                rec = self.alive.pop(key)
                gone_records.add(id(rec))
                mode = rec[2]
                if mode == "tensile":
                    self.tensile += 1
                else:
                    self.shear += 1
                b1, b2 = O.bodies[key[0]], O.bodies[key[1]]
                r1, r2 = b1.shape.radius, b2.shape.radius
                x = b1.state.pos + (b2.state.pos - b1.state.pos) * (r1 / (r1 + r2))
                self.events.append((iteration, x[0], x[1], x[2], mode))
            self._index()
        if self.n_samples % FULL_SAMPLE_EVERY == 0:
            self.near = [rec for rec in self.alive.values() if self._sample(rec) >= NEAR_LIMIT]
        else:
            if gone:
                self.near = [rec for rec in self.near if id(rec) not in gone_records]
            for rec in self.near:
                self._sample(rec)
        if gone:        # a break loads the other bonds of its two spheres: watch them from now on
            watched = {id(rec) for rec in self.near}
            for k in gone:
                for b in self._gone_keys[k]:
                    for rec in self.of_body.get(b, ()):
                        if id(rec) not in watched and rec[9] in self.alive:
                            watched.add(id(rec))
                            self._sample(rec)
                            self.near.append(rec)
        self.n_samples += 1

    @staticmethod
    def _sample(rec):
        """Note which limit the bond is closer to; returns how close (load / limit).  The normal
        force of an intact fragile bond is the law's kn (penetrationDepth - unp), > 0 in
        compression (its unp changes only in normal plasticity, which a fragile bond never
        reaches: it breaks)."""
        fn = rec[7] * (rec[6].penetrationDepth - rec[8])
        rt = (-fn / rec[3]) if rec[3] > 0 and fn < 0 else 0.0
        rs = rec[1].shearForce.norm() / max(rec[4] + max(fn, 0.0) * rec[5], 1e-30)
        rec[2] = "tensile" if rt >= rs else "shear"
        return max(rt, rs)

    def jcfpm_events(self):
        if not os.path.exists(self.file):
            return []
        out = []
        with open(self.file) as f:
            for line in f:
                w = line.split()
                if len(w) < 6 or not w[0].lstrip("-").isdigit():
                    continue               # the header line
                out.append((int(w[0]), float(w[2]), float(w[3]), float(w[4]),
                            "tensile" if int(float(w[5])) == 1 else "shear"))
        return out

    def write(self, path, rows):
        """cracks.csv: iteration, x, y, z (m), mode, and the axial strain (or the first column
        of the curve, e.g. shear displacement) at that iteration."""
        events = self.jcfpm_events() if self.model == "jcfpm" else self.events
        col = None
        if rows:
            col = "axial_strain" if "axial_strain" in rows[0] else list(rows[0].keys())[0]
        pts = [(it, rows[k][col]) for it, k in self.samples if k < len(rows)] if col else []
        its = [it for it, _ in pts]

        def at(it):
            if not pts:
                return float("nan")
            k = bisect.bisect_left(its, it)
            if k == 0:
                return pts[0][1]
            if k == len(pts):
                return pts[-1][1]
            (i0, v0), (i1, v1) = pts[k - 1], pts[k]
            return v0 + (v1 - v0) * (it - i0) / max(i1 - i0, 1)

        try:
            with open(path, "w") as f:
                f.write("iteration,x,y,z,mode,%s\n" % (col or "axial_strain"))
                for it, x, y, z, mode in sorted(events, key=lambda e: e[0]):
                    f.write("%d,%r,%r,%r,%s,%r\n" % (it, float(x), float(y), float(z), mode, float(at(it))))
        except Exception as exc:   # the crack log must never cost the run its result
            print("cracks.csv not written: %s" % exc)
