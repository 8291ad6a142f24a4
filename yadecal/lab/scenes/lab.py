# YADE scene: one virtual laboratory test on a bonded-particle specimen.
#
# Run by yadecal (yadecal.lab.engines.yade) as   python3 scenes/lab.py RUN.json
# with YADE imported as a library (no launcher, so no remote console or XML-RPC server);
# `yade -n -x -j1 scenes/lab.py RUN.json` runs it too.  RUN.json: see run_file.py.
# The load axis is y (YADE's TriaxialStressController convention: bottom/top walls are y).
# Stresses and strains are reported compression-positive (rock mechanics convention).
#
# One module per job, beside this file:
#   guard        the scene dies with its parent         run_file   the run's data
#   materials    materials and contact laws             grains     the specimen's spheres
#   joints       smooth-joint marking (jcfpm)           bonding    bonds and their strengths
#   cracks       broken-bond bookkeeping                loop       the loading loop inside YADE
#   curves       curve analysis, shared with yadecal.refdem (no yade)
#   results      curve.csv, cracks.csv, result.json
#   compression, tension, shear: the tests
# A per-run feature is one module plus one call below (e.g. an engine added to O.engines
# after the bonds are made, or a different grain shape in place of grains.place_spheres).
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(sys.argv[0])))   # the scene's own modules

import guard  # noqa: E402,F401  (first: never outlive the orchestrator)
import time  # noqa: E402

from yade.wrapper import O, NewtonIntegrator  # noqa: E402
from yade.utils import PWaveTimeStep  # noqa: E402

import bonding  # noqa: E402
import grains  # noqa: E402
import joints  # noqa: E402
import materials  # noqa: E402
import vtk_output  # noqa: E402  (3-D snapshots for ParaView, when the run file asks for them)
from compression import compression_test  # noqa: E402
from cracks import CrackCounter  # noqa: E402
from loop import Loop  # noqa: E402
from results import Results  # noqa: E402
from run_file import Run  # noqa: E402
from shear import direct_shear_test  # noqa: E402
from tension import brazilian_test, direct_tension_test  # noqa: E402

TESTS = {"ucs": compression_test, "triaxial_compression": compression_test,
         "triaxial_extension": compression_test, "uniaxial_strain": compression_test,
         "direct_tension": direct_tension_test, "brazilian": brazilian_test,
         "direct_shear": direct_shear_test}


class Scene:
    """What every module of the scene shares: the run's data, the specimen, the materials and
    laws, the bookkeeping.  Filled in order by the steps below."""

    def __init__(self, run):
        self.t_start = time.time()
        self.run = run
        self.model, self.test = run.model, run.test
        self.mat, self.cond, self.num = run.material, run.conditions, run.numerics
        self.spec, self.out_dir = run.specimen, run.out_dir
        self.box_min, self.box_max = self.spec["box_min"], self.spec["box_max"]
        self.dims = [self.box_max[i] - self.box_min[i] for i in range(3)]
        radii = [r for _, _, _, r in self.spec["spheres"]]
        self.r_mean = sum(radii) / len(radii)
        self.sphere_ids, self.n_bonds = [], 0
        self.loop = Loop()
        self.results = Results(self)
        self.cracks = None
        self.vtk = None              # vtk_output.Snapshots when the run file has "vtk"


def build(ctx):
    """Materials, spheres, joints, engines, time step, bonds."""
    ctx.grains_mat, ctx.walls_mat = materials.materials(ctx)
    O.materials.append(ctx.grains_mat)
    O.materials.append(ctx.walls_mat)
    grains.place_spheres(ctx)
    joints.mark_run_joints(ctx)
    O.engines = materials.engines(ctx, float(ctx.num["bond_detection_factor"])) + [
        NewtonIntegrator(damping=float(ctx.num["damping"]), label="newton")]
    O.dt = float(ctx.num["timestep_safety"]) * PWaveTimeStep()
    bonding.bond(ctx)
    ctx.cracks = CrackCounter(ctx)


def main(path):
    ctx = Scene(Run(path))
    build(ctx)
    # Per-run features go here, one module and one call each (e.g. an output recorder added to
    # O.engines: the tests insert their controllers before the NewtonIntegrator, and the
    # loading loop's PyRunner goes last).
    ctx.vtk = vtk_output.snapshots(ctx.run.extras.get("vtk"), ctx.model, ctx.sphere_ids,
                                   [i for i in O.interactions if i.isReal])
    try:
        if ctx.test not in TESTS:
            raise ValueError("unknown test %r" % ctx.test)
        ctx.results.finish("ok", TESTS[ctx.test](ctx))
    except Exception as exc:  # recorded as a failed run; the orchestrator keeps the batch going
        import traceback
        traceback.print_exc()
        ctx.results.finish("failed", {}, "%s: %s" % (type(exc).__name__, exc))


if __name__ == "__main__":      # also under the yade launcher, which runs scripts as __main__
    main(sys.argv[1])
