"""diagnosis.json and a report (Markdown + self-contained HTML): error history across model
versions (base -> +effect) per measurement and overall, residual plots before and after."""
from __future__ import annotations

import json
from pathlib import Path

from yadecal.diagnosis.compare import plot_residuals
from yadecal.calibration.report import markdown_to_html, plot_error_history


def write_diagnosis(diag, measurements, out_dir) -> Path:
    out = Path(out_dir)
    (out / "figures").mkdir(parents=True, exist_ok=True)
    (out / "diagnosis.json").write_text(json.dumps(diag.to_json(), indent=1, default=float))
    versions = {"base": diag.baseline}
    for c in diag.ranking:
        if c.comparison is not None:
            versions[f"base + {c.effect}"] = c.comparison
    md = ["# Which physical effect is missing?", "", f"Measurements: `{measurements.path}`.", "",
          f"**Missing effect: {diag.missing_effect or 'none'}.** DEM runs for the diagnosis: {diag.dem_runs}.", ""]
    md += [f"- {w}" for w in diag.explanation]
    md += ["", "## Ranking", "", "| effect | parameters | screened error | confirmed error | BIC |",
           "|---|---|---:|---:|---:|",
           f"| base model | | | {100 * diag.baseline_error:.2f} % | {diag.baseline_score:.1f} |"]
    for c in diag.ranking:
        s = "-" if c.screened_error is None else f"{100 * c.screened_error:.2f} %"
        k = "-" if c.confirmed_error is None else f"{100 * c.confirmed_error:.2f} %"
        b = "-" if c.score is None else f"{c.score:.1f}"
        md.append(f"| {c.effect} | {', '.join(c.parameters)} | {s} | {k} | {b} |")
    md += ["", "## Error per measurement and model version", "",
           "| measured quantity | " + " | ".join(versions) + " |", "|---|" + "---:|" * len(versions)]
    for n, row in enumerate(diag.baseline.rows):
        cells = []
        for comp in versions.values():
            e = comp.rows[n]["relative_error"]
            cells.append("-" if e is None else f"{100 * e:+.1f} %")
        md.append(f"| {row['label']} | " + " | ".join(cells) + " |")
    plot_error_history([(k, v.error) for k, v in versions.items()], out / "figures" / "error_history.png")
    plot_residuals(versions, out / "figures" / "residuals.png", "normalised residuals before and after")
    md += ["", "## Baseline findings", ""] + [f"- {f}" for f in diag.baseline.findings]
    md += ["", "![error across model versions](figures/error_history.png)", "",
           "![residuals before and after](figures/residuals.png)", ""]
    (out / "report.md").write_text("\n".join(md))
    (out / "report.html").write_text(markdown_to_html("\n".join(md), out))
    return out / "diagnosis.json"
