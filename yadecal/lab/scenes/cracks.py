# Broken-bond bookkeeping, split by mode, with where and when each break happened.
import bisect
import os

from yade.wrapper import O


class CrackCounter:
    """Every bond breakage, by mode, with where and when it happened.

    JCFpm: its Law2 counts cracks by mode (nbTensCracks, nbShearCracks) and, with
    recordCracks, writes each one (iteration, contact point, type 1 tensile / 0 shear) to
    cracks_<Key>.txt in the run directory, from C++ (no Python cost).
    CohFrictMat does not, so intact bonds are sampled every few steps and a bond that breaks is
    classed by which limit it was closer to (normal tension / normalAdhesion vs shear /
    shearAdhesion) at its last sample; its position is the contact point estimated from the
    sphere centres when the break is found (x1 + (x2 - x1) R1 / (R1 + R2)) and its iteration
    is that of the sample that found it (at most record_every steps late).  A bond's strengths
    do not change while it is intact, so they are read once.
    Each update() also notes (iteration, index of the curve row recorded next): the axial
    strain of a crack is interpolated in iteration between the curve rows (write())."""

    def __init__(self, ctx):
        self.model = ctx.model
        self.tensile = self.shear = 0
        self.alive = {}             # (id1, id2) -> [mode at the last sample, normalAdhesion, shearAdhesion, tan phi]
        self.events = []            # (iteration, x, y, z, mode)
        self.samples = []           # (iteration, index of the curve row recorded after it)
        if self.model == "cohfrict":
            for i in O.interactions:
                if i.isReal and not i.phys.cohesionBroken:
                    p = i.phys
                    self.alive[(i.id1, i.id2)] = ["tensile", p.normalAdhesion, p.shearAdhesion,
                                                  p.tangensOfFrictionAngle]
        else:
            self.law = ctx.law
            self.law.Key = "lab"
            self.law.recordCracks = True
            self.file = "cracks_lab.txt"
            if os.path.exists(self.file):
                os.remove(self.file)

    @property
    def broken(self):
        return self.tensile + self.shear

    def update(self, iteration, n_rows):
        """Sample at `iteration` (the state after that many steps); n_rows curve rows so far."""
        self.samples.append((iteration, n_rows))
        if self.model == "jcfpm":
            self.tensile, self.shear = int(self.law.nbTensCracks), int(self.law.nbShearCracks)
            return
        inter = O.interactions
        gone = []
        for key, rec in self.alive.items():
            try:
                i = inter[key[0], key[1]]
            except IndexError:
                i = None
            if i is None or not i.isReal:
                gone.append(key)
                continue
            p = i.phys
            if p.cohesionBroken:
                gone.append(key)
                continue
            fn = p.normalForce.dot(i.geom.normal)  # > 0 compression in YADE's convention
            rt = (-fn / rec[1]) if rec[1] > 0 and fn < 0 else 0.0
            rs = p.shearForce.norm() / max(rec[2] + max(fn, 0.0) * rec[3], 1e-30)
            rec[0] = "tensile" if rt >= rs else "shear"
        for key in gone:
            mode = self.alive.pop(key)[0]
            if mode == "tensile":
                self.tensile += 1
            else:
                self.shear += 1
            b1, b2 = O.bodies[key[0]], O.bodies[key[1]]
            r1, r2 = b1.shape.radius, b2.shape.radius
            x = b1.state.pos + (b2.state.pos - b1.state.pos) * (r1 / (r1 + r2))
            self.events.append((iteration, x[0], x[1], x[2], mode))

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
