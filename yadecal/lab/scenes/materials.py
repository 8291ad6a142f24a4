# Materials and contact laws: the only model-specific part of the scene.
# bond_tensile_strength and bond_shear_strength are stresses on the bond cross-section
# pi * min(R1, R2)^2 in both models (CohFrictMat uses min(R)^2 without pi, so it gets x pi).
import math

from yade.wrapper import (CohFrictMat, JCFpmMat, ForceResetter, InsertionSortCollider,
                          Bo1_Sphere_Aabb, Bo1_Box_Aabb, InteractionLoop,
                          Ig2_Sphere_Sphere_ScGeom6D, Ig2_Box_Sphere_ScGeom6D,
                          Ig2_Sphere_Sphere_ScGeom, Ig2_Box_Sphere_ScGeom,
                          Ip2_CohFrictMat_CohFrictMat_CohFrictPhys,
                          Law2_ScGeom6D_CohFrictPhys_CohesionMoment,
                          Ip2_JCFpmMat_JCFpmMat_JCFpmPhys,
                          Law2_ScGeom_JCFpmPhys_JointedCohesiveFrictionalPM)


def has_moments(mat):
    return mat["rolling_stiffness"] > 0


def cohfrict_materials(mat):
    moments = has_moments(mat)
    grains = CohFrictMat(
        young=mat["contact_modulus"], poisson=1.0 / mat["stiffness_ratio"],
        frictionAngle=math.radians(mat["friction_angle"]), density=mat["density"],
        isCohesive=True, normalCohesion=math.pi * mat["bond_tensile_strength"],
        shearCohesion=math.pi * mat["bond_shear_strength"],
        momentRotationLaw=moments, alphaKr=mat["rolling_stiffness"],
        alphaKtw=mat["twisting_stiffness"],
        etaRoll=mat["rolling_strength"] if moments else -1.0,
        etaTwist=mat["twisting_strength"] if moments else -1.0,
        label="grains")
    walls = CohFrictMat(young=mat["contact_modulus"], poisson=1.0 / mat["stiffness_ratio"],
                        frictionAngle=0.0, density=0.0, isCohesive=False, label="walls")
    return grains, walls


def jcfpm_materials(mat):
    grains = JCFpmMat(
        young=mat["contact_modulus"], poisson=1.0 / mat["stiffness_ratio"],
        frictionAngle=math.radians(mat["friction_angle"]), density=mat["density"],
        tensileStrength=mat["bond_tensile_strength"], cohesion=mat["bond_shear_strength"],
        residualFrictionAngle=math.radians(mat["residual_friction_angle"]),
        jointNormalStiffness=mat["joint_normal_stiffness"],
        jointShearStiffness=mat["joint_shear_stiffness"],
        jointFrictionAngle=math.radians(mat["joint_friction_angle"]),
        jointDilationAngle=math.radians(mat["joint_dilation_angle"]),
        jointCohesion=mat["joint_cohesion"],
        jointTensileStrength=mat["joint_tensile_strength"],
        type=1, label="grains")
    walls = JCFpmMat(young=mat["contact_modulus"], poisson=1.0 / mat["stiffness_ratio"],
                     frictionAngle=0.0, density=0.0, type=0, label="walls")
    return grains, walls


def platen_material(ctx, friction_angle_deg):
    """Rigid platens with the walls' stiffness and the given friction (Brazilian test)."""
    fric = math.radians(friction_angle_deg)
    w = ctx.walls_mat
    if ctx.model == "cohfrict":
        return CohFrictMat(young=w.young, poisson=w.poisson, frictionAngle=fric,
                           density=0.0, isCohesive=False, label="platens")
    return JCFpmMat(young=w.young, poisson=w.poisson, frictionAngle=fric,
                    density=0.0, type=0, label="platens")


def materials(ctx):
    """(grains, walls) materials of the run's model."""
    if ctx.model == "cohfrict":
        return cohfrict_materials(ctx.mat)
    return jcfpm_materials(ctx.mat)


def engines(ctx, detection_factor):
    """ForceResetter, collider and interaction loop of the run's model; sets ctx.law, ctx.bo1,
    ctx.ig2 (the bonding step enlarges then resets the detection range through them)."""
    if ctx.model == "cohfrict":
        law = Law2_ScGeom6D_CohFrictPhys_CohesionMoment(
            label="law", useIncrementalForm=True, always_use_moment_law=has_moments(ctx.mat))
        ig2 = Ig2_Sphere_Sphere_ScGeom6D(interactionDetectionFactor=detection_factor, label="ig2")
        loop = InteractionLoop(
            [ig2, Ig2_Box_Sphere_ScGeom6D()],
            [Ip2_CohFrictMat_CohFrictMat_CohFrictPhys(setCohesionNow=True, setCohesionOnNewContacts=False,
                                                      label="ip2")],
            [law])
    else:
        law = Law2_ScGeom_JCFpmPhys_JointedCohesiveFrictionalPM(
            label="law", smoothJoint=bool(ctx.run.joints), neverErase=True)
        ig2 = Ig2_Sphere_Sphere_ScGeom(interactionDetectionFactor=detection_factor, label="ig2")
        loop = InteractionLoop(
            [ig2, Ig2_Box_Sphere_ScGeom()],
            [Ip2_JCFpmMat_JCFpmMat_JCFpmPhys(cohesiveTresholdIteration=1, label="ip2")],
            [law])
    bo1 = Bo1_Sphere_Aabb(aabbEnlargeFactor=detection_factor, label="bo1")
    ctx.law, ctx.bo1, ctx.ig2 = law, bo1, ig2
    return [ForceResetter(),
            InsertionSortCollider([bo1, Bo1_Box_Aabb()], verletDist=-0.1),
            loop]
