# YADE scene: one virtual laboratory test on a bonded-particle specimen.
#
# Run by yadecal as   yade -n -x -j1 scenes/lab.py RUN.json
# RUN.json (written by yadecal.engines.yade) holds, as data, never as code:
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


def mark_joint(joint):
    """Smooth-joint logic (JCFpm): spheres whose centre lies within their radius of the plane
    get the joint normal; contacts across it become joint contacts."""
    dip, ddir = math.radians(joint["dip"]), math.radians(joint.get("dip_direction", 0.0))
    # plane normal; dip measured from the specimen end faces (the x-z plane), load axis y
    nrm = Vector3(math.sin(dip) * math.cos(ddir), math.cos(dip), math.sin(dip) * math.sin(ddir))
    c = Vector3(*joint.get("position", [0.5 * (box_min[i] + box_max[i]) for i in range(3)]))
    for i in sphere_ids:
        b = O.bodies[i]
        d = (b.state.pos - c).dot(nrm)
        if abs(d) < b.shape.radius:
            b.state.onJoint = True
            b.state.joint = 1
            b.state.jointNormal1 = nrm if d >= 0 else -nrm
    return nrm


if RUN.get("joint") and MODEL == "jcfpm":
    mark_joint(RUN["joint"])

O.engines = engines(float(NUM.get("bond_detection_factor", 1.3))) + [
    NewtonIntegrator(damping=float(NUM.get("damping", 0.4)), label="newton")]
O.dt = float(NUM.get("timestep_safety", 0.5)) * PWaveTimeStep()
O.step()  # creates the bonds within the enlarged detection range
bo1.aabbEnlargeFactor = 1.0
ig2.interactionDetectionFactor = 1.0

bonds = [i for i in O.interactions if i.isReal]
cv = float(MAT.get("strength_cv", 0.0))
unbonded = float(MAT.get("unbonded_fraction", 0.0))
for i in bonds:
    p = i.phys
    if MODEL == "cohfrict":
        p.unp = i.geom.penetrationDepth  # stress-free bond at its current separation
    factor = max(0.05, rng.gauss(1.0, cv)) if cv > 0 else 1.0
    leave_unbonded = unbonded > 0 and rng.random() < unbonded
    if MODEL == "cohfrict":
        if leave_unbonded:
            p.cohesionBroken, p.normalAdhesion, p.shearAdhesion = True, 0.0, 0.0
        else:
            p.normalAdhesion *= factor
            p.shearAdhesion *= factor
    else:
        if leave_unbonded and not p.isOnJoint:
            p.isCohesive, p.FnMax, p.FsMax = False, 0.0, 0.0
        elif p.isCohesive:
            p.FnMax *= factor
            p.FsMax *= factor
N_BONDS = sum(1 for i in bonds if (not i.phys.cohesionBroken if MODEL == "cohfrict" else i.phys.isCohesive))


# --------------------------------------------------------------------------------------------
# Broken-bond bookkeeping, split by mode
# --------------------------------------------------------------------------------------------
class CrackCounter:
    """JCFpm counts cracks by mode itself.  CohFrictMat does not, so intact bonds are sampled
    every few steps and a bond that breaks is classed by which limit it was closer to
    (normal tension / normalAdhesion vs shear / shearAdhesion) at its last sample."""

    def __init__(self):
        self.tensile = self.shear = 0
        self.alive = {}
        if MODEL == "cohfrict":
            for i in O.interactions:
                if i.isReal and not i.phys.cohesionBroken:
                    self.alive[(i.id1, i.id2)] = "tensile"

    def update(self):
        if MODEL == "jcfpm":
            self.tensile, self.shear = int(law.nbTensCracks), int(law.nbShearCracks)
            return
        for key in list(self.alive):
            i = O.interactions[key[0], key[1]]
            if i is None or not i.isReal or i.phys.cohesionBroken:
                mode = self.alive.pop(key)
                if mode == "tensile":
                    self.tensile += 1
                else:
                    self.shear += 1
                continue
            p = i.phys
            fn = p.normalForce.dot(i.geom.normal)  # > 0 compression in YADE's convention
            rt = (-fn / p.normalAdhesion) if p.normalAdhesion > 0 and fn < 0 else 0.0
            rs = p.shearForce.norm() / max(p.shearAdhesion + max(fn, 0.0) * p.tangensOfFrictionAngle, 1e-30)
            self.alive[key] = "tensile" if rt >= rs else "shear"


cracks = CrackCounter()
ROWS = []


def finish(status, properties, message=""):
    cracks.update()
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
    return cracks.tensile + cracks.shear >= max(10, 0.01 * N_BONDS)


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
    return triax


class StrainGauge:
    """Homogeneous strain of the middle half of the specimen along one axis, fitted by least
    squares to the particle displacements (a strain gauge that does not need walls in
    contact: the lateral walls of a UCS test carry no stress and do not follow the specimen)."""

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
    triax = walled_test(p)
    triax.max_vel = float(NUM.get("loading_wall_velocity", 1.0))
    if TEST == "uniaxial_strain":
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
    bottom = O.bodies.append(box((cx, box_min[AXIS], cz), ext, fixed=True, material=walls_mat))
    top = O.bodies.append(box((cx, box_max[AXIS], cz), ext, fixed=True, material=walls_mat))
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
    """Shear box on a prism: the lower half (y below the joint) is held, the upper half is
    driven along x, the normal stress on the top layer held by a servo on its y velocity.
    Shear stress = x force on the upper block / plan area."""
    sigma_n = float(COND.get("confining_pressure", 1e6))
    shear_rate = float(COND.get("shear_velocity", 0.01 * dims[0] * 10))   # m/s
    max_disp = float(COND.get("max_shear_displacement", 0.1 * dims[0]))
    thick = float(NUM.get("clamp_thickness_radii", 3.0)) * r_mean
    ymid = 0.5 * (box_min[AXIS] + box_max[AXIS])
    lower = [i for i in sphere_ids if O.bodies[i].state.pos[AXIS] < ymid - thick]
    upper = [i for i in sphere_ids if O.bodies[i].state.pos[AXIS] > ymid + thick]
    for i in lower + upper:
        O.bodies[i].state.blockedDOFs = "xyzXYZ"
        O.bodies[i].state.vel = Vector3(0, 0, 0)
    area = dims[0] * dims[2]
    gain = float(NUM.get("normal_servo_gain", 0.2)) * shear_rate / sigma_n   # (m/s) per Pa of error
    every = int(NUM.get("record_every", 100))
    ux, peak, ipk = 0.0, 0.0, 0
    while ux < max_disp:
        O.run(every, True)
        cracks.update()
        fy = sum(O.forces.f(i)[AXIS] for i in upper)
        fx = sum(O.forces.f(i)[0] for i in upper)
        sn = fy / area                                  # compression pushes the upper block up
        vy = gain * (sn - sigma_n)                      # too little normal stress: move down
        vy = max(-shear_rate, min(shear_rate, vy))
        moving = ux > 0 or abs(sn - sigma_n) < 0.02 * sigma_n
        vx = shear_rate if moving else 0.0
        for i in upper:
            O.bodies[i].state.vel = Vector3(vx, vy, 0)
        ux += vx * every * O.dt
        tau = -fx / area
        record(shear_displacement=ux, shear_stress=tau, normal_stress=sn)
        if tau > peak:
            peak, ipk = tau, len(ROWS) - 1
        if O.iter > 5_000_000:
            break
    tail = [r["shear_stress"] for r in ROWS[int(0.8 * len(ROWS)):]]
    return {"peak_shear_stress": peak, "residual_shear_stress": sum(tail) / max(len(tail), 1),
            "normal_stress": sigma_n, "shear_displacement_at_peak": ROWS[ipk]["shear_displacement"]}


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
