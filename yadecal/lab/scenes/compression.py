# Compression-family tests in six rigid frictionless walls (TriaxialStressController):
# ucs, triaxial_compression, triaxial_extension (sigma1 = sigma2 > sigma3), uniaxial_strain.
from yade.wrapper import O, NewtonIntegrator, TriaxialStressController
from yade.utils import aabbWalls
from yade.minieigenHP import Vector3

from curves import Peak, StrainGauge, compression_properties, cross_section_area, uniaxial_strain_moduli

AXIS = 1


def steps_for(strain, rate):
    return int(abs(strain) / max(abs(rate), 1e-30) / O.dt) + 1


def walled_test(ctx, confining):
    """Walls just touching the outermost spheres (the compaction overlaps with the walls would
    otherwise load the stiff specimen before the test starts); isotropic confinement first
    (slow walls so that bonds survive).  Returns (controller, wall ids)."""
    ids = ctx.sphere_ids
    lo = Vector3(*[min(O.bodies[i].state.pos[k] - O.bodies[i].shape.radius for i in ids) for k in range(3)])
    hi = Vector3(*[max(O.bodies[i].state.pos[k] + O.bodies[i].shape.radius for i in ids) for k in range(3)])
    if ctx.test == "ucs":
        # Unconfined: the lateral walls stand off and never touch (a zero-stress servo still
        # holds protruding spheres); the axial stress is then the platen force / initial area.
        for k in (0, 2):
            lo[k] -= 5 * ctx.r_mean
            hi[k] += 5 * ctx.r_mean
    walls = O.bodies.append(aabbWalls([lo, hi], thickness=0, material=ctx.walls_mat))
    triax = TriaxialStressController(thickness=0, internalCompaction=False, stressMask=7,
                                     max_vel=float(ctx.num["confining_wall_velocity"]),
                                     computeStressStrainInterval=10, label="triax")
    (triax.wall_left_id, triax.wall_right_id, triax.wall_bottom_id, triax.wall_top_id,
     triax.wall_back_id, triax.wall_front_id) = walls
    k = [n for n, e in enumerate(O.engines) if isinstance(e, NewtonIntegrator)][0]
    O.engines = O.engines[:k] + [triax] + O.engines[k:]         # just before the integrator
    if confining > 0:
        triax.goal1 = triax.goal2 = triax.goal3 = -confining
        chunks = [0]

        def confined(it, t):        # at most 200 chunks of 200 steps
            chunks[0] += 1
            return abs(triax.meanStress + confining) < 0.01 * confining or chunks[0] >= 200
        ctx.loop.run(confined, 200, name="confining")
    else:
        triax.goal1 = triax.goal2 = triax.goal3 = 0.0
    return triax, walls


def compression_test(ctx):
    test, cond = ctx.test, ctx.cond
    p = float(cond["confining_pressure"]) if test != "ucs" else 0.0
    rate = float(cond["strain_rate"])
    stop_fraction = float(cond["stop_fraction"]) if test != "uniaxial_strain" else None
    max_strain = float(cond["max_strain"])
    triax, walls = walled_test(ctx, p)
    triax.max_vel = float(ctx.num["loading_wall_velocity"])
    area0 = cross_section_area(ctx.spec)
    if test in ("uniaxial_strain", "ucs"):
        triax.stressMask = 0                      # every wall strain-controlled
        triax.goal1 = triax.goal3 = 0.0           # lateral walls held still
        triax.goal2 = -rate
    elif test == "triaxial_extension":
        triax.stressMask = 2                      # axial stress held at the confining pressure
        triax.goal2 = -p
        triax.goal1 = triax.goal3 = -rate         # both lateral axes compressed
    else:
        triax.stressMask = 5                      # lateral stresses (x, z) servo-controlled
        triax.goal1 = triax.goal3 = -p
        triax.goal2 = -rate
    O.run(1, True)
    s0 = [triax.strain[k] for k in range(3)]
    bodies = [O.bodies[i] for i in ctx.sphere_ids]
    gauge = StrainGauge([tuple(b.state.pos) for b in bodies], ctx.box_min, ctx.box_max, AXIS)
    gauge_states = [bodies[n].state for n in gauge.select]      # held: one look-up per sample
    lateral_from_gauge = test in ("ucs", "triaxial_compression")
    top = walls[3]
    peak, n_max = Peak(), steps_for(max_strain, rate)
    rows, cracks, record = ctx.results.rows, ctx.cracks, ctx.results.record

    def tick(it, t):
        cracks.update(it, len(rows))
        e = [-(triax.strain[k] - s0[k]) for k in range(3)]   # compression positive, from walls
        if lateral_from_gauge:                                # lateral: from the particles
            pos = [st.pos for st in gauge_states]
            e[0], e[2] = gauge.strain(0, [x[0] for x in pos]), gauge.strain(2, [x[2] for x in pos])
        s = [-triax.stress(2 * k + 1)[k] for k in range(3)]  # walls 1, 3, 5: right, top, front
        if test == "ucs":
            s = [0.0, O.forces.f(top)[AXIS] / area0, 0.0]
        if test == "triaxial_extension":
            ax, lat = 0.5 * (e[0] + e[2]), e[1]
            s1, s3 = 0.5 * (s[0] + s[2]), s[1]
        else:
            ax, lat = e[1], 0.5 * (e[0] + e[2])
            s1, s3 = s[1], 0.5 * (s[0] + s[2])
        record(axial_strain=ax, lateral_strain=lat, volumetric_strain=e[0] + e[1] + e[2],
               axial_stress=s1, lateral_stress=s3, deviatoric_stress=s1 - s3)
        q = s1 - s3
        peak.update(q, len(rows) - 1)
        if stop_fraction is not None and peak.should_stop(q, stop_fraction, cracks.broken, ctx.n_bonds):
            return True
        return ax > max_strain or it >= n_max + 10

    if O.iter < n_max + 10:
        ctx.loop.run(tick, ctx.num["record_every"])
    if test == "uniaxial_strain":
        return uniaxial_strain_moduli(rows)
    return compression_properties(rows, ctx.n_bonds)
