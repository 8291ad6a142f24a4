"""diagnosis.json and a report (Markdown + self-contained HTML): the verdict, the ranking in
the one measure of fit, the error history across model versions (base -> +effect) per
measurement and overall, the specimens' porosity and bond coordination number, residual
plots before and after.  An incomplete diagnosis (stopped by its budget) is written too,
marked ``"complete": false``."""
from __future__ import annotations

import json
import math
from pathlib import Path

from yadecal.calibration.report import markdown_to_html, plot_error_history
from yadecal.diagnosis.compare import plot_residuals
from yadecal.diagnosis.diagnose import required_error

VERDICT_WORDS = {"base_fits": "the base model fits", "effect_missing": "an effect is missing",
                 "unexplained": "the base does not fit and nothing in the catalogue explains it",
                 "undecided": "no verdict (not enough confirmed runs)"}


def write_diagnosis(diag, measurements, out_dir) -> Path:
    out = Path(out_dir)
    (out / "figures").mkdir(parents=True, exist_ok=True)
    (out / "diagnosis.json").write_text(json.dumps(diag.to_json(), indent=1, default=float))
    md = ["# Which physical effect is missing?", "", f"Measurements: `{measurements.path}`.", "",
          f"**Verdict: {VERDICT_WORDS[diag.verdict]}"
          + (f": {diag.missing_effect}" if diag.missing_effect else "") + ".** "
          + ("" if diag.complete else f"**Incomplete** ({diag.stopped}). ")
          + f"DEM runs for the diagnosis: {diag.dem_runs} of a budget of {diag.budget}.", ""]
    md += [f"- {w}" for w in diag.explanation]
    if diag.baseline is None:
        (out / "report.md").write_text("\n".join(md))
        (out / "report.html").write_text(markdown_to_html("\n".join(md), out))
        return out / "diagnosis.json"
    n = diag.n_quantities
    ref = diag.reference
    md += ["", "## Ranking (one measure: the rms relative error over the validation packings)", "",
           "Projected: the screen's linear projection; checked: run at the screen's optimum and "
           "re-tuned by quasi-Newton steps on one packing (what the ranking uses); confirmed: re-fitted "
           "and run on the validation packings.", "",
           "| model version | parameters | projected error | checked error | confirmed error | "
           "needed to earn its penalty | penalised score |", "|---|---|---:|---:|---:|---:|---:|",
           f"| base as given | | | | {100 * diag.baseline.error:.2f} % | | |"]
    if diag.reference_name != "base as given":
        md.append(f"| {diag.reference_name} | | | | {100 * ref.error:.2f} % | | {diag.baseline_score:.1f} |")
    for c in diag.ranking:
        s = "-" if c.screened_error is None else f"{100 * c.screened_error:.2f} %"
        ch = ("-" if c.checked_error is None else f"{100 * c.checked_error:.2f} %" if math.isfinite(c.checked_error)
              else "not physical")
        k = "-" if c.confirmed_error is None else f"{100 * c.confirmed_error:.2f} %"
        need = f"{100 * required_error(ref.error, len(c.parameters), n):.2f} %"
        b = "-" if c.score is None else f"{c.score:.1f}"
        md.append(f"| {c.effect} | {', '.join(c.parameters)} | {s} | {ch} | {k} | {need} | {b} |")
    versions = {"base": diag.baseline}
    if diag.reference_name != "base as given":
        versions[diag.reference_name] = ref
    for c in diag.ranking:
        if c.comparison is not None:
            versions[f"base + {c.effect}"] = c.comparison
    md += ["", "## Error per measurement and model version", "",
           "| measured quantity | " + " | ".join(versions) + " |", "|---|" + "---:|" * len(versions)]
    for i, row in enumerate(diag.baseline.rows):
        cells = []
        for comp in versions.values():
            e = comp.rows[i]["relative_error"]
            cells.append("-" if e is None else f"{100 * e:+.1f} %")
        md.append(f"| {row['label']} | " + " | ".join(cells) + " |")
    md += ["", "## Specimens: porosity and bond coordination number", "",
           "| model version | test | σ3 MPa | seed | spheres | porosity | bonds per sphere |",
           "|---|---|---:|---:|---:|---:|---:|"]
    for name, comp in versions.items():
        for sp in comp.specimens:
            z = sp["bond_coordination_number"]
            por = sp["porosity"]
            md.append(f"| {name} | {sp['test']} | {sp['confining_pressure_MPa']:g} | {sp['seed']} | {sp['spheres']} | "
                      f"{'-' if por is None else f'{por:.3f}'} | {'-' if z is None else f'{z:.2f}'} |")
    plot_error_history([(k, v.error) for k, v in versions.items()], out / "figures" / "error_history.png")
    plot_residuals(versions, out / "figures" / "residuals.png", "normalised residuals before and after")
    md += ["", "## Baseline findings", ""] + [f"- {f}" for f in diag.baseline.findings]
    md += ["", "![error across model versions](figures/error_history.png)", "",
           "![residuals before and after](figures/residuals.png)", ""]
    (out / "report.md").write_text("\n".join(md))
    (out / "report.html").write_text(markdown_to_html("\n".join(md), out))
    return out / "diagnosis.json"
