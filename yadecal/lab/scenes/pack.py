# YADE scene: generate a dense random sphere packing between six rigid walls.
#
# Run by yadecal as   yade -n -x -j1 scenes/pack.py PARAMS.json
# PARAMS.json (written by yadecal.lab.specimen): box [Lx, Ly, Lz] (m), n_particles, size_ratio
# (Rmax/Rmin), psd ("uniform" | "power_law"), psd_exponent, seed, compaction_friction_deg,
# target_porosity (or null), compaction_stress (Pa), clump_spheres, clump_aspect, out (path
# of the packing JSON).
#
# Grain shape (clump_spheres >= 2 and clump_aspect > 1): every grain of the cloud is replaced,
# before compaction, by a rigid YADE clump of clump_spheres equal overlapping spheres in a row
# (tip-to-tip length / width = clump_aspect, oriented at random from the seed, the sphere's volume kept), and
# the clumps are compacted as clumps.  The cloud then holds n_particles / clump_spheres grains,
# so that the specimen has about n_particles spheres.  The output gives each sphere its grain
# ("clumps": grain index per sphere, -1 for a lone sphere) and each grain its volume (overlaps
# counted once), for the porosity.
#
# Method: a loose cloud (makeCloud) is compacted isotropically by growing the particles
# inside fixed walls (TriaxialStressController, internalCompaction), at a contact friction
# that sets the density: low friction -> dense packing.  With a target porosity the friction
# is lowered stepwise until the porosity is reached (the REFD method of YADE's triax tutorial).
# The spheres are written with full float precision (SpherePack.save keeps ~6 digits).
import json
import math
import sys

from yade import pack
from yade.wrapper import (O, FrictMat, ForceResetter, InsertionSortCollider, Bo1_Sphere_Aabb,
                          Bo1_Box_Aabb, InteractionLoop, Ig2_Sphere_Sphere_ScGeom,
                          Ig2_Box_Sphere_ScGeom, Ip2_FrictMat_FrictMat_FrictPhys,
                          Law2_ScGeom_FrictPhys_CundallStrack, NewtonIntegrator,
                          TriaxialStressController, GlobalStiffnessTimeStepper)
from yade.utils import aabbWalls, sphere, unbalancedForce, setContactFriction
from yade.minieigenHP import Vector3

params = json.load(open(sys.argv[1]))
Lx, Ly, Lz = params["box"]
n = int(params["n_particles"])
ratio = float(params["size_ratio"])
stress = float(params.get("compaction_stress", 1e5))
young = 1e4 * stress   # overlaps ~1e-3 R at the compaction stress: flat faces once bonded stiff
fric = float(params["compaction_friction_deg"])
target_porosity = params.get("target_porosity")
clump_spheres = int(params.get("clump_spheres", 1))
clump_aspect = float(params.get("clump_aspect", 1.0))
clumped = clump_spheres >= 2 and clump_aspect > 1.0
if clumped:
    n = max(2, int(round(n / clump_spheres)))

O.materials.append(FrictMat(young=young, poisson=0.5, frictionAngle=math.radians(fric),
                            density=2600, label="grains"))
O.materials.append(FrictMat(young=young, poisson=0.5, frictionAngle=0, density=0, label="walls"))
mn, mx = Vector3(0, 0, 0), Vector3(Lx, Ly, Lz)
O.bodies.append(aabbWalls([mn, mx], thickness=0, material="walls"))

sp = pack.SpherePack()
if params.get("psd", "uniform") == "uniform":
    # uniform radius in [Rmin, Rmax]: rRelFuzz = (Rmax - Rmin) / (Rmax + Rmin)
    sp.makeCloud(mn, mx, -1, (ratio - 1.0) / (ratio + 1.0), n, False, 0.95, seed=int(params["seed"]))
else:
    # power-law number distribution N(>r) ~ r^-exponent between Rmin and Rmax = ratio * Rmin
    a = float(params.get("psd_exponent", 2.5))
    sizes = [ratio ** (k / 9.0) for k in range(10)]
    # cumulative mass fraction passing for a power-law number density p(r) ~ r^-(a+1)
    w = [(s ** (3 - a) - 1.0) / (ratio ** (3 - a) - 1.0) if abs(3 - a) > 1e-9
         else math.log(s) / math.log(ratio) for s in sizes]
    sp.makeCloud(mn, mx, -1, 0, n, False, 0.95, psdSizes=sizes, psdCumm=w, distributeMass=True,
                 seed=int(params["seed"]))
if not clumped:
    O.bodies.append([sphere(c, r, material="grains") for c, r in sp])
else:
    # k equal spheres in a row, centres `step` member radii apart, so that the row is
    # clump_aspect times as long as it is wide; scaled to the cloud sphere's volume and turned
    # to an orientation drawn from the packing's seed.  (O.bodies.replaceByClumps would do the
    # same with YADE's own unseeded random generator: a packing would then depend on what the
    # process ran before.)
    import random
    step = 2.0 * (clump_aspect - 1.0) / (clump_spheres - 1)
    offsets = [-0.5 * step * (clump_spheres - 1) + j * step for j in range(clump_spheres)]
    # volume of the row of unit spheres, overlaps counted once: a solid of revolution about
    # the row whose radius at x is that of the widest sphere there
    m = 20000
    dx = (offsets[-1] - offsets[0] + 2.0) / m
    xs = (offsets[0] - 1.0 + dx * (i + 0.5) for i in range(m))
    row_volume = sum(math.pi * max(0.0, max(1.0 - (x - o) ** 2 for o in offsets)) for x in xs) * dx
    rng = random.Random(int(params["seed"]))
    for c, r in sp:
        a = r * (4.0 / 3.0 * math.pi / row_volume) ** (1.0 / 3.0)      # member radius
        axis = Vector3(rng.gauss(0, 1), rng.gauss(0, 1), rng.gauss(0, 1))
        axis.normalize()
        O.bodies.appendClumped([sphere(c + axis * (o * a), a, material="grains") for o in offsets],
                               discretization=10)

triax = TriaxialStressController(maxMultiplier=1.004, finalMaxMultiplier=1.0004,
                                 thickness=0, stressMask=7, internalCompaction=True)
triax.goal1 = triax.goal2 = triax.goal3 = -stress
O.engines = [
    ForceResetter(),
    InsertionSortCollider([Bo1_Sphere_Aabb(), Bo1_Box_Aabb()]),
    InteractionLoop([Ig2_Sphere_Sphere_ScGeom(), Ig2_Box_Sphere_ScGeom()],
                    [Ip2_FrictMat_FrictMat_FrictPhys()], [Law2_ScGeom_FrictPhys_CundallStrack()]),
    GlobalStiffnessTimeStepper(active=1, timeStepUpdateInterval=100, timestepSafetyCoefficient=0.8),
    triax,
    NewtonIntegrator(damping=0.2),
]


def settle(max_iter=400):
    for _ in range(max_iter):
        O.run(500, True)
        if unbalancedForce() < 0.01 and abs(stress + triax.meanStress) / stress < 0.01:
            return True
    return False


converged = settle()
if target_porosity is not None:
    # REFD: lower the contact friction until the porosity reaches the target.
    while triax.porosity > float(target_porosity) and fric > 0.01:
        fric *= 0.9
        setContactFriction(math.radians(fric))
        O.run(500, True)
    converged = settle() and converged

sphere_bodies = [b for b in O.bodies if b.shape.__class__.__name__ == "Sphere"]
spheres = [[b.state.pos[0], b.state.pos[1], b.state.pos[2], b.shape.radius] for b in sphere_bodies]
grain_of = {}                     # clump body id -> grain index
clumps = [grain_of.setdefault(b.clumpId, len(grain_of)) if b.isClumpMember else -1 for b in sphere_bodies]
grain_volumes = [0.0] * len(grain_of)
density = O.materials["grains"].density
for cid, g in grain_of.items():
    grain_volumes[g] = O.bodies[cid].state.mass / density
walls = [O.bodies[i] for i in range(6)]
box_min = [walls[0].state.pos[0], walls[2].state.pos[1], walls[4].state.pos[2]]
box_max = [walls[1].state.pos[0], walls[3].state.pos[1], walls[5].state.pos[2]]
json.dump({"box_min": box_min, "box_max": box_max, "spheres": spheres,
           "porosity": triax.porosity, "compaction_friction_deg": fric,
           "compaction_converged": bool(converged), "iterations": O.iter,
           **({"clumps": clumps, "grain_volumes": grain_volumes} if clumped else {})},
          open(params["out"], "w"))
print("PACKING_DONE n=%d grains=%d porosity=%.4f friction=%.3f"
      % (len(spheres), len(grain_of) + clumps.count(-1), triax.porosity, fric))
