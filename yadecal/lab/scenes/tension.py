# Tensile tests: direct tension between glued end layers, and the Brazilian disc.
import math

from yade.wrapper import O
from yade.utils import box
from yade.minieigenHP import Vector3

import grains
from compression import steps_for
from curves import Peak, cross_section_area, tension_modulus
from materials import platen_material

AXIS = 1


def clamp_layers(ctx, thickness):
    """Spheres within `thickness` of the bottom and top ends: rigid clamps (glued platens)."""
    ids, box_min, box_max = ctx.sphere_ids, ctx.box_min, ctx.box_max
    lo = grains.whole_grains([i for i in ids if O.bodies[i].state.pos[AXIS] - box_min[AXIS] < thickness])
    hi = grains.whole_grains([i for i in ids if box_max[AXIS] - O.bodies[i].state.pos[AXIS] < thickness])
    for i in grains.driven(lo + hi):        # a clump member is moved by its clump
        O.bodies[i].state.blockedDOFs = "xyzXYZ"
        O.bodies[i].state.vel = Vector3(0, 0, 0)
    return lo, hi


def direct_tension_test(ctx):
    cond = ctx.cond
    rate = float(cond["strain_rate"])
    stop_fraction = float(cond["stop_fraction"])
    lo, hi = clamp_layers(ctx, float(ctx.num["clamp_thickness_radii"]) * ctx.r_mean)
    length = ctx.dims[AXIS]
    v = 0.5 * rate * length
    for i in grains.driven(lo):
        O.bodies[i].state.vel = Vector3(0, -v, 0)
    for i in grains.driven(hi):
        O.bodies[i].state.vel = Vector3(0, v, 0)
    area = cross_section_area(ctx.spec)
    peak, n_max = Peak(floor=0.0), steps_for(float(cond["max_strain"]), rate)
    rows, cracks, record = ctx.results.rows, ctx.cracks, ctx.results.record

    def tick(it, t):
        cracks.update(it, len(rows))
        f_top = sum(O.forces.f(i)[AXIS] for i in hi)
        f_bot = sum(O.forces.f(i)[AXIS] for i in lo)
        stress = 0.5 * (f_bot - f_top) / area          # tension positive here
        record(axial_strain=2 * v * t / length, axial_stress=stress)
        peak.update(stress, len(rows) - 1)
        return peak.should_stop(stress, stop_fraction, cracks.broken, ctx.n_bonds) or it >= n_max

    if O.iter < n_max:
        ctx.loop.run(tick, ctx.num["record_every"])
    ipk = peak.index
    return {"tensile_strength": peak.value, "strain_at_peak": rows[ipk]["axial_strain"],
            "youngs_modulus_tension": tension_modulus(rows, ipk, peak.value)}


def brazilian_test(ctx):
    """A disc (axis z, diameter in x-y) squeezed between two rigid platens along y:
    tensile strength = 2 F / (pi D t) at the peak load."""
    cond = ctx.cond
    rate = float(cond["strain_rate"])
    stop_fraction = float(cond["stop_fraction"])
    d, t = ctx.dims[AXIS], ctx.dims[2]
    box_min, box_max = ctx.box_min, ctx.box_max
    cx, cz = 0.5 * (box_min[0] + box_max[0]), 0.5 * (box_min[2] + box_max[2])
    ext = Vector3(d, 0, t)
    # Platens touching the disc's outermost spheres, with the grains' friction: frictionless
    # platens let a coarse disc slide out sideways instead of splitting.
    ids = ctx.sphere_ids
    lo = min(O.bodies[i].state.pos[AXIS] - O.bodies[i].shape.radius for i in ids)
    hi = max(O.bodies[i].state.pos[AXIS] + O.bodies[i].shape.radius for i in ids)
    mat = platen_material(ctx, ctx.mat["friction_angle"])
    O.materials.append(mat)
    bottom = O.bodies.append(box((cx, lo, cz), ext, fixed=True, material=mat))
    top = O.bodies.append(box((cx, hi, cz), ext, fixed=True, material=mat))
    v = rate * d
    O.bodies[top].state.vel = Vector3(0, -v, 0)
    peak, n_max = Peak(floor=0.0), steps_for(float(cond["max_strain"]), rate)
    rows, cracks, record = ctx.results.rows, ctx.cracks, ctx.results.record

    def tick(it, time):
        cracks.update(it, len(rows))
        force = 0.5 * (O.forces.f(top)[AXIS] - O.forces.f(bottom)[AXIS])
        stress = 2.0 * force / (math.pi * d * t)
        record(axial_strain=v * time / d, axial_stress=stress, platen_force=force)
        peak.update(stress, len(rows) - 1)
        return peak.should_stop(stress, stop_fraction, cracks.broken, ctx.n_bonds) or it >= n_max

    if O.iter < n_max:
        ctx.loop.run(tick, ctx.num["record_every"])
    return {"tensile_strength": peak.value, "strain_at_peak": rows[peak.index]["axial_strain"]}
