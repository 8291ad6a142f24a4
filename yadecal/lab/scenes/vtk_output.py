# Runs inside YADE, imported by scenes/lab.py: 3-D snapshots of a lab test for ParaView.
#
# Asked for by run.json's "vtk": {"dir": DIR}; writes into DIR with YADE's own exporter
# (yade.export.VTKExporter, legacy .vtk files that ParaView reads as one time series):
#   specimen-spheres-0000000{1,2,3}.vtk  spheres: radius, displacement since the start (m),
#                                        stress tensor (Pa, YADE's sign: compression negative;
#                                        Love-Weber per particle, yade.utils.bodyStressTensors)
#   specimen-intrs-0000000{1,2,3}.vtk    the bonds made before loading that are still contacts:
#                                        bond_intact (1 intact, 0 broken), normal_force,
#                                        shear_force (N)
#   snapshots.json                       stage -> file label, iteration, curve row, load value
# for three stages: 1 start (bonded, before loading), 2 peak, 3 end.  The peak is the curve row
# "peak_row" when run.json gives it (yadecal re-runs a stored run, whose curve it knows, and
# the run is deterministic); without it, the last state at which the load was within
# PEAK_WINDOW of its maximum so far (re-exported each time the load has grown by that much).
# Cracks by mode come from the scene's cracks.csv (yadecal.lab.snapshots converts them).
import json
import os

from yade import O, export, utils

PEAK_WINDOW = 0.01          # the peak snapshot is within 1 % of the peak load
LOAD_COLUMNS = ("deviatoric_stress", "shear_stress", "axial_stress")   # the first one a test records
STAGES = {"start": 1, "peak": 2, "end": 3}


class Snapshots:
    def __init__(self, out_dir, model, sphere_ids, bonds, peak_row=None):
        os.makedirs(out_dir, exist_ok=True)
        self.dir, self.model, self.ids = out_dir, model, list(sphere_ids)
        self.bonds = [(i.id1, i.id2) for i in bonds if self.intact(i)]
        self.exporter = export.VTKExporter(os.path.join(out_dir, "specimen"))
        self.stages = {}
        self.rows = 0
        self.peak_row = None if peak_row is None else int(peak_row)
        self.peak = None            # load at the last peak export
        self.peak_seen = None       # largest load seen
        for i in self.ids:          # displacements are measured from here
            O.bodies[i].state.refPos = O.bodies[i].state.pos
        self.write("start", None)

    def intact(self, i):
        if self.model == "cohfrict":
            return not i.phys.cohesionBroken
        return bool(i.phys.isCohesive)

    def write(self, stage, load):
        export.yadecal_stress = utils.bodyStressTensors()   # read by the 'what' expression below
        label = STAGES[stage]
        self.exporter.exportSpheres(ids=self.ids, numLabel=label, comment="yadecal %s" % stage,
                                    what={"displacement": "b.state.pos - b.state.refPos",
                                          "stress": "yadecal_stress[b.id]"})
        present = [(a, b) for a, b in self.bonds if O.interactions.has(a, b) and O.interactions[a, b].isReal]
        export.yadecal_intact = self.intact
        if present:
            self.exporter.exportInteractions(ids=present, numLabel=label, comment="yadecal %s bonds" % stage,
                                             what={"bond_intact": "1.0 * yadecal_intact(i)",
                                                   "normal_force": "i.phys.normalForce.norm()",
                                                   "shear_force": "i.phys.shearForce.norm()"})
        self.stages[stage] = {"label": label, "iteration": O.iter, "curve_row": self.rows - 1,
                              "load": load, "bonds_initial": len(self.bonds),
                              "bonds_present": len(present),
                              "bonds_intact": sum(1 for a, b in present if self.intact(O.interactions[a, b]))}
        self.save()

    def observe(self, row):
        """One recorded curve row: re-export the peak when the load has grown enough."""
        self.rows += 1
        col = next((c for c in LOAD_COLUMNS if c in row), None)
        if col is None:
            return
        q = float(row[col])
        self.peak_seen = q if self.peak_seen is None else max(self.peak_seen, q)
        if self.peak_row is not None:
            if self.rows - 1 == self.peak_row:
                self.write("peak", {"column": col, "value": q})
            return
        if q > 0 and (self.peak is None or q > (1 + PEAK_WINDOW) * self.peak):
            self.peak = q
            self.write("peak", {"column": col, "value": q})

    def finish(self, last_row):
        col = next((c for c in LOAD_COLUMNS if c in (last_row or {})), None)
        self.write("end", {"column": col, "value": float(last_row[col])} if col else None)
        if "peak" in self.stages and self.peak_seen:
            self.stages["peak"]["load_max"] = self.peak_seen
            self.save()

    def save(self):
        with open(os.path.join(self.dir, "snapshots.json"), "w") as f:
            json.dump({"model": self.model, "stages": self.stages,
                       "peak_window": PEAK_WINDOW}, f, indent=1)


def snapshots(request, model, sphere_ids, bonds):
    """A Snapshots writer if run.json asked for one ({"dir": ...}), else None."""
    if not request:
        return None
    return Snapshots(request["dir"], model, sphere_ids, bonds, request.get("peak_row"))
