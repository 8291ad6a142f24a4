# YADE scene: two bonded spheres pulled apart or sheared, for the analytic check of the
# cohfrict contact law (tests/test_refdem.py, yadecal/refdem.py).
#
# Run as   yade -n -x -j1 scenes/two_spheres.py PARAMS.json
# PARAMS.json (data only): material (yadecal micro-parameter names, SI), radii [R1, R2],
# mode "normal" | "shear", velocity (m/s of sphere 2), steps, out (path of the result JSON).
# Sphere 1 sits at the origin, sphere 2 touches it along +x; both have every DOF blocked, so
# the motion is prescribed exactly and the recorded force is the contact law itself.
# Materials and engines as in scenes/lab.py (cohfrict): normalCohesion = pi * sigma_t etc.
import json
import math
import sys

from yade.wrapper import (O, CohFrictMat, ForceResetter, InsertionSortCollider, Bo1_Sphere_Aabb,
                          InteractionLoop, Ig2_Sphere_Sphere_ScGeom6D,
                          Ip2_CohFrictMat_CohFrictMat_CohFrictPhys,
                          Law2_ScGeom6D_CohFrictPhys_CohesionMoment, NewtonIntegrator)
from yade.utils import sphere, PWaveTimeStep
from yade.minieigenHP import Vector3

P = json.load(open(sys.argv[1]))
MAT = P["material"]
r1, r2 = P["radii"]
mat = CohFrictMat(young=MAT["contact_modulus"], poisson=1.0 / MAT["stiffness_ratio"],
                  frictionAngle=math.radians(MAT["friction_angle"]), density=MAT["density"],
                  isCohesive=True, normalCohesion=math.pi * MAT["bond_tensile_strength"],
                  shearCohesion=math.pi * MAT["bond_shear_strength"], momentRotationLaw=False)
O.materials.append(mat)
b1 = O.bodies.append(sphere((0, 0, 0), r1, material=mat))
b2 = O.bodies.append(sphere((r1 + r2, 0, 0), r2, material=mat))
for b in (b1, b2):
    O.bodies[b].state.blockedDOFs = "xyzXYZ"
O.engines = [
    ForceResetter(),
    InsertionSortCollider([Bo1_Sphere_Aabb(aabbEnlargeFactor=1.3, label="bo1")], verletDist=-0.1),
    InteractionLoop([Ig2_Sphere_Sphere_ScGeom6D(interactionDetectionFactor=1.3, label="ig2")],
                    [Ip2_CohFrictMat_CohFrictMat_CohFrictPhys(setCohesionNow=True,
                                                              setCohesionOnNewContacts=False)],
                    [Law2_ScGeom6D_CohFrictPhys_CohesionMoment(useIncrementalForm=True)]),
    NewtonIntegrator(damping=0.4)]
O.dt = 0.5 * PWaveTimeStep()
O.step()
bo1.aabbEnlargeFactor = 1.0
ig2.interactionDetectionFactor = 1.0
inter = O.interactions[b1, b2]
inter.phys.unp = inter.geom.penetrationDepth          # stress-free bond, as scenes/lab.py
phys = inter.phys
out = {"kn": phys.kn, "ks": phys.ks, "normal_adhesion": phys.normalAdhesion,
       "shear_adhesion": phys.shearAdhesion, "tan_phi": phys.tangensOfFrictionAngle,
       "dt": O.dt, "displacement": [], "force_x": [], "force_y": [], "fn": [], "fs": [],
       "bonded": [], "exists": []}
v = float(P["velocity"])
O.bodies[b2].state.vel = Vector3(v, 0, 0) if P["mode"] == "normal" else Vector3(0, v, 0)
x0 = Vector3(O.bodies[b2].state.pos)
for _ in range(int(P["steps"])):
    O.step()
    d = O.bodies[b2].state.pos - x0
    f = O.forces.f(b2)
    i = O.interactions[b1, b2] if O.interactions.has(b1, b2) else None
    real = i is not None and i.isReal
    out["displacement"].append(d[0] if P["mode"] == "normal" else d[1])
    out["force_x"].append(f[0])
    out["force_y"].append(f[1])
    out["fn"].append(i.phys.normalForce.dot(i.geom.normal) if real else 0.0)
    out["fs"].append(i.phys.shearForce.norm() if real else 0.0)
    out["bonded"].append(bool(real and not i.phys.cohesionBroken))
    out["exists"].append(bool(real))
json.dump(out, open(P["out"], "w"))
print("TWO_SPHERES_DONE")
