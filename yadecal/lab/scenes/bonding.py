# Bonding: one step in which every pair within the enlarged detection range gets a bond,
# then the strengths (with their scatter and the unbonded fraction) are set.
import math
import random

from yade.wrapper import O
from yade.minieigenHP import Quaternion, Vector3


def bond(ctx):
    """Bond the packing; sets ctx.n_bonds.  CohFrictMat bonds start at zero equilibrium
    overlap, so a bond across a gap is in tension during the bonding step; with its real
    strength it would break at once.  The bonds are therefore created unbreakable, then made
    stress-free and given their strengths.  The bonding step's motion is undone: the bonds'
    geometry is that of the packing.  With grain shape the clumps are put back too; spheres
    of one clump never interact, so every bond joins two grains."""
    mat, grains = ctx.mat, ctx.grains_mat
    rng = random.Random(int(ctx.num["seed"]))
    cohfrict = ctx.model == "cohfrict"
    if cohfrict:
        grains.normalCohesion = grains.shearCohesion = 1e30
    clumps = list(getattr(ctx, "clump_ids", []))
    moving = list(ctx.sphere_ids) + clumps      # with grain shape: the members and their clumps
    positions = {i: Vector3(O.bodies[i].state.pos) for i in moving}
    orientations = {i: Quaternion(O.bodies[i].state.ori) for i in clumps}
    O.step()
    for i in moving:
        O.bodies[i].state.pos = positions[i]
        O.bodies[i].state.vel = Vector3(0, 0, 0)
        O.bodies[i].state.angVel = Vector3(0, 0, 0)
    for i in clumps:                            # an aspherical clump rotates by its angular momentum
        O.bodies[i].state.ori = orientations[i]
        O.bodies[i].state.angMom = Vector3(0, 0, 0)
    ctx.bo1.aabbEnlargeFactor = 1.0
    ctx.ig2.interactionDetectionFactor = 1.0

    bonds = [i for i in O.interactions if i.isReal]
    cv = float(mat["strength_cv"])
    unbonded = float(mat["unbonded_fraction"])
    for i in bonds:
        p = i.phys
        factor = max(0.05, rng.gauss(1.0, cv)) if cv > 0 else 1.0
        leave_unbonded = unbonded > 0 and rng.random() < unbonded
        if cohfrict:
            p.unp = i.geom.penetrationDepth  # stress-free bond at its current separation
            p.shearForce = Vector3(0, 0, 0)
            if leave_unbonded:
                p.cohesionBroken, p.normalAdhesion, p.shearAdhesion = True, 0.0, 0.0
            else:
                area = math.pi * min(O.bodies[i.id1].shape.radius, O.bodies[i.id2].shape.radius) ** 2
                p.normalAdhesion = mat["bond_tensile_strength"] * area * factor
                p.shearAdhesion = mat["bond_shear_strength"] * area * factor
                p.cohesionDisablesFriction = bool(mat["cohesion_disables_friction"])
        else:
            if leave_unbonded and not p.isOnJoint:
                p.isCohesive, p.FnMax, p.FsMax = False, 0.0, 0.0
            elif p.isCohesive:
                p.FnMax *= factor
                p.FsMax *= factor
    ctx.n_bonds = sum(1 for i in bonds if (not i.phys.cohesionBroken if cohfrict else i.phys.isCohesive))
    if cohfrict:
        grains.normalCohesion = math.pi * mat["bond_tensile_strength"]
        grains.shearCohesion = math.pi * mat["bond_shear_strength"]
