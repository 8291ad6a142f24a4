"""What a user looks at: curve targets, VTK snapshots of a run, and the calibration report
rendered by a real headless browser (Debian's chromium, installed by setup.sh).

The engine part is one small calibration on real YADE (150 spheres, UCS only, two free
parameters, a central composite design) against the tutorial's twin data: made by YADE with
bonds across gaps, which this model lacks, on H/D 2.5 cylinders and packings 101-103 that the
calibration never uses, with 2 % noise (workflows/tutorial_data.py).  Its report must render:
the browser's DOM holds the first screen, the details are collapsed, the images are decoded,
and the screenshot is not blank."""
import csv
import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from PIL import Image

from yadecal.calibration.curves import (Curve, FEATURES, curve_misfit, curve_targets, features, seed_band,
                                        with_curve_targets)
from yadecal.calibration.measurements import MeasurementError, Measurements, load_measurements
from yadecal.calibration.report import markdown_to_html

ROOT = Path(__file__).resolve().parents[1]
TUTORIAL = ROOT / "docs" / "tutorial"
CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync"]


# ------------------------------------------------------------------------------------------
# Curves (no engine)
# ------------------------------------------------------------------------------------------
def triangle(peak_strain=0.004, peak=100e6, drop_strain=0.0002, power=1.0):
    """Rises as (e/ep)^power to the peak, then falls linearly by 20 % over drop_strain x 2."""
    e1 = np.linspace(0, peak_strain, 101)
    e2 = peak_strain + np.linspace(0, 2 * drop_strain, 21)[1:]
    s = np.concatenate([peak * (e1 / peak_strain) ** power, peak * (1 - 0.1 * (e2 - peak_strain) / drop_strain)])
    return Curve(np.concatenate([e1, e2]), s)


def test_curve_features_known_values():
    f = features(triangle())
    assert f["strain_at_peak"] == pytest.approx(0.004)
    assert f["prepeak_shape"] == pytest.approx(0.5, abs=1e-3)          # a straight line to the peak
    assert f["postpeak_drop"] == pytest.approx(0.0002 / 0.004, rel=1e-6)  # 10 % lost over 0.2 permille
    assert features(triangle(power=0.5))["prepeak_shape"] == pytest.approx(2 / 3, abs=2e-3)   # bends over
    assert features(triangle(power=2.0))["prepeak_shape"] == pytest.approx(1 / 3, abs=2e-3)   # stiffens
    rising = Curve(np.linspace(0, 0.01, 50), np.linspace(0, 1e8, 50))
    assert np.isnan(features(rising)["postpeak_drop"])                  # never falls: undefined


def test_curve_misfit_per_segment_on_a_common_strain_axis():
    a = triangle()
    assert curve_misfit(a, a) == {"common_strain_max": pytest.approx(a.strain.max()), "pre_peak": 0.0,
                                  "post_peak": 0.0, "whole": 0.0}
    scaled = Curve(a.strain, 1.1 * a.stress)                  # 10 % too strong everywhere
    m = curve_misfit(scaled, a)
    assert 0.02 < m["pre_peak"] < 0.1 and 0.09 < m["post_peak"] < 0.1
    short = Curve(a.strain[:60], a.stress[:60])               # stops before the peak
    m = curve_misfit(short, a)
    assert m["common_strain_max"] == pytest.approx(a.strain[59]) and np.isnan(m["post_peak"])
    band = seed_band([a, scaled, short])
    assert band["strain"].max() == pytest.approx(a.strain[59])
    assert np.all(band["low"] <= band["mean"]) and np.all(band["mean"] <= band["high"])


def test_measured_curve_becomes_targets_and_a_bad_curve_is_named(tmp_path):
    meas = load_measurements(TUTORIAL / "measurements.csv")
    targets = curve_targets(meas)
    assert {t.property for t in targets} == set(FEATURES)
    assert all(t.condition == ("ucs", 0.0, None) for t in targets)
    both = with_curve_targets(meas)
    assert len(both) == len(meas) + 3 and len({m.key for m in both}) == len(both)
    peak = next(t for t in targets if t.property == "strain_at_peak")
    assert peak.to_display(peak.value) == pytest.approx(1e3 * peak.value)    # shown in permille
    (tmp_path / "rising.csv").write_text("axial_strain,axial_stress_MPa\n0,0\n0.001,10\n0.002,20\n0.003,30\n")
    (tmp_path / "m.csv").write_text("test,confining_pressure_MPa,property,value,unit,curve\n"
                                    "ucs,0,peak_stress,30,MPa,rising.csv\n")
    with pytest.raises(MeasurementError, match="rising.csv: curve postpeak_drop undefined"):
        curve_targets(load_measurements(tmp_path / "m.csv"))


def test_vtk_needs_yade():
    from yadecal.cli.main import main
    res = CliRunner().invoke(main, ["run", "triaxial_compression", "--engine", "liggghts", "--vtk", "x"])
    assert res.exit_code == 2 and "--vtk writes YADE snapshots: it needs --engine yade" in res.output


def test_markdown_becomes_html_with_lists_tables_and_details(tmp_path):
    page = markdown_to_html("# T\n\n- a\n- b\n\n| x | y |\n|---|---:|\n| 1 | 2 |\n\n<details>\n<summary>more"
                            "</summary>\n\n**bold**\n\n</details>\n", tmp_path)
    assert "<ul>\n<li>a</li>\n<li>b</li>\n</ul>" in page
    assert "<table>" in page and "<td style=\"text-align:right\">2</td>" in page
    assert "<details>" in page and "<strong>bold</strong>" in page


def test_importing_the_plots_leaves_the_backend_alone():
    code = ("import matplotlib; matplotlib.use('pdf'); import yadecal.calibration.report, "
            "yadecal.rockmass.dfn_plots, yadecal.rockmass.crack_plots, yadecal.stats.rsm_plots; "
            "print(matplotlib.get_backend())")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "pdf"


# ------------------------------------------------------------------------------------------
# VTK snapshots (real YADE)
# ------------------------------------------------------------------------------------------
def read_vtk(path):
    """A snapshot file read by VTK itself (the library ParaView is built on): (points, arrays)."""
    from vtkmodules.util.numpy_support import vtk_to_numpy
    from vtkmodules.vtkIOLegacy import vtkPolyDataReader
    from vtkmodules.vtkIOXML import vtkXMLUnstructuredGridReader
    if str(path).endswith(".vtk"):
        reader = vtkPolyDataReader()
        reader.ReadAllScalarsOn()
        reader.ReadAllVectorsOn()
        reader.ReadAllTensorsOn()
    else:
        reader = vtkXMLUnstructuredGridReader()
    reader.SetFileName(str(path))
    reader.Update()
    data = reader.GetOutput()
    arrays = {}
    for fields in (data.GetPointData(), data.GetCellData()):
        for i in range(fields.GetNumberOfArrays()):
            arrays[fields.GetArrayName(i)] = vtk_to_numpy(fields.GetArray(i))
    pts = data.GetPoints()
    return (vtk_to_numpy(pts.GetData()) if pts is not None else np.zeros((0, 3))), arrays


def test_vtk_snapshots_of_a_ucs_run_through_the_cli(lab, tmp_path):
    from yadecal.cli.main import main
    out = tmp_path / "vtk"
    res = CliRunner().invoke(main, ["run", "ucs", "--particles", "150", "--store", str(lab.store.root),
                                    "--vtk", str(out), "--json", str(tmp_path / "r.json")])
    assert res.exit_code == 0, res.output
    assert "VTK ucs:" in res.output and "peak (iteration" in res.output
    snap = json.loads((out / "snapshots.json").read_text())
    assert snap["reproduced"] is True                          # the snapshot run retraced the stored one
    stored = json.loads((tmp_path / "r.json").read_text())["properties"]
    stages = snap["stages"]
    assert stages["peak"]["load"]["value"] == pytest.approx(stored["deviatoric_peak"], rel=1e-12)
    assert stages["start"]["iteration"] < stages["peak"]["iteration"] < stages["end"]["iteration"]
    points, arrays = read_vtk(out / "specimen-spheres-00000003.vtk")
    assert len(points) == stored["n_particles"]
    assert arrays["displacement"].shape == (len(points), 3) and np.abs(arrays["displacement"]).max() > 0
    assert arrays["stress"].shape == (len(points), 9)
    _, start = read_vtk(out / "specimen-spheres-00000001.vtk")
    assert np.abs(start["displacement"]).max() == 0            # displacements count from the start
    _, bonds = read_vtk(out / "specimen-intrs-00000003.vtk")
    intact = bonds["bond_intact"]
    assert set(np.unique(intact)) <= {0.0, 1.0} and intact.sum() == stages["end"]["bonds_intact"]
    _, bonds0 = read_vtk(out / "specimen-intrs-00000001.vtk")
    assert len(bonds0["bond_intact"]) == stages["start"]["bonds_initial"] and bonds0["bond_intact"].all()
    with open(out / "cracks.csv", newline="") as fh:
        cracks = list(csv.DictReader(fh))
    assert len(cracks) == stored["broken_bonds_tensile"] + stored["broken_bonds_shear"] > 0
    points, end = read_vtk(out / "cracks-00000003.vtu")
    assert len(points) == len(cracks)
    assert (end["mode"] == 1).sum() == stored["broken_bonds_tensile"]
    points, _ = read_vtk(out / "cracks-00000001.vtu")
    assert len(points) == 0                                    # nothing broken before loading


# ------------------------------------------------------------------------------------------
# The report of a real calibration, in a real browser
# ------------------------------------------------------------------------------------------
PROJECT = """model: cohfrict
free: {bond_tensile_strength: [10.0e6, 40.0e6], contact_modulus: [10.0e9, 40.0e9]}
fixed: {stiffness_ratio: 2.0, friction_angle: 30.0}
tied: {bond_shear_strength: {to: bond_tensile_strength, factor: 1.0}}
specimen: {n_particles: 150}
design: {kind: central_composite, centre_points: 1}
max_iterations: 1
engine: {workers: 1}
"""


@pytest.fixture(scope="module")
def calibration(lab, tmp_path_factory):
    """``yadecal calibrate --fit-curves --vtk`` on the tutorial's UCS peak (with its curve) and E."""
    from yadecal.cli.main import main
    work = tmp_path_factory.mktemp("calibration")
    with open(TUTORIAL / "measurements.csv", newline="") as fh:
        rows = [r for r in csv.DictReader(fh) if r["test"] == "ucs" and r["property"] in ("peak_stress", "youngs_modulus")]
    with open(work / "measurements.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    shutil.copy(TUTORIAL / "ucs_curve.csv", work / "ucs_curve.csv")
    (work / "project.yaml").write_text(PROJECT)
    out = work / "out"
    res = CliRunner().invoke(main, ["calibrate", "--measurements", str(work / "measurements.csv"),
                                    "--project", str(work / "project.yaml"), "--fit-curves",
                                    "--vtk", str(work / "vtk"), "--store", str(lab.store.root),
                                    "--out", str(out), "--quiet"])
    assert res.exit_code == 0, res.output
    return json.loads((out / "calibration.json").read_text()), out / "report.md", out / "report.html", work, res.output


def test_calibrate_with_curve_targets_and_vtk(calibration):
    cal, md, _, work, output = calibration
    keys = {r["key"] for r in cal["comparison"]}
    assert {"ucs_p0_prepeak_shape", "ucs_p0_strain_at_peak", "ucs_p0_postpeak_drop"} <= keys
    assert "VTK ucs 0 MPa:" in output
    snap = json.loads((work / "vtk" / "ucs_0MPa" / "snapshots.json").read_text())
    assert snap["reproduced"] is True and set(snap["stages"]) == {"start", "peak", "end"}
    assert "3-D snapshots for ParaView" in md.read_text()


def test_a_curve_that_cannot_be_a_target_stops_before_any_run(tmp_path):
    from yadecal.cli.main import main
    (tmp_path / "rising.csv").write_text("axial_strain,axial_stress_MPa\n0,0\n0.001,10\n0.002,20\n0.003,30\n")
    (tmp_path / "m.csv").write_text("test,confining_pressure_MPa,property,value,unit,curve\n"
                                    "ucs,0,peak_stress,30,MPa,rising.csv\n")
    (tmp_path / "p.yaml").write_text(PROJECT)
    res = CliRunner().invoke(main, ["calibrate", "--measurements", str(tmp_path / "m.csv"), "--project",
                                    str(tmp_path / "p.yaml"), "--fit-curves", "--store", str(tmp_path / "store"),
                                    "--out", str(tmp_path / "out")])
    assert res.exit_code == 2 and "rising.csv: curve postpeak_drop undefined" in res.output
    assert not (tmp_path / "store" / "runs").exists() or not any((tmp_path / "store" / "runs").iterdir())


def browser(*args, tmp):
    exe = shutil.which("chromium")
    assert exe, "chromium is not installed: run `bash setup.sh install`, which installs it"
    cmd = [exe, *CHROMIUM_FLAGS, f"--user-data-dir={tmp / 'profile'}", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120)


def test_report_first_screen_and_units(calibration):
    cal, md, _, _, _ = calibration
    text = md.read_text()
    head = text.split("## Measured vs simulated")[0]
    for part in ("**Calibrated:**", "**How well:**", "**What failed:**", "**Next:**", "seed"):
        assert part in head
    assert "GPa" in head and "MPa" in head
    shown = text.split("<details>")[0] + text.split("Micro-parameters found")[1].split("</details>")[0]
    assert "e+" not in shown and "e-0" not in shown           # field units, not Pa with exponents
    assert len([line for line in head.splitlines() if line.strip()]) <= 6     # a title and four lines
    assert "| ucs: strain_at_peak [‰] |" in text and "pre-peak" in text
    assert f"| ucs 0 MPa | {cal['project']['validation_seeds']} |" in text     # misfit over every seed
    assert text.count("<details>") == text.count("</details>") >= 4
    assert text.index("<details>") > text.index("## Stress–strain curves")


def test_report_renders_in_a_headless_browser(calibration, tmp_path):
    cal, md, html, _, _ = calibration
    probe = tmp_path / "probe.html"        # the report plus a script that writes what the browser laid out
    probe.write_text(html.read_text().replace(
        "</body>", "<script>const b=document.body; b.dataset.height=Math.round(b.getBoundingClientRect().height);"
                   "b.dataset.images=[...document.images].filter(i=>i.complete&&i.naturalWidth>100).length;"
                   "b.dataset.openDetails=[...document.querySelectorAll('details')].filter(d=>d.open).length;"
                   "b.dataset.details=document.querySelectorAll('details').length;</script></body>"))
    dom = browser("--dump-dom", "--virtual-time-budget=5000", probe.as_uri(), tmp=tmp_path)
    assert dom.returncode == 0, dom.stderr[-2000:]
    body_tag = re.search(r"<body[^>]*>", dom.stdout).group(0)
    attrs = dict(re.findall(r'data-([a-z-]+)="([^"]*)"', body_tag))
    n_img_visible = md.read_text().split("<details>")[0].count("![")
    assert int(attrs["images"]) >= n_img_visible >= 2             # curves and the failed specimen decoded
    assert int(attrs["details"]) >= 4 and int(attrs["open-details"]) == 0
    assert int(attrs["height"]) > 1500                             # a laid-out page, not an empty one
    assert "How well:" in dom.stdout and "<ul>" in dom.stdout
    shot = tmp_path / "report.png"
    res = browser(f"--screenshot={shot}", "--window-size=1100,1400", "--hide-scrollbars", html.as_uri(), tmp=tmp_path)
    assert shot.exists(), res.stderr[-2000:]
    img = np.asarray(Image.open(shot).convert("L"), dtype=float)
    assert img.shape == (1400, 1100)
    dark = (img < 128).mean()
    assert 0.005 < dark < 0.5                                      # text and figures on a white page
    rows_with_ink = (img < 200).any(axis=1).mean()
    assert rows_with_ink > 0.3                                     # ink all down the first screen
    keep = ROOT / "out" / "test_report"                             # kept for a human to look at
    keep.mkdir(parents=True, exist_ok=True)
    shutil.copy(shot, keep / "report_screenshot.png")


def test_report_and_compare_call_a_miss_alike():
    from yadecal.calibration import report
    from yadecal.diagnosis import compare
    assert report.Z_FAIL == compare.Z_FAIL


def fake_calibration(rows, parameters, free):
    from types import SimpleNamespace as NS
    project = NS(model="cohfrict", specimen=NS(shape="prism", n_particles=500), tolerance=0.05,
                 validation_seeds=3, free=free)
    return NS(project=project, parameters=parameters, comparison=rows, error=0.2, iterations=[],
              measurements=Measurements(rows=[], path="m.csv"))


def row(label, measured, simulated, sd, measured_std=None, unit="MPa"):
    return {"label": label, "test": label.split(":")[0], "unit": unit, "measured": measured,
            "simulated": simulated, "simulated_std": sd, "measured_std": measured_std,
            "relative_error": (simulated - measured) / measured}


def test_first_screen_says_what_failed_and_what_to_do():
    from yadecal.calibration.report import first_screen
    free = {"bond_tensile_strength": (10e6, 40e6), "contact_modulus": (10e9, 40e9)}
    cal = fake_calibration([row("ucs: peak_stress", 100.0, 60.0, 3.0, 2.0), row("ucs: youngs_modulus", 20.0, 21.5, 2.0,
                                                                                   unit="GPa")],
                           {"bond_tensile_strength": 40e6, "contact_modulus": 21e9}, free)
    text = "\n".join(first_screen(cal))
    assert "bond_tensile_strength = 40 MPa, contact_modulus = 21 GPa" in text
    assert "ucs: peak_stress -40 % (60 ± 3 vs 100 MPa, z -11.1)" in text            # a real miss
    assert "within the scatter: ucs: youngs_modulus +8 %" in text                  # a miss within the scatter
    assert "bond_tensile_strength (upper bound)" in text and "Widen the range of bond_tensile_strength" in text
    assert "yadecal diagnose" in text
    good = fake_calibration([row("ucs: peak_stress", 100.0, 101.0, 3.0)], {"bond_tensile_strength": 25e6,
                                                                            "contact_modulus": 21e9}, free)
    text = "\n".join(first_screen(good))
    assert "No quantity is outside the tolerance" in text and "Use these micro-parameters" in text
    assert "diagnose" not in text and "Widen" not in text


def test_first_screen_says_whether_the_match_holds_on_packings_no_step_ran_on():
    from yadecal.calibration.report import first_screen
    free = {"bond_tensile_strength": (10e6, 40e6), "contact_modulus": (10e9, 40e9)}
    good = fake_calibration([row("ucs: peak_stress", 100.0, 101.0, 3.0)], {"bond_tensile_strength": 25e6,
                                                                            "contact_modulus": 21e9}, free)
    good.unseen = {"packings": [4, 5], "rows": [row("ucs: peak_stress", 100.0, 118.0, 4.0)], "error": 0.18,
                   "pooled_rows": [row("ucs: peak_stress", 100.0, 108.0, 9.0)], "pooled_error": 0.08,
                   "pooled_packings": 5, "within_tolerance": False}
    text = "\n".join(first_screen(good))
    assert ("**On packings no step ran on** (seeds 4, 5): rms relative error 18.0 %; over all 5 packings "
            "**8.0 %**") in text
    assert "does **not** hold (ucs: peak_stress +8 %" in text and "more validation packings" in text
    good.unseen = {"packings": [4, 5], "note": "not run: the answer on packings 4–5 needs 2 new DEM runs, 0 left"}
    assert "**On packings no step ran on:** not run: the answer on packings 4–5 needs 2" in "\n".join(first_screen(good))
