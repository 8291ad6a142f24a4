# The specimen's grains: one sphere per packing entry, in the grains material.
import math

from yade.wrapper import O, JCFpmState
from yade.utils import sphere
from yade.minieigenHP import Vector3


def place_spheres(ctx):
    """Append the specimen's spheres; sets ctx.sphere_ids (in packing order)."""
    ids = []
    mat = ctx.grains_mat
    for x, y, z, r in ctx.spec["spheres"]:
        b = sphere((x, y, z), r, material=mat)
        if ctx.model == "jcfpm":
            b.state = JCFpmState()
            b.state.pos = Vector3(x, y, z)
            b.state.mass = mat.density * 4.0 / 3.0 * math.pi * r ** 3
            b.state.inertia = Vector3(1, 1, 1) * 0.4 * b.state.mass * r * r
        ids.append(O.bodies.append(b))
    ctx.sphere_ids = ids
