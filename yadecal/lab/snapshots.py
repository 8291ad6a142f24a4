"""3-D snapshots of a lab test for ParaView: the specimen at the start, at the peak and at the end.

>>> out = record_snapshots(lab, request, "vtk/ucs")                  # doctest: +SKIP
>>> out.files, out.reproduced

The run itself comes from the laboratory (served by the run store when it was done before).
The snapshots come from a second YADE run of the same run file with the scene's snapshot
writer switched on (``scenes/vtk_output.py``: spheres with displacement and stress, bonds
intact and broken, through YADE's ``export.VTKExporter``).  A YADE run on one thread is
deterministic, so the second run retraces the stored one; that is checked, not assumed: its
properties must equal the stored ones (``reproduced``), and its peak is exported at the
stored curve's peak row.  The cracks by mode (the scene's ``cracks.csv``: JCFpm's own crack
records, or for CohFrictMat the broken-bond records the scene keeps) go into one VTU point
file per stage through meshio.
"""
from __future__ import annotations

import csv
import json
import math
import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

from yadecal.lab import resources

LOAD_COLUMNS = ("deviatoric_stress", "shear_stress", "axial_stress")   # as in scenes/vtk_output.py
MODES = {"tensile": 1, "shear": 0}       # JCFpm's crack type numbers


@dataclass
class Snapshots:
    directory: Path
    run_key: str
    stages: dict                     # stage -> iteration, curve row, load, bond counts
    files: list = field(default_factory=list)
    reproduced: bool = False         # the snapshot run gave the stored run's properties
    message: str = ""

    def to_json(self) -> dict:
        return {"directory": str(self.directory), "run_key": self.run_key, "stages": self.stages,
                "files": [str(f) for f in self.files], "reproduced": self.reproduced, "message": self.message}


def peak_row(curve_path) -> int | None:
    """Index of the row where a stored curve's load (the scene's own peak column) is largest."""
    if not curve_path or not Path(curve_path).exists():
        return None
    with open(curve_path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    col = next((c for c in LOAD_COLUMNS if rows and c in rows[0]), None)
    if col is None:
        return None
    values = [float(r[col]) for r in rows]
    return max(range(len(values)), key=values.__getitem__)


def read_cracks(path) -> list[dict]:
    """cracks.csv rows: iteration, x, y, z (m), mode, and the strain column."""
    if not Path(path).exists():
        return []
    with open(path, newline="") as fh:
        return [dict(r) for r in csv.DictReader(fh)]


def cracks_to_vtk(cracks_csv, stages: dict, out_dir) -> list[Path]:
    """One VTU point file per stage, ``cracks-<label>.vtu``: the cracks that had formed by the
    stage's iteration, with point data mode (1 tensile, 0 shear) and iteration."""
    import meshio
    import numpy as np
    rows = read_cracks(cracks_csv)
    out = []
    for stage, info in sorted(stages.items(), key=lambda kv: kv[1]["label"]):
        now = [r for r in rows if int(r["iteration"]) <= int(info["iteration"])]
        points = np.array([[float(r["x"]), float(r["y"]), float(r["z"])] for r in now]).reshape(-1, 3)
        mesh = meshio.Mesh(points, [("vertex", np.arange(len(now)).reshape(-1, 1))],
                           point_data={"mode": np.array([MODES[r["mode"]] for r in now], dtype=float),
                                       "iteration": np.array([int(r["iteration"]) for r in now], dtype=float)})
        path = Path(out_dir) / f"cracks-{int(info['label']):08d}.vtu"
        mesh.write(path)
        info["cracks"] = len(now)
        out.append(path)
    return out


def same_properties(stored: dict, again: dict, rel: float = 1e-9) -> bool:
    """Every number the snapshot run's scene reported equals the stored run's."""
    keys = [k for k, v in again.items() if isinstance(v, (int, float)) and not isinstance(v, bool)]
    for k in keys:
        x, y = again[k], stored.get(k)
        if not isinstance(y, (int, float)):
            return False
        if not (math.isclose(x, y, rel_tol=rel, abs_tol=1e-300) or (math.isnan(x) and math.isnan(y))):
            return False
    return bool(keys)


def record_snapshots(lab, request, out_dir, timeout: float | None = None) -> Snapshots:
    """Run (or fetch) ``request`` and write its VTK snapshots into ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    res = lab.run(request)
    run_file = lab.store.run_dir(res.key) / "run.json"
    if not res.ok:
        return Snapshots(out, res.key, {}, message=f"run {res.key} failed ({res.message}): no snapshots")
    if not run_file.exists():
        return Snapshots(out, res.key, {}, message=f"{run_file} is missing (store without run folders): "
                                                   "no snapshots")
    run = json.loads(run_file.read_text())
    with tempfile.TemporaryDirectory(prefix="yadecal-vtk-", dir=lab.store.root) as tmp:
        run.update(out_dir=tmp, vtk={"dir": str(out.resolve()), "peak_row": peak_row(res.curve)})
        Path(tmp, "run.json").write_text(json.dumps(run, indent=1))
        outcome = lab.engine.run_script(resources.scene("lab.py"), Path(tmp, "run.json"), Path(tmp), timeout=timeout)
        result_file = Path(tmp, "result.json")
        if not result_file.exists():
            return Snapshots(out, res.key, {}, message=f"snapshot run wrote no result (exit {outcome.returncode}):\n"
                                                       f"{outcome.log_tail}")
        again = json.loads(result_file.read_text())
        for name in ("cracks.csv", "curve.csv"):
            if Path(tmp, name).exists():
                shutil.copy(Path(tmp, name), out / name)
    manifest = json.loads((out / "snapshots.json").read_text())
    stages = manifest["stages"]
    files = sorted(out.glob("specimen-*.vtk"))
    files += cracks_to_vtk(out / "cracks.csv", stages, out)
    reproduced = same_properties(res.properties, dict(again.get("properties", {}), steps=again.get("steps")))
    snap = Snapshots(out, res.key, stages, files, reproduced,
                     "" if reproduced else "the snapshot run did not reproduce the stored run's properties")
    (out / "snapshots.json").write_text(json.dumps({**manifest, **snap.to_json()}, indent=1))
    return snap


def folder_name(label: str) -> str:
    """'triaxial_compression 5 MPa' -> 'triaxial_compression_5MPa' (a folder per run)."""
    return "_".join(label.replace(" MPa", "MPa").split())


def record_many(lab, requests: dict, out_dir, timeout: float | None = None) -> dict:
    """Snapshots of several runs, label -> request, each in its own folder of ``out_dir``."""
    return {label: record_snapshots(lab, req, Path(out_dir) / folder_name(label), timeout)
            for label, req in requests.items()}
