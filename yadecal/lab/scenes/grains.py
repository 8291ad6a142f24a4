# The specimen's grains: one sphere per packing entry, in the grains material; or, when the
# specimen file gives each sphere its grain ("clumps", the grain_shape effect), rigid YADE
# clumps of overlapping spheres (Cho, Martin & Sego 2007).  Spheres of one clump never
# interact (YADE's collider skips them), so bonds form only between different grains.
import math

from yade.wrapper import O, JCFpmState
from yade.utils import sphere
from yade.minieigenHP import Vector3


def place_spheres(ctx):
    """Append the specimen's spheres; sets ctx.sphere_ids (in packing order) and
    ctx.clump_ids (the clump bodies, empty without grain shape)."""
    ids = []
    mat = ctx.grains_mat
    grain_of = ctx.spec.get("clumps")
    ctx.clump_ids = []
    if grain_of is not None:
        if ctx.model != "cohfrict":
            raise ValueError("grain shape (clumps) needs the cohfrict model")
        return place_clumps(ctx, grain_of)
    for x, y, z, r in ctx.spec["spheres"]:
        b = sphere((x, y, z), r, material=mat)
        if ctx.model == "jcfpm":
            b.state = JCFpmState()
            b.state.pos = Vector3(x, y, z)
            b.state.mass = mat.density * 4.0 / 3.0 * math.pi * r ** 3
            b.state.inertia = Vector3(1, 1, 1) * 0.4 * b.state.mass * r * r
        ids.append(O.bodies.append(b))
    ctx.sphere_ids = ids


def place_clumps(ctx, grain_of):
    members = {}
    for k, g in enumerate(grain_of):
        members.setdefault(g, []).append(k)
    ids = [None] * len(grain_of)
    for g, ks in members.items():
        bodies = [sphere(tuple(ctx.spec["spheres"][k][:3]), ctx.spec["spheres"][k][3], material=ctx.grains_mat)
                  for k in ks]
        if g < 0 or len(ks) == 1:
            new = [O.bodies.append(b) for b in bodies]
        else:      # mass and inertia of the union of the spheres (overlaps counted once)
            clump, new = O.bodies.appendClumped(bodies, discretization=10)
            ctx.clump_ids.append(clump)
        for k, i in zip(ks, new):
            ids[k] = i
    ctx.sphere_ids = ids


def driven(ids):
    """The bodies to block or move for the spheres ``ids``: a clump member is moved by its clump."""
    return sorted({O.bodies[i].clumpId if O.bodies[i].isClumpMember else i for i in ids})


def whole_grains(ids):
    """``ids`` plus every other sphere of the clumps they belong to (a rigid grain is clamped whole)."""
    clumps = {O.bodies[i].clumpId for i in ids if O.bodies[i].isClumpMember}
    extra = [m for c in clumps for m in O.bodies[c].shape.members.keys()]
    return sorted(set(ids) | set(extra))
