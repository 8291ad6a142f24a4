# YADE scene: one virtual laboratory test on a bonded-particle specimen.
#
# Run by yadecal as   yade -n -x -j1 scenes/lab.py RUN.json
# RUN.json (written by yadecal.lab.engines.yade) holds, as data, never as code:
#   model       "cohfrict" | "jcfpm"
#   material    micro-parameters in SI units (see yadecal/parameters.py for meaning and ranges)
#   test        ucs | triaxial_compression | triaxial_extension | uniaxial_strain |
#               direct_tension | brazilian | direct_shear
#   conditions  confining_pressure (Pa), strain_rate (1/s), stop_fraction, max_strain, ...
#   specimen    path of a specimen JSON (spheres [x, y, z, r], box_min, box_max, shape)
#   numerics    timestep_safety, damping, record_every, seed (for the random choices here)
#   out_dir     where result.json and curve.csv go
# The load axis is y (YADE's TriaxialStressController convention: bottom/top walls are y).
# Stresses and strains are reported compression-positive (rock mechanics convention).
import json
import math
import random
import sys
import time

from yade.wrapper import (O, CohFrictMat, JCFpmMat, ForceResetter, InsertionSortCollider,
                          Bo1_Sphere_Aabb, Bo1_Box_Aabb, InteractionLoop,
                          Ig2_Sphere_Sphere_ScGeom6D, Ig2_Box_Sphere_ScGeom6D,
                          Ig2_Sphere_Sphere_ScGeom, Ig2_Box_Sphere_ScGeom,
                          Ip2_CohFrictMat_CohFrictMat_CohFrictPhys,
                          Law2_ScGeom6D_CohFrictPhys_CohesionMoment,
                          Ip2_JCFpmMat_JCFpmMat_JCFpmPhys,
                          Law2_ScGeom_JCFpmPhys_JointedCohesiveFrictionalPM,
                          NewtonIntegrator, TriaxialStressController, PyRunner, JCFpmState)
from yade.utils import sphere, box, aabbWalls, PWaveTimeStep
from yade.minieigenHP import Vector3

RUN = json.load(open(sys.argv[1]))
MODEL = RUN["model"]
MAT = RUN["material"]
TEST = RUN["test"]
COND = RUN.get("conditions", {})
NUM = RUN.get("numerics", {})
OUT = RUN["out_dir"]
SPEC = json.load(open(RUN["specimen"]))
rng = random.Random(int(NUM.get("seed", 0)))
t_start = time.time()
AXIS = 1  # load axis y


# --------------------------------------------------------------------------------------------
# Materials and contact laws: the only model-specific part of the scene.
# bond_tensile_strength and bond_shear_strength are stresses on the bond cross-section
# pi * min(R1, R2)^2 in both models (CohFrictMat uses min(R)^2 without pi, so it gets x pi).
# --------------------------------------------------------------------------------------------
def cohfrict_materials():
    moments = MAT.get("rolling_stiffness", 0.0) > 0
    grains = CohFrictMat(
        young=MAT["contact_modulus"], poisson=1.0 / MAT["stiffness_ratio"],
        frictionAngle=math.radians(MAT["friction_angle"]), density=MAT["density"],
        isCohesive=True, normalCohesion=math.pi * MAT["bond_tensile_strength"],
        shearCohesion=math.pi * MAT["bond_shear_strength"],
        momentRotationLaw=moments, alphaKr=MAT.get("rolling_stiffness", 0.0),
        alphaKtw=MAT.get("twisting_stiffness", 0.0),
        etaRoll=MAT.get("rolling_strength", -1.0) if moments else -1.0,
        etaTwist=MAT.get("twisting_strength", -1.0) if moments else -1.0,
        label="grains")
    walls = CohFrictMat(young=MAT["contact_modulus"], poisson=1.0 / MAT["stiffness_ratio"],
                        frictionAngle=0.0, density=0.0, isCohesive=False, label="walls")
    return grains, walls


def jcfpm_materials():
    grains = JCFpmMat(
        young=MAT["contact_modulus"], poisson=1.0 / MAT["stiffness_ratio"],
        frictionAngle=math.radians(MAT["friction_angle"]), density=MAT["density"],
        tensileStrength=MAT["bond_tensile_strength"], cohesion=MAT["bond_shear_strength"],
        residualFrictionAngle=math.radians(MAT.get("residual_friction_angle", MAT["friction_angle"])),
        jointNormalStiffness=MAT.get("joint_normal_stiffness", 0.0),
        jointShearStiffness=MAT.get("joint_shear_stiffness", 0.0),
        jointFrictionAngle=math.radians(MAT.get("joint_friction_angle", 0.0)),
        jointDilationAngle=math.radians(MAT.get("joint_dilation_angle", 0.0)),
        jointCohesion=MAT.get("joint_cohesion", 0.0),
        jointTensileStrength=MAT.get("joint_tensile_strength", 0.0),
        type=1, label="grains")
    walls = JCFpmMat(young=MAT["contact_modulus"], poisson=1.0 / MAT["stiffness_ratio"],
                     frictionAngle=0.0, density=0.0, type=0, label="walls")
    return grains, walls


def engines(detection_factor):
    if MODEL == "cohfrict":
        moments = MAT.get("rolling_stiffness", 0.0) > 0
        law = Law2_ScGeom6D_CohFrictPhys_CohesionMoment(
            label="law", useIncrementalForm=True, always_use_moment_law=moments)
        loop = InteractionLoop(
            [Ig2_Sphere_Sphere_ScGeom6D(interactionDetectionFactor=detection_factor, label="ig2"),
             Ig2_Box_Sphere_ScGeom6D()],
            [Ip2_CohFrictMat_CohFrictMat_CohFrictPhys(setCohesionNow=True, setCohesionOnNewContacts=False,
                                                      label="ip2")],
            [law])
    else:
        law = Law2_ScGeom_JCFpmPhys_JointedCohesiveFrictionalPM(
            label="law", smoothJoint=bool(RUN.get("joint")), neverErase=True)
        loop = InteractionLoop(
            [Ig2_Sphere_Sphere_ScGeom(interactionDetectionFactor=detection_factor, label="ig2"),
             Ig2_Box_Sphere_ScGeom()],
            [Ip2_JCFpmMat_JCFpmMat_JCFpmPhys(cohesiveTresholdIteration=1, label="ip2")],
            [law])
    return [ForceResetter(),
            InsertionSortCollider([Bo1_Sphere_Aabb(aabbEnlargeFactor=detection_factor, label="bo1"),
                                   Bo1_Box_Aabb()], verletDist=-0.1),
            loop]


# --------------------------------------------------------------------------------------------
# Specimen, joint plane and bonds
# --------------------------------------------------------------------------------------------
grains_mat, walls_mat = cohfrict_materials() if MODEL == "cohfrict" else jcfpm_materials()
O.materials.append(grains_mat)
O.materials.append(walls_mat)
sphere_ids = []
for x, y, z, r in SPEC["spheres"]:
    b = sphere((x, y, z), r, material=grains_mat)
    if MODEL == "jcfpm":
        b.state = JCFpmState()
        b.state.pos = Vector3(x, y, z)
        b.state.mass = grains_mat.density * 4.0 / 3.0 * math.pi * r ** 3
        b.state.inertia = Vector3(1, 1, 1) * 0.4 * b.state.mass * r * r
    sphere_ids.append(O.bodies.append(b))
radii = [r for _, _, _, r in SPEC["spheres"]]
r_mean = sum(radii) / len(radii)
box_min, box_max = SPEC["box_min"], SPEC["box_max"]
dims = [box_max[i] - box_min[i] for i in range(3)]


def joint_normal(joint):
    """Unit normal of a joint given as {"normal": [x, y, z]} (scene axes) or {"dip", "dip_direction"}
    (deg; dip measured from the specimen end faces, the x-z plane; load axis y)."""
    if joint.get("normal") is not None:
        nrm = Vector3(*[float(v) for v in joint["normal"]])
        return nrm / nrm.norm()
    dip, ddir = math.radians(joint["dip"]), math.radians(joint.get("dip_direction", 0.0))
    return Vector3(math.sin(dip) * math.cos(ddir), math.cos(dip), math.sin(dip) * math.sin(ddir))


JOINT_REACH = 1.3   # pairs closer than this x (R1 + R2) that straddle a joint are joint contacts


def mark_joints(joints):
    """Smooth-joint logic (JCFpm).  Each joint is a plane ({normal or dip/dip_direction,
    centre (default: the specimen centre; old key "position"), radius None}) or a finite disc
    (radius in m).  JCFpm makes a contact a joint contact when its two spheres carry opposite
    normals of one joint, so both spheres of every candidate contact (centre distance below
    JOINT_REACH x (R1 + R2), at least the bonding range: near neighbours that come into
    contact across the joint while it slides must meet it as a joint too) whose segment
    crosses the plane - inside the disc for a finite joint - are marked, each with the normal
    oriented from the plane towards it, in its next free slot jointNormal1..3.  (Marking only
    the spheres the plane cuts would leave bonded contacts across the joint.)  Marked spheres
    on one side share the normal, so their mutual contacts stay ordinary bonds.
    A sphere already carrying a (nearly) parallel normal keeps it (JCFpm could not tell the two
    joints apart: |n1 x n2| < 0.1); one on more than 3 joints keeps the first 3 (counted).
    Returns per-joint counts of marked spheres, candidate joint contacts and the overflows."""
    import numpy as np
    centre0 = [0.5 * (box_min[i] + box_max[i]) for i in range(3)]
    counts, pairs_per_joint, overflow, skipped_parallel = [], [], 0, 0
    reach = max(JOINT_REACH, float(NUM.get("bond_detection_factor", 1.0)))
    P = np.array([[O.bodies[i].state.pos[k] for k in range(3)] for i in sphere_ids])
    R = np.array([O.bodies[i].shape.radius for i in sphere_ids])
    ii, jj = [], []
    for k in range(len(sphere_ids)):              # candidate contacts, one row at a time
        dist = np.linalg.norm(P[k + 1:] - P[k], axis=1)
        near = np.nonzero(dist < reach * (R[k] + R[k + 1:]))[0] + k + 1
        ii.extend([k] * len(near))
        jj.extend(near.tolist())
    ii, jj = np.array(ii, dtype=int), np.array(jj, dtype=int)

    def mark(k, side):
        nonlocal overflow, skipped_parallel
        st = O.bodies[sphere_ids[k]].state
        slots = [st.jointNormal1, st.jointNormal2, st.jointNormal3][:int(st.joint)] if st.onJoint else []
        if any(v.cross(side).norm() < 0.1 for v in slots):
            skipped_parallel += int(all(v.dot(side) < 0 for v in slots if v.cross(side).norm() < 0.1))
            return 0
        if len(slots) >= 3:
            overflow += 1
            return 0
        st.onJoint = True
        st.joint = len(slots) + 1
        if st.joint == 1:
            st.jointNormal1 = side
        elif st.joint == 2:
            st.jointNormal2 = side
        else:
            st.jointNormal3 = side
        return 1

    for joint in joints:
        nrm = joint_normal(joint)
        n = np.array([nrm[0], nrm[1], nrm[2]])
        c = np.array([float(v) for v in (joint.get("centre") or joint.get("position") or centre0)])
        radius = joint.get("radius")
        d = (P - c).dot(n)
        cross = np.nonzero(d[ii] * d[jj] < 0)[0] if len(ii) else np.array([], dtype=int)
        if radius is not None and len(cross):
            t = d[ii[cross]] / (d[ii[cross]] - d[jj[cross]])
            x = P[ii[cross]] + (P[jj[cross]] - P[ii[cross]]) * t[:, None]
            cross = cross[np.linalg.norm(x - c, axis=1) <= float(radius)]
        ks = np.unique(np.concatenate([ii[cross], jj[cross]])) if len(cross) else []
        n_marked = 0
        for k in ks:
            n_marked += mark(int(k), nrm if d[k] >= 0 else -nrm)
        counts.append(n_marked)
        pairs_per_joint.append(int(len(cross)))
    return {"spheres_marked_per_joint": counts, "joint_contact_candidates_per_joint": pairs_per_joint,
            "spheres_on_joint": sum(1 for i in sphere_ids if O.bodies[i].state.onJoint),
            "spheres_over_3_joints": overflow, "parallel_markings_skipped": skipped_parallel,
            "candidate_contacts": int(len(ii))}


def mark_joint(joint):
    """The single-plane form (joint_dip / joint_dip_direction); kept for old run files."""
    return mark_joints([joint])


JOINTS = RUN.get("joint") or []
if isinstance(JOINTS, dict):
    JOINTS = [JOINTS]
if JOINTS and MODEL == "jcfpm":
    JOINT_INFO = mark_joints(JOINTS)
    JOINT_INFO["joints"] = len(JOINTS)
    json.dump(JOINT_INFO, open(OUT + "/joints.json", "w"), indent=1)

O.engines = engines(float(NUM.get("bond_detection_factor", 1.0))) + [
    NewtonIntegrator(damping=float(NUM.get("damping", 0.4)), label="newton")]
O.dt = float(NUM.get("timestep_safety", 0.5)) * PWaveTimeStep()
# Bonding step: every pair within the enlarged detection range gets a bond.  CohFrictMat bonds
# start at zero equilibrium overlap, so a bond across a gap is in tension during this step;
# with its real strength it would break at once.  The bonds are therefore created unbreakable,
# then made stress-free and given their strengths below.
if MODEL == "cohfrict":
    grains_mat.normalCohesion = grains_mat.shearCohesion = 1e30
positions = {i: Vector3(O.bodies[i].state.pos) for i in sphere_ids}
O.step()
for i in sphere_ids:      # undo the bonding step's motion: the bonds' geometry is that of the packing
    O.bodies[i].state.pos = positions[i]
    O.bodies[i].state.vel = Vector3(0, 0, 0)
    O.bodies[i].state.angVel = Vector3(0, 0, 0)
bo1.aabbEnlargeFactor = 1.0
ig2.interactionDetectionFactor = 1.0

bonds = [i for i in O.interactions if i.isReal]
cv = float(MAT.get("strength_cv", 0.0))
unbonded = float(MAT.get("unbonded_fraction", 0.0))
for i in bonds:
    p = i.phys
    factor = max(0.05, rng.gauss(1.0, cv)) if cv > 0 else 1.0
    leave_unbonded = unbonded > 0 and rng.random() < unbonded
    if MODEL == "cohfrict":
        p.unp = i.geom.penetrationDepth  # stress-free bond at its current separation
        p.shearForce = Vector3(0, 0, 0)
        if leave_unbonded:
            p.cohesionBroken, p.normalAdhesion, p.shearAdhesion = True, 0.0, 0.0
        else:
            area = math.pi * min(O.bodies[i.id1].shape.radius, O.bodies[i.id2].shape.radius) ** 2
            p.normalAdhesion = MAT["bond_tensile_strength"] * area * factor
            p.shearAdhesion = MAT["bond_shear_strength"] * area * factor
    else:
        if leave_unbonded and not p.isOnJoint:
            p.isCohesive, p.FnMax, p.FsMax = False, 0.0, 0.0
        elif p.isCohesive:
            p.FnMax *= factor
            p.FsMax *= factor
N_BONDS = sum(1 for i in bonds if (not i.phys.cohesionBroken if MODEL == "cohfrict" else i.phys.isCohesive))
if MODEL == "cohfrict":
    grains_mat.normalCohesion = math.pi * MAT["bond_tensile_strength"]
    grains_mat.shearCohesion = math.pi * MAT["bond_shear_strength"]


# --------------------------------------------------------------------------------------------
# Broken-bond bookkeeping, split by mode
# --------------------------------------------------------------------------------------------
class CrackCounter:
    """Every bond breakage, by mode, with where and when it happened.

    JCFpm: its Law2 counts cracks by mode (nbTensCracks, nbShearCracks) and, with
    recordCracks, writes each one (iteration, contact point, type 1 tensile / 0 shear) to
    cracks_<Key>.txt in the run directory, from C++ (no Python cost).
    CohFrictMat does not, so intact bonds are sampled every few steps and a bond that breaks is
    classed by which limit it was closer to (normal tension / normalAdhesion vs shear /
    shearAdhesion) at its last sample; its position is the contact point estimated from the
    sphere centres when the break is found (x1 + (x2 - x1) R1 / (R1 + R2)) and its iteration
    is that of the sample that found it (at most record_every steps late).
    Each update() also notes (iteration, index of the curve row recorded next): the axial
    strain of a crack is interpolated in iteration between the curve rows (write())."""

    def __init__(self):
        self.tensile = self.shear = 0
        self.alive = {}
        self.events = []            # (iteration, x, y, z, mode)
        self.samples = []           # (iteration, index of the curve row recorded after it)
        if MODEL == "cohfrict":
            for i in O.interactions:
                if i.isReal and not i.phys.cohesionBroken:
                    self.alive[(i.id1, i.id2)] = "tensile"
        else:
            law.Key = "lab"
            law.recordCracks = True
            self.file = "cracks_lab.txt"
            import os
            if os.path.exists(self.file):
                os.remove(self.file)

    def update(self):
        self.samples.append((O.iter, len(ROWS)))
        if MODEL == "jcfpm":
            self.tensile, self.shear = int(law.nbTensCracks), int(law.nbShearCracks)
            return
        for key in list(self.alive):
            i = O.interactions[key[0], key[1]] if O.interactions.has(key[0], key[1]) else None
            if i is None or not i.isReal or i.phys.cohesionBroken:
                mode = self.alive.pop(key)
                if mode == "tensile":
                    self.tensile += 1
                else:
                    self.shear += 1
                b1, b2 = O.bodies[key[0]], O.bodies[key[1]]
                r1, r2 = b1.shape.radius, b2.shape.radius
                x = b1.state.pos + (b2.state.pos - b1.state.pos) * (r1 / (r1 + r2))
                self.events.append((O.iter, x[0], x[1], x[2], mode))
                continue
            p = i.phys
            fn = p.normalForce.dot(i.geom.normal)  # > 0 compression in YADE's convention
            rt = (-fn / p.normalAdhesion) if p.normalAdhesion > 0 and fn < 0 else 0.0
            rs = p.shearForce.norm() / max(p.shearAdhesion + max(fn, 0.0) * p.tangensOfFrictionAngle, 1e-30)
            self.alive[key] = "tensile" if rt >= rs else "shear"

    def jcfpm_events(self):
        import os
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

    def write(self, path):
        """cracks.csv: iteration, x, y, z (m), mode, and the axial strain (or the first column
        of the curve, e.g. shear displacement) at that iteration."""
        events = self.jcfpm_events() if MODEL == "jcfpm" else self.events
        col = None
        if ROWS:
            col = "axial_strain" if "axial_strain" in ROWS[0] else list(ROWS[0].keys())[0]
        pts = [(it, ROWS[k][col]) for it, k in self.samples if k < len(ROWS)] if col else []
        its = [it for it, _ in pts]

        def at(it):
            import bisect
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


cracks = CrackCounter()
ROWS = []


def finish(status, properties, message=""):
    try:
        cracks.update()
    except Exception as exc:      # the bookkeeping must never cost the run its result file
        status, message = "failed", message or "crack bookkeeping failed: %s" % exc
    cracks.write(OUT + "/cracks.csv")
    properties.update({"broken_bonds_tensile": cracks.tensile, "broken_bonds_shear": cracks.shear,
                       "porosity": SPEC.get("porosity")})
    cols = list(ROWS[0].keys()) if ROWS else []
    with open(OUT + "/curve.csv", "w") as f:
        f.write(",".join(cols) + "\n")
        for r in ROWS:
            f.write(",".join(repr(float(r[c])) for c in cols) + "\n")
    bad = [k for k, v in properties.items() if isinstance(v, float) and not math.isfinite(v)]
    if bad and status == "ok":
        status, message = "failed", "non-finite result for " + ", ".join(bad)
    json.dump({"status": status, "message": message, "properties": properties, "test": TEST,
               "model": MODEL, "n_particles": len(sphere_ids), "n_bonds": N_BONDS,
               "mean_radius": r_mean, "timestep": O.dt, "steps": O.iter,
               "dem_time_s": time.time() - t_start}, open(OUT + "/result.json", "w"), indent=1)
    print("LAB_DONE status=%s" % status)


def record(**row):
    row["broken_bonds_tensile"], row["broken_bonds_shear"] = cracks.tensile, cracks.shear
    ROWS.append(row)
    for v in row.values():
        if not math.isfinite(v):
            raise FloatingPointError("non-finite value in the recorded curve")


def failed_enough():
    """Post-peak stop is allowed only once the specimen has really started to fail (some
    bonds broken), not during the seating of the platens."""
    return cracks.tensile + cracks.shear >= max(5, 0.01 * N_BONDS)


def steps_for(strain, rate):
    return int(abs(strain) / max(abs(rate), 1e-30) / O.dt) + 1


# --------------------------------------------------------------------------------------------
# Elastic constants from a curve: tangent at 50 % of peak and secant, Poisson's ratio.
# --------------------------------------------------------------------------------------------
def slope(xs, ys):
    n = len(xs)
    if n < 2:
        return float("nan")
    mx, my = sum(xs) / n, sum(ys) / n
    sxx = sum((x - mx) ** 2 for x in xs)
    return sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sxx if sxx > 0 else float("nan")


def elastic_properties(ipk):
    """Young's modulus and Poisson's ratio from the pre-peak curve (deviatoric stress q)."""
    pre = ROWS[:ipk + 1]
    qpk = pre[-1]["deviatoric_stress"]
    window = [r for r in pre if 0.4 * qpk <= r["deviatoric_stress"] <= 0.6 * qpk]
    if len(window) < 3:
        window = pre[max(0, len(pre) // 2 - 2): len(pre) // 2 + 2]
    e_tan = slope([r["axial_strain"] for r in window], [r["deviatoric_stress"] for r in window])
    nu = -slope([r["axial_strain"] for r in window], [r["lateral_strain"] for r in window])
    half = min(pre, key=lambda r: abs(r["deviatoric_stress"] - 0.5 * qpk))
    e_sec = half["deviatoric_stress"] / half["axial_strain"] if half["axial_strain"] > 0 else float("nan")
    return e_tan, e_sec, nu


# --------------------------------------------------------------------------------------------
# Tests
# --------------------------------------------------------------------------------------------
def walled_test(confining):
    """Compression-family tests in six rigid frictionless walls (TriaxialStressController).
    Isotropic confinement first (slow walls so that bonds survive), then loading."""
    # Walls just touching the outermost spheres: the compaction overlaps with the walls would
    # otherwise load the stiff specimen before the test starts.
    lo = Vector3(*[min(O.bodies[i].state.pos[k] - O.bodies[i].shape.radius for i in sphere_ids) for k in range(3)])
    hi = Vector3(*[max(O.bodies[i].state.pos[k] + O.bodies[i].shape.radius for i in sphere_ids) for k in range(3)])
    if TEST == "ucs":
        # Unconfined: the lateral walls stand off and never touch (a zero-stress servo still
        # holds protruding spheres); the axial stress is then the platen force / initial area.
        for k in (0, 2):
            lo[k] -= 5 * r_mean
            hi[k] += 5 * r_mean
    walls = O.bodies.append(aabbWalls([lo, hi], thickness=0, material=walls_mat))
    triax = TriaxialStressController(thickness=0, internalCompaction=False, stressMask=7,
                                     max_vel=float(NUM.get("confining_wall_velocity", 0.005)),
                                     computeStressStrainInterval=10, label="triax")
    (triax.wall_left_id, triax.wall_right_id, triax.wall_bottom_id, triax.wall_top_id,
     triax.wall_back_id, triax.wall_front_id) = walls
    O.engines = O.engines[:-1] + [triax, O.engines[-1]]
    if confining > 0:
        triax.goal1 = triax.goal2 = triax.goal3 = -confining
        for _ in range(200):
            O.run(200, True)
            if abs(triax.meanStress + confining) < 0.01 * confining:
                break
    else:
        triax.goal1 = triax.goal2 = triax.goal3 = 0.0
    return triax, walls


class StrainGauge:
    """Homogeneous strain of the middle half of the specimen along one axis, fitted by least
    squares to the particle displacements (a strain gauge that does not need walls in
    contact: the lateral walls of a UCS test stand off the specimen)."""

    def __init__(self):
        y0, y1 = box_min[AXIS] + 0.25 * dims[AXIS], box_max[AXIS] - 0.25 * dims[AXIS]
        self.ids = [i for i in sphere_ids if y0 < O.bodies[i].state.pos[AXIS] < y1]
        self.ref = {i: Vector3(O.bodies[i].state.pos) for i in self.ids}
        self.mean = [sum(self.ref[i][k] for i in self.ids) / len(self.ids) for k in range(3)]

    def strain(self, k):
        """Compression-positive normal strain along axis k."""
        num = den = 0.0
        for i in self.ids:
            x = self.ref[i][k] - self.mean[k]
            num += (O.bodies[i].state.pos[k] - self.ref[i][k]) * x
            den += x * x
        return -num / den


def compression_test():
    """ucs, triaxial_compression, triaxial_extension (sigma1 = sigma2 > sigma3), uniaxial_strain."""
    p = float(COND.get("confining_pressure", 0.0)) if TEST != "ucs" else 0.0
    rate = float(COND.get("strain_rate", 0.1))
    stop_fraction = float(COND.get("stop_fraction", 0.8))
    max_strain = float(COND.get("max_strain", 0.03 if TEST != "uniaxial_strain" else 0.002))
    triax, walls = walled_test(p)
    triax.max_vel = float(NUM.get("loading_wall_velocity", 1.0))
    area0 = cross_section_area()
    if TEST in ("uniaxial_strain", "ucs"):
        triax.stressMask = 0                      # every wall strain-controlled
        triax.goal1 = triax.goal3 = 0.0           # lateral walls held still
        triax.goal2 = -rate
    elif TEST == "triaxial_extension":
        triax.stressMask = 2                      # axial stress held at the confining pressure
        triax.goal2 = -p
        triax.goal1 = triax.goal3 = -rate         # both lateral axes compressed
    else:
        triax.stressMask = 5                      # lateral stresses (x, z) servo-controlled
        triax.goal1 = triax.goal3 = -p
        triax.goal2 = -rate
    O.run(1, True)
    s0 = [triax.strain[k] for k in range(3)]
    gauge = StrainGauge()
    every = int(NUM.get("record_every", 100))
    major = 0 if TEST == "triaxial_extension" else AXIS   # the axis being driven
    peak, ipk, n_max = -1e300, 0, steps_for(max_strain, rate)
    while O.iter < n_max + 10:
        O.run(every, True)
        cracks.update()
        e = [-(triax.strain[k] - s0[k]) for k in range(3)]   # compression positive, from walls
        if TEST in ("ucs", "triaxial_compression"):
            e[0], e[2] = gauge.strain(0), gauge.strain(2)     # lateral: from the particles
        s = [-triax.stress(2 * k + 1)[k] for k in range(3)]  # walls 1, 3, 5: right, top, front
        if TEST == "ucs":
            s = [0.0, O.forces.f(walls[3])[AXIS] / area0, 0.0]
        if TEST == "triaxial_extension":
            ax, lat = 0.5 * (e[0] + e[2]), e[1]
            s1, s3 = 0.5 * (s[0] + s[2]), s[1]
        else:
            ax, lat = e[1], 0.5 * (e[0] + e[2])
            s1, s3 = s[1], 0.5 * (s[0] + s[2])
        record(axial_strain=ax, lateral_strain=lat, volumetric_strain=e[0] + e[1] + e[2],
               axial_stress=s1, lateral_stress=s3, deviatoric_stress=s1 - s3)
        q = s1 - s3
        if q > peak:
            peak, ipk = q, len(ROWS) - 1
        if TEST != "uniaxial_strain" and q < stop_fraction * peak and failed_enough():
            break
        if ax > max_strain:
            break
    props = {}
    if TEST == "uniaxial_strain":
        late = ROWS[len(ROWS) // 2:]       # the second half: past the seating of the walls
        xs = [r["axial_strain"] for r in late]
        m = slope(xs, [r["axial_stress"] for r in late])           # lambda + 2G
        lam = slope(xs, [r["lateral_stress"] for r in late])       # lambda
        g = 0.5 * (m - lam)
        props.update(constrained_modulus=m, youngs_modulus=g * (3 * lam + 2 * g) / (lam + g),
                     poissons_ratio=lam / (2 * (lam + g)), lame_lambda=lam, shear_modulus=g)
    else:
        e_tan, e_sec, nu = elastic_properties(ipk)
        props.update(peak_stress=ROWS[ipk]["axial_stress"], deviatoric_peak=peak,
                     youngs_modulus=e_tan, youngs_modulus_secant=e_sec, poissons_ratio=nu,
                     strain_at_peak=ROWS[ipk]["axial_strain"],
                     confining_pressure=ROWS[ipk]["lateral_stress"])
        if TEST == "triaxial_extension":
            props["confining_pressure"] = ROWS[ipk]["lateral_stress"]
    return props


def clamp_layers(thickness):
    """Spheres within `thickness` of the bottom and top ends: rigid clamps (glued platens)."""
    lo = [i for i in sphere_ids if O.bodies[i].state.pos[AXIS] - box_min[AXIS] < thickness]
    hi = [i for i in sphere_ids if box_max[AXIS] - O.bodies[i].state.pos[AXIS] < thickness]
    for i in lo + hi:
        O.bodies[i].state.blockedDOFs = "xyzXYZ"
        O.bodies[i].state.vel = Vector3(0, 0, 0)
    return lo, hi


def cross_section_area():
    shape = SPEC.get("shape", "prism")
    if shape == "cylinder":
        return math.pi * (0.5 * dims[0]) ** 2
    return dims[0] * dims[2]


def direct_tension_test():
    rate = float(COND.get("strain_rate", 0.1))
    stop_fraction = float(COND.get("stop_fraction", 0.5))
    lo, hi = clamp_layers(float(NUM.get("clamp_thickness_radii", 3.0)) * r_mean)
    length = dims[AXIS]
    v = 0.5 * rate * length
    for i in lo:
        O.bodies[i].state.vel = Vector3(0, -v, 0)
    for i in hi:
        O.bodies[i].state.vel = Vector3(0, v, 0)
    area = cross_section_area()
    every = int(NUM.get("record_every", 100))
    peak, ipk, n_max = 0.0, 0, steps_for(float(COND.get("max_strain", 0.01)), rate)
    while O.iter < n_max:
        O.run(every, True)
        cracks.update()
        f_top = sum(O.forces.f(i)[AXIS] for i in hi)
        f_bot = sum(O.forces.f(i)[AXIS] for i in lo)
        stress = 0.5 * (f_bot - f_top) / area          # tension positive here
        strain = 2 * v * O.time / length
        record(axial_strain=strain, axial_stress=stress)
        if stress > peak:
            peak, ipk = stress, len(ROWS) - 1
        if peak > 0 and stress < stop_fraction * peak and failed_enough():
            break
    e = slope([r["axial_strain"] for r in ROWS[:ipk + 1] if r["axial_stress"] < 0.6 * peak],
              [r["axial_stress"] for r in ROWS[:ipk + 1] if r["axial_stress"] < 0.6 * peak])
    return {"tensile_strength": peak, "strain_at_peak": ROWS[ipk]["axial_strain"],
            "youngs_modulus_tension": e}


def brazilian_test():
    """A disc (axis z, diameter in x-y) squeezed between two rigid platens along y:
    tensile strength = 2 F / (pi D t) at the peak load."""
    rate = float(COND.get("strain_rate", 0.1))
    stop_fraction = float(COND.get("stop_fraction", 0.7))
    d, t = dims[AXIS], dims[2]
    cx, cz = 0.5 * (box_min[0] + box_max[0]), 0.5 * (box_min[2] + box_max[2])
    ext = Vector3(d, 0, t)
    # Platens touching the disc's outermost spheres, with the grains' friction: frictionless
    # platens let a coarse disc slide out sideways instead of splitting.
    lo = min(O.bodies[i].state.pos[AXIS] - O.bodies[i].shape.radius for i in sphere_ids)
    hi = max(O.bodies[i].state.pos[AXIS] + O.bodies[i].shape.radius for i in sphere_ids)
    fric = math.radians(MAT["friction_angle"])
    if MODEL == "cohfrict":
        platen_mat = CohFrictMat(young=walls_mat.young, poisson=walls_mat.poisson, frictionAngle=fric,
                                 density=0.0, isCohesive=False, label="platens")
    else:
        platen_mat = JCFpmMat(young=walls_mat.young, poisson=walls_mat.poisson, frictionAngle=fric,
                              density=0.0, type=0, label="platens")
    O.materials.append(platen_mat)
    bottom = O.bodies.append(box((cx, lo, cz), ext, fixed=True, material=platen_mat))
    top = O.bodies.append(box((cx, hi, cz), ext, fixed=True, material=platen_mat))
    v = rate * d
    O.bodies[top].state.vel = Vector3(0, -v, 0)
    every = int(NUM.get("record_every", 100))
    peak, ipk, n_max = 0.0, 0, steps_for(float(COND.get("max_strain", 0.05)), rate)
    while O.iter < n_max:
        O.run(every, True)
        cracks.update()
        force = 0.5 * (O.forces.f(top)[AXIS] - O.forces.f(bottom)[AXIS])
        stress = 2.0 * force / (math.pi * d * t)
        record(axial_strain=v * O.time / d, axial_stress=stress, platen_force=force)
        if stress > peak:
            peak, ipk = stress, len(ROWS) - 1
        if peak > 0 and stress < stop_fraction * peak and failed_enough():
            break
    return {"tensile_strength": peak, "strain_at_peak": ROWS[ipk]["axial_strain"]}


def direct_shear_test():
    """Shear box on a prism with a joint (give one, e.g. joint_dip = 0: the plane y = mid):
    the spheres more than clamp_thickness_radii mean radii below / above the mid plane form
    rigid lower / upper blocks; the lower one is held, the upper one first seated at the
    normal stress (confining_pressure) and then driven along x at shear_velocity while a
    servo on its y velocity holds the normal stress (constant normal load).  Before shearing
    the servo holds the normal stress until it has settled (within 1 % for 10 updates); the
    shear velocity then rises linearly from 0 over the first 10 % of max_shear_displacement
    (the travel during the ramp counts as shear displacement) so that no start-up
    kick (inertia, a normal-stress overshoot) is taken for a peak.
    Shear stress = -(x force on the upper block) / plan area; normal displacement
    (dilation positive) = upward travel of the upper block since shearing began."""
    sigma_n = float(COND.get("confining_pressure", 1e6))
    shear_rate = float(COND.get("shear_velocity", 0.01 * dims[0] * 10))   # m/s
    max_disp = float(COND.get("max_shear_displacement", 0.1 * dims[0]))
    ramp = 0.1 * max_disp      # the shear velocity is ramped up over the first 10 % of travel
    sn_tol = 0.01              # settled: normal stress within 1 % for 10 servo updates
    thick = float(NUM.get("clamp_thickness_radii", 3.0)) * r_mean
    ymid = 0.5 * (box_min[AXIS] + box_max[AXIS])
    lower = [i for i in sphere_ids if O.bodies[i].state.pos[AXIS] < ymid - thick]
    upper = [i for i in sphere_ids if O.bodies[i].state.pos[AXIS] > ymid + thick]
    for i in lower + upper:
        O.bodies[i].state.blockedDOFs = "xyzXYZ"
        O.bodies[i].state.vel = Vector3(0, 0, 0)
    area = dims[0] * dims[2]
    every = int(NUM.get("record_every", 100))
    chunk = max(1, min(every, 20))          # servo update interval, steps
    ref = upper[0]

    def forces():
        fy = sum(O.forces.f(i)[AXIS] for i in upper)
        fx = sum(O.forces.f(i)[0] for i in upper)
        return fx, fy / area                 # compression pushes the upper block up

    def drive(vx, vy):
        for i in upper:
            O.bodies[i].state.vel = Vector3(vx, vy, 0)

    class Servo:
        """Velocity servo on the normal stress with a secant estimate of the normal
        stiffness (Pa per m of closure): each update asks for half the closure still missing."""
        def __init__(self):
            self.k = None
            self.last = None
            self.frozen = False
            self.v_int = 0.0

        def vy(self, sn):
            y = O.bodies[ref].state.pos[AXIS]
            if self.last is not None and not self.frozen:
                dy, ds = y - self.last[0], sn - self.last[1]
                if abs(dy) > 1e-12 and -ds / dy > 0 and sn > 0.05 * sigma_n:
                    k = -ds / dy
                    self.k = k if self.k is None else 0.5 * (self.k + k)
            self.last = (y, sn)
            if self.k is None:
                return -shear_rate if sn < sigma_n else 0.0
            v = -0.5 * (sigma_n - sn) / self.k / (chunk * O.dt)
            if self.frozen:            # integral part: follows dilation without a lag
                self.v_int = max(-shear_rate, min(shear_rate, self.v_int + 0.2 * v))
                v += self.v_int
            return max(-shear_rate, min(shear_rate, v))

    servo = Servo()
    # 1. seating: close the joint until the normal stress is held within 2 % for 5 updates
    ok, sn, n_seat = 0, 0.0, 0
    while ok < 5 and O.iter < 2_000_000:
        drive(0.0, servo.vy(sn))
        O.run(chunk, True)
        fx, sn = forces()
        ok = ok + 1 if abs(sn - sigma_n) < 0.02 * sigma_n else 0
        n_seat += 1
    if ok < 5:
        raise RuntimeError("direct shear: normal stress %.3g Pa not reached while seating" % sigma_n)
    servo.frozen = True        # shear changes the normal stress too: keep the seating stiffness
    # 1b. settling: hold the normal stress (servo with its integral part) until it is steady
    ok, n_settle = 0, 0
    while (ok < 10 or n_settle < 20) and n_settle < 1000:
        drive(0.0, servo.vy(sn))
        O.run(chunk, True)
        fx, sn = forces()
        ok = ok + 1 if abs(sn - sigma_n) < sn_tol * sigma_n else 0
        n_settle += 1
    y0 = O.bodies[ref].state.pos[AXIS]
    joint_ctc = [i for i in O.interactions if i.isReal and getattr(i.phys, "isOnJoint", False)]
    n_joint = len(joint_ctc)
    joint_area = sum(i.phys.crossSection for i in joint_ctc)
    # 2. shearing at constant normal stress, velocity ramped up over `ramp`
    ux, peak, ipk, k, n_shear = 0.0, 0.0, 0, 0, 0
    ramp_steps = 2.0 * ramp / (shear_rate * O.dt)   # linear ramp: travel `ramp` while accelerating
    max_steps = O.iter + int((max_disp + ramp) / (shear_rate * O.dt)) + 10 * every
    while ux < max_disp and O.iter < max_steps:
        vx = shear_rate * min(1.0, (n_shear + 0.5 * chunk) / ramp_steps) if ramp_steps > 0 else shear_rate
        drive(vx, servo.vy(sn))
        O.run(chunk, True)
        n_shear += chunk
        ux += vx * chunk * O.dt
        fx, sn = forces()
        k += chunk
        if k >= every:
            k = 0
            cracks.update()
            tau = -fx / area
            record(shear_displacement=ux, shear_stress=tau, normal_stress=sn,
                   normal_displacement=O.bodies[ref].state.pos[AXIS] - y0)
            if tau > peak:
                peak, ipk = tau, len(ROWS) - 1
    if len(ROWS) < 5:
        raise RuntimeError("direct shear: too few curve points (raise max_shear_displacement)")
    tail = ROWS[int(0.8 * len(ROWS)):]
    late = ROWS[len(ROWS) // 2:]
    dil = slope([r["shear_displacement"] for r in late], [r["normal_displacement"] for r in late])
    sn_mean = sum(r["normal_stress"] for r in ROWS) / len(ROWS)
    return {"peak_shear_stress": peak,
            "residual_shear_stress": sum(r["shear_stress"] for r in tail) / len(tail),
            "normal_stress": sigma_n, "normal_stress_mean": sn_mean,
            "normal_stress_error_max": max(abs(r["normal_stress"] - sigma_n) for r in ROWS) / sigma_n,
            "shear_displacement_at_peak": ROWS[ipk]["shear_displacement"],
            "normal_stress_at_peak": ROWS[ipk]["normal_stress"],
            "peak_friction_angle": math.degrees(math.atan2(peak, sigma_n)),
            "dilation_angle_measured": math.degrees(math.atan(dil)),
            "normal_displacement_final": ROWS[-1]["normal_displacement"],
            "normal_stiffness_estimate": servo.k,
            "joint_contacts": n_joint, "joint_contact_area": joint_area,
            "joint_contacts_final": sum(1 for i in O.interactions if i.isReal and getattr(i.phys, "isOnJoint", False)),
            "shear_ramp_displacement": ramp, "seating_updates": n_seat, "settling_updates": n_settle,
            "upper_block_spheres": len(upper), "lower_block_spheres": len(lower)}


TESTS = {"ucs": compression_test, "triaxial_compression": compression_test,
         "triaxial_extension": compression_test, "uniaxial_strain": compression_test,
         "direct_tension": direct_tension_test, "brazilian": brazilian_test,
         "direct_shear": direct_shear_test}

try:
    if TEST not in TESTS:
        raise ValueError("unknown test %r" % TEST)
    finish("ok", TESTS[TEST]())
except Exception as exc:  # recorded as a failed run; the orchestrator keeps the batch going
    import traceback
    traceback.print_exc()
    finish("failed", {}, "%s: %s" % (type(exc).__name__, exc))
