# The run's outputs: the curve (one row per recorded point), cracks.csv, result.json.
import json
import math
import time

from yade.wrapper import O


class Results:
    def __init__(self, ctx):
        self.ctx = ctx
        self.rows = []

    def record(self, **row):
        """One curve point; the broken-bond counts are added.  A non-finite value fails the run."""
        row["broken_bonds_tensile"], row["broken_bonds_shear"] = self.ctx.cracks.tensile, self.ctx.cracks.shear
        self.rows.append(row)
        if self.ctx.vtk:
            self.ctx.vtk.observe(row)
        for v in row.values():
            if not math.isfinite(v):
                raise FloatingPointError("non-finite value in the recorded curve")

    def finish(self, status, properties, message=""):
        ctx, rows = self.ctx, self.rows
        try:
            ctx.cracks.update(O.iter, len(rows))
        except Exception as exc:      # the bookkeeping must never cost the run its result file
            status, message = "failed", message or "crack bookkeeping failed: %s" % exc
        ctx.cracks.write(ctx.out_dir + "/cracks.csv", rows)
        if ctx.vtk:
            try:
                ctx.vtk.finish(rows[-1] if rows else None)
            except Exception as exc:   # the snapshots must never cost the run its result
                print("VTK snapshots not finished: %s" % exc)
        properties.update({"broken_bonds_tensile": ctx.cracks.tensile, "broken_bonds_shear": ctx.cracks.shear,
                           "porosity": ctx.spec.get("porosity")})
        cols = list(rows[0].keys()) if rows else []
        with open(ctx.out_dir + "/curve.csv", "w") as f:
            f.write(",".join(cols) + "\n")
            for r in rows:
                f.write(",".join(repr(float(r[c])) for c in cols) + "\n")
        bad = [k for k, v in properties.items() if isinstance(v, float) and not math.isfinite(v)]
        if bad and status == "ok":
            status, message = "failed", "non-finite result for " + ", ".join(bad)
        json.dump({"status": status, "message": message, "properties": properties, "test": ctx.test,
                   "model": ctx.model, "n_particles": len(ctx.sphere_ids), "n_bonds": ctx.n_bonds,
                   "mean_radius": ctx.r_mean, "timestep": O.dt, "steps": O.iter,
                   "dem_time_s": time.time() - ctx.t_start,
                   "loop_python_s": ctx.loop.python_s, "loop_ticks": ctx.loop.ticks,
                   "loop_phases": ctx.loop.phases},
                  open(ctx.out_dir + "/result.json", "w"), indent=1)
        print("LAB_DONE status=%s" % status)
