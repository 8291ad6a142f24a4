"""Calibration report: Markdown plus a self-contained HTML page (images embedded).

Measured vs simulated with relative errors, stress-strain curves of the validation runs
over the measured curves, response-surface contours, ANOVA tables, desirability plots,
the error of each iteration, the micro-parameters found and the run-log summary.
"""
from __future__ import annotations

import base64
import csv
import html
import itertools
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from yadecal.stats import rsm_plots  # noqa: E402
from yadecal.calibration.measurements import load_curve  # noqa: E402
from yadecal.lab.parameters import MATERIAL  # noqa: E402
from yadecal.calibration.project import SPECIMEN_FACTORS  # noqa: E402


def read_curve(path) -> dict:
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    return {k: [float(r[k]) for r in rows] for k in (rows[0].keys() if rows else [])}


def _fig_path(out: Path, name: str) -> Path:
    (out / "figures").mkdir(parents=True, exist_ok=True)
    return out / "figures" / name


def plot_error_history(errors: list[tuple[str, float]], path: Path, tolerance: float | None = None) -> Path:
    fig, ax = plt.subplots(figsize=(5, 3.2))
    ax.plot(range(1, len(errors) + 1), [100 * e for _, e in errors], "o-")
    ax.set_xticks(range(1, len(errors) + 1), [n for n, _ in errors], rotation=20)
    if tolerance:
        ax.axhline(100 * tolerance, ls="--", c="grey", label=f"tolerance {100 * tolerance:g} %")
        ax.legend()
    ax.set_ylabel("rms relative error, %")
    ax.set_yscale("log")
    ax.grid(alpha=0.3)
    return rsm_plots._save(fig, path)


def plot_curves(cal, path: Path) -> Path | None:
    """Validation stress-strain curves over the measured ones."""
    if not cal.validation_curves:
        return None
    fig, ax = plt.subplots(figsize=(5.5, 3.8))
    for label, curve in cal.validation_curves.items():
        c = read_curve(curve)
        if "axial_strain" in c and "axial_stress" in c:
            ax.plot([100 * e for e in c["axial_strain"]], [s / 1e6 for s in c["axial_stress"]], label=f"DEM {label}")
            if "lateral_strain" in c:
                ax.plot([100 * e for e in c["lateral_strain"]], [s / 1e6 for s in c["axial_stress"]], ":",
                        c=ax.lines[-1].get_color())
    for m in cal.measurements:
        if m.curve:
            mc = load_curve(Path(cal.measurements.path).parent / m.curve)
            ax.plot([100 * e for e in mc["axial_strain"]], mc["axial_stress_MPa"], "k--", label=f"lab {m.test}")
    ax.set_xlabel("strain, % (dotted: lateral)")
    ax.set_ylabel("axial stress, MPa")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    return rsm_plots._save(fig, path)


def comparison_table(rows) -> list[str]:
    out = ["| measured quantity | measured | simulated (mean ± sd over seeds) | relative error |",
           "|---|---:|---:|---:|"]
    for r in rows:
        sim = "-" if r["simulated"] is None else f"{r['simulated']:.4g} ± {r['simulated_std'] or 0:.2g}"
        err = "-" if r["relative_error"] is None else f"{100 * r['relative_error']:+.2f} %"
        meas = f"{r['measured']:.4g}" + (f" ± {r['measured_std']:.2g}" if r.get("measured_std") else "")
        out.append(f"| {r['label']} [{r['unit']}] | {meas} | {sim} | {err} |")
    return out


def anova_markdown(surface) -> list[str]:
    df = surface.anova(typ=3)
    cols = [c for c in df.columns]
    out = ["| source | " + " | ".join(cols) + " |", "|---|" + "---:|" * len(cols)]
    for idx, row in df.iterrows():
        cells = []
        for c in cols:
            v = row[c]
            cells.append("" if v is None or (isinstance(v, float) and v != v) else
                         (f"{v:.4g}" if isinstance(v, (int, float)) else str(v)))
        out.append(f"| {idx} | " + " | ".join(cells) + " |")
    return out


def write_report(cal, out_dir, title: str = "yadecal calibration", extra_sections=()) -> tuple[Path, Path]:
    """Write report.md and report.html into ``out_dir``; returns their paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    md: list[str] = [f"# {title}", ""]
    md += [f"Measurements: `{cal.measurements.path}`. Model: **{cal.project.model}**; specimen "
           f"{cal.project.specimen.shape} {cal.project.specimen.n_particles} spheres; free "
           f"micro-parameters: {', '.join(cal.project.free)} (ranges from {cal.project.ranges_from}).", "",
           f"**Result:** rms relative error {100 * cal.error:.2f} % over {cal.project.validation_seeds} "
           f"packing seeds; {cal.stop_reason}. {cal.dem_runs} new DEM runs, {cal.cached_runs} served "
           "from the run store.", "", "## Measured vs simulated (validation runs at the optimum)", ""]
    md += comparison_table(cal.comparison)
    md += ["", "## Micro-parameters found", "", "| parameter | value | unit | free range |", "|---|---:|---|---|"]
    for k, v in cal.parameters.items():
        rng = cal.project.free.get(k)
        md.append(f"| {k} | {v:.6g} | {MATERIAL[k].unit if k in MATERIAL else SPECIMEN_FACTORS[k][0]} | "
                  f"{'' if rng is None else f'[{rng[0]:.4g}, {rng[1]:.4g}]'} |")
    figures = []
    errors = [(f"it. {it.number}", it.error) for it in cal.iterations]
    if errors:
        figures.append(("Error of each iteration", plot_error_history(errors, _fig_path(out, "error_history.png"),
                                                                      cal.project.tolerance)))
    curves = plot_curves(cal, _fig_path(out, "curves.png"))
    if curves:
        figures.append(("Stress-strain curves of the validation runs (first seed)", curves))
    md += ["", "## Iterations", "", "| iteration | design points | new DEM runs | optimum | D | rms error |",
           "|---:|---:|---:|---|---:|---:|"]
    for it in cal.iterations:
        opt = ", ".join(f"{k}={v:.4g}" for k, v in it.optimum["factors"].items())
        md.append(f"| {it.number} | {it.design_points} | {it.dem_runs} | {opt} | "
                  f"{it.optimum['desirability']:.3f} | {100 * it.error:.2f} % |")
    if cal.iterations:
        last = cal.iterations[-1]
        md += ["", f"## Response surfaces of the last iteration ({last.number})", ""]
        for key, s in last.surfaces.items():
            md += [f"### {key}", "", f"{s.order} model: R² {s.r2:.4f}, adjusted R² {s.adj_r2:.4f}, predicted R² "
                   f"{s.pred_r2:.4f}, adequate precision {s.adequate_precision:.2f}, CV {s.cv_percent:.2f} %", "",
                   "Type III ANOVA:", ""]
            md += anova_markdown(s)
            md += ["", f"Equation in actual units: `{s.equation('actual')}`", ""]
            pairs = list(itertools.combinations(s.problem.names, 2))[:3]
            for a, b in pairs:
                figures.append((f"{key} over {a} × {b} (others at the optimum)",
                                rsm_plots.response_contour(s, _fig_path(out, f"rsm_{key}_{a}_{b}.png"), (a, b),
                                                           hold=last.optimum["factors"])))
        if len(last.problem.names) >= 2 and last.goals:
            for a, b in list(itertools.combinations(last.problem.names, 2))[:3]:
                figures.append((f"Overall desirability over {a} × {b}",
                                rsm_plots.desirability_contour(last.surfaces, last.goals,
                                                               _fig_path(out, f"desirability_{a}_{b}.png"),
                                                               (a, b), problem=last.problem,
                                                               hold=last.optimum["factors"])))
    for title_, lines, figs in extra_sections:
        md += ["", f"## {title_}", ""] + list(lines)
        figures += list(figs)
    failed = [f for it in cal.iterations for f in it.failed_runs]
    md += ["", "## Run log", "", f"- new DEM runs: {cal.dem_runs}; from the store: {cal.cached_runs}; "
           f"failed: {len(failed)}"]
    for key, test, msg in failed[:20]:
        md.append(f"  - `{key}` {test}: {msg}")
    md += ["", "## Figures", ""]
    for caption, path in figures:
        md += [f"![{caption}](figures/{Path(path).name})", "", f"*{caption}*", ""]
    md_path = out / "report.md"
    md_path.write_text("\n".join(md))
    html_path = out / "report.html"
    html_path.write_text(markdown_to_html("\n".join(md), out))
    return md_path, html_path


def markdown_to_html(md: str, base: Path) -> str:
    """The small Markdown subset this report uses -> one self-contained HTML page."""
    body, in_table = [], False
    for line in md.splitlines():
        if line.startswith("|"):
            cells = [c.strip() for c in line.strip("|").split("|")]
            if all(set(c) <= set("-:") for c in cells):
                continue
            if not in_table:
                body.append("<table>")
                in_table = True
                body.append("<tr>" + "".join(f"<th>{_inline(c)}</th>" for c in cells) + "</tr>")
            else:
                body.append("<tr>" + "".join(f"<td>{_inline(c)}</td>" for c in cells) + "</tr>")
            continue
        if in_table:
            body.append("</table>")
            in_table = False
        if line.startswith("!["):
            cap, src = line[2:].split("](", 1)
            data = base64.b64encode((base / src.rstrip(")")).read_bytes()).decode()
            body.append(f'<img alt="{html.escape(cap)}" src="data:image/png;base64,{data}">')
        elif line.startswith("#"):
            level = len(line) - len(line.lstrip("#"))
            body.append(f"<h{level}>{_inline(line[level:].strip())}</h{level}>")
        elif line.startswith("- ") or line.startswith("  - "):
            body.append(f"<li>{_inline(line.strip()[2:])}</li>")
        elif line.strip():
            body.append(f"<p>{_inline(line)}</p>")
    if in_table:
        body.append("</table>")
    style = ("body{font-family:sans-serif;max-width:1000px;margin:auto;padding:1em}"
             "table{border-collapse:collapse;margin:0.5em 0}td,th{border:1px solid #bbb;padding:2px 6px;"
             "font-size:90%}img{max-width:100%;display:block;margin:1em 0}")
    return f"<!doctype html><html><head><meta charset='utf-8'><style>{style}</style></head><body>" \
           + "\n".join(body) + "</body></html>"


def _inline(text: str) -> str:
    t = html.escape(text)
    import re
    t = re.sub(r"\*\*(.+?)\*\*", r"<b>\1</b>", t)
    t = re.sub(r"`(.+?)`", r"<code>\1</code>", t)
    t = re.sub(r"\*(.+?)\*", r"<i>\1</i>", t)
    return t
