# Tensile tests: direct tension between glued end layers, and the Brazilian disc.
#
# The Brazilian test reports T = 2 P / (pi D t) with P the load at which the disc failed at its
# centre (curves.brazilian_failure: the tensile bonds broken within D/5 of the centre reach 1 %
# of the bonds there), "brazilian_valid" 1 when that came before either loading zone failed,
# and the peak of the whole curve as "tensile_strength_peak" (what it reported before issue 15).
import bisect
import math

from yade.wrapper import O
from yade.utils import box
from yade.minieigenHP import Vector3

import grains
from compression import steps_for
from curves import Peak, brazilian_failure, cross_section_area, tension_modulus, zone_of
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


# Each curved jaw spans the disc's rim within JAW_REACH_DEG of the loaded diameter (ISRM: the
# contact arc at failure is about 10 deg in all): a bonded disc's rim is rough at the scale of
# its spheres, and a wider jaw touches first a sphere standing out of the rim far from the
# diameter (at 15 deg the splitting cracks of 10-across discs ran up to 0.25 R beside it).
JAW_REACH_DEG = 7.5
JAW_SEGMENTS = 12                     # flat strips (two facets each) along the jaw's arc


def add_facet_contacts(ctx):
    """Let facets touch spheres: their bounding boxes and their geometry functor."""
    from yade.wrapper import Bo1_Facet_Aabb, InsertionSortCollider, InteractionLoop
    from yade.wrapper import Ig2_Facet_Sphere_ScGeom, Ig2_Facet_Sphere_ScGeom6D
    for e in O.engines:
        if isinstance(e, InsertionSortCollider):
            e.boundDispatcher.functors = list(e.boundDispatcher.functors) + [Bo1_Facet_Aabb()]
        elif isinstance(e, InteractionLoop):
            ig2 = Ig2_Facet_Sphere_ScGeom6D() if ctx.model == "cohfrict" else Ig2_Facet_Sphere_ScGeom()
            e.geomDispatcher.functors = list(e.geomDispatcher.functors) + [ig2]


def curved_jaw(ctx, mat, radius, side, cx, z0, z1):
    """An ISRM curved jaw: a cylindrical arc of facets (axis z) of the given radius, concave
    towards the disc, below it (side -1) or above it (side +1), placed as close as it can be
    without overlapping a sphere.  Returns its body ids."""
    from yade.utils import facet
    ids = ctx.sphere_ids
    d = ctx.dims[AXIS]
    reach = 0.5 * d * math.sin(math.radians(JAW_REACH_DEG))
    half_angle = math.asin(reach / radius)
    # The jaw's axis height yc, as close to the disc as no sphere overlaps the jaw: a sphere
    # facing the arc must lie inside the jaw circle (distance from the axis + its radius <= jaw
    # radius); one beside the arc must not hold the arc's edge line.
    edge = radius * math.cos(half_angle)
    bound = []
    for i in ids:
        b = O.bodies[i]
        x, y, r = abs(b.state.pos[0] - cx), b.state.pos[AXIS], b.shape.radius
        if x <= (radius - r) * math.sin(half_angle):
            bound.append(y - side * math.sqrt((radius - r) ** 2 - x * x))
        elif x - reach < r:
            bound.append(y + side * math.sqrt(r * r - min(r, x - reach) ** 2 if x > reach else r * r) - side * edge)
    yc = min(bound) if side < 0 else max(bound)
    # vertices just outside the circle, so that the flat strips touch it (a chord of the circle
    # itself would stand inside it, overlapping a sphere that touches the arc: with E_c 250 GPa
    # even 5 um overlap is a kN load at the first step)
    pts, out_r = [], radius / math.cos(half_angle / JAW_SEGMENTS)
    for k in range(JAW_SEGMENTS + 1):
        a = half_angle * (2.0 * k / JAW_SEGMENTS - 1.0)
        pts.append((cx + out_r * math.sin(a), yc + side * out_r * math.cos(a)))
    out = []
    for (xa, ya), (xb, yb) in zip(pts, pts[1:]):
        a0, a1, b0, b1 = Vector3(xa, ya, z0), Vector3(xa, ya, z1), Vector3(xb, yb, z0), Vector3(xb, yb, z1)
        out += [O.bodies.append(facet([a0, b0, b1], fixed=True, material=mat)),
                O.bodies.append(facet([a0, b1, a1], fixed=True, material=mat))]
    return out


def zone_bonds(ctx, centre, diameter):
    """Intact bonds whose contact point lies in the disc's central zone and its two loading
    zones (curves.zone_of), before loading."""
    from yade.wrapper import Sphere
    counts = {"centre": 0, "jaw": 0}
    for i in O.interactions:
        if not i.isReal:
            continue
        bonded = (not i.phys.cohesionBroken) if ctx.model == "cohfrict" else i.phys.isCohesive
        b1, b2 = O.bodies[i.id1], O.bodies[i.id2]
        if not bonded or not isinstance(b1.shape, Sphere) or not isinstance(b2.shape, Sphere):
            continue
        r1, r2 = b1.shape.radius, b2.shape.radius
        x = b1.state.pos + (b2.state.pos - b1.state.pos) * (r1 / (r1 + r2))
        zone = zone_of(x[0], x[AXIS], centre, diameter)
        if zone:
            counts[zone] += 1
    return counts


def failure_at_centre(ctx, rows, centre, diameter, bonds):
    """(curve row at which the disc failed at its centre or None, valid)."""
    cracks = ctx.cracks
    events = cracks.events if ctx.model == "cohfrict" else cracks.jcfpm_events()
    it, valid = brazilian_failure([(e[0], e[1], e[AXIS + 1], e[4]) for e in events], bonds, centre, diameter)
    if it is None or not rows:
        return None, False
    its = [s[0] for s in cracks.samples]
    k = min(bisect.bisect_left(its, it), len(its) - 1)      # the sample that found it ...
    return min(cracks.samples[k][1], len(rows) - 1), valid   # ... and the row recorded after it


def brazilian_test(ctx):
    """A disc (axis z, diameter in x-y) squeezed along y between two rigid platens
    (jaw_radius_ratio 0) or two ISRM curved jaws of radius jaw_radius_ratio x the disc's
    radius (ISRM 1978: 1.5)."""
    cond = ctx.cond
    rate = float(cond["strain_rate"])
    stop_fraction = float(cond["stop_fraction"])
    jaw_ratio = float(cond["jaw_radius_ratio"])
    d, t = ctx.dims[AXIS], ctx.dims[2]
    box_min, box_max = ctx.box_min, ctx.box_max
    cx, cz = 0.5 * (box_min[0] + box_max[0]), 0.5 * (box_min[2] + box_max[2])
    centre = (cx, 0.5 * (box_min[AXIS] + box_max[AXIS]))
    bonds = zone_bonds(ctx, centre, d)
    # Platens and jaws have the grains' friction: frictionless platens let a coarse disc slide
    # out sideways instead of splitting.
    mat = platen_material(ctx, ctx.mat["friction_angle"])
    O.materials.append(mat)
    ids = ctx.sphere_ids
    if jaw_ratio > 0:
        add_facet_contacts(ctx)
        z0, z1 = box_min[2] - 0.1 * t, box_max[2] + 0.1 * t
        bottom = curved_jaw(ctx, mat, 0.5 * jaw_ratio * d, -1, cx, z0, z1)
        top = curved_jaw(ctx, mat, 0.5 * jaw_ratio * d, +1, cx, z0, z1)
    else:                              # flat platens touching the disc's outermost spheres
        lo = min(O.bodies[i].state.pos[AXIS] - O.bodies[i].shape.radius for i in ids)
        hi = max(O.bodies[i].state.pos[AXIS] + O.bodies[i].shape.radius for i in ids)
        ext = Vector3(d, 0, t)
        bottom = [O.bodies.append(box((cx, lo, cz), ext, fixed=True, material=mat))]
        top = [O.bodies.append(box((cx, hi, cz), ext, fixed=True, material=mat))]
    v = rate * d
    for i in top:
        O.bodies[i].state.vel = Vector3(0, -v, 0)
    peak, n_max = Peak(floor=0.0), steps_for(float(cond["max_strain"]), rate)
    rows, cracks, record = ctx.results.rows, ctx.cracks, ctx.results.record

    def tick(it, time):
        cracks.update(it, len(rows))
        force = 0.5 * (sum(O.forces.f(i)[AXIS] for i in top) - sum(O.forces.f(i)[AXIS] for i in bottom))
        stress = 2.0 * force / (math.pi * d * t)
        record(axial_strain=v * time / d, axial_stress=stress, platen_force=force)
        peak.update(stress, len(rows) - 1)
        return peak.should_stop(stress, stop_fraction, cracks.broken, ctx.n_bonds) or it >= n_max

    if O.iter < n_max:
        ctx.loop.run(tick, ctx.num["record_every"])
    k, valid = failure_at_centre(ctx, rows, centre, d, bonds)
    if k is None:
        k = peak.index
    return {"tensile_strength": rows[k]["axial_stress"], "strain_at_failure": rows[k]["axial_strain"],
            "brazilian_valid": 1.0 if valid else 0.0, "tensile_strength_peak": peak.value,
            "strain_at_peak": rows[peak.index]["axial_strain"],
            "centre_zone_bonds": float(bonds["centre"]), "jaw_zone_bonds": float(bonds["jaw"])}
