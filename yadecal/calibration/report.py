"""Calibration report: report.md and one self-contained report.html (images embedded).

The first screen says in a few lines what was calibrated, how well (with the seed-to-seed
scatter of the model), what failed and what to do next.  Below it: measured against
simulated, the stress–strain curves of the validation runs over the measured ones with the
band of the packing seeds and the misfit per curve segment, the failed specimen (cracks by
mode, two views), the error of each iteration.  The details — micro-parameters, iterations,
response surfaces with their ANOVA, desirability, run log — are collapsed (``<details>``).
Values are in the field's units (MPa, GPa, ‰).  Markdown becomes HTML through markdown-it-py.
"""
from __future__ import annotations

import base64
import csv
import itertools
import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
from markdown_it import MarkdownIt

from yadecal.calibration.curves import Curve, curve_misfit, seed_band
from yadecal.calibration.project import parameter_unit
from yadecal.stats import rsm_plots
from yadecal.stats.rsm_plots import field_unit, new_figure, save_figure

EDGE = 0.02          # an optimum within 2 % of the range width from a bound sits on the edge
Z_FAIL = 2.0         # |z| above this: a real miss (the threshold of yadecal.diagnosis.compare; tested equal)


def read_curve(path) -> dict:
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    return {k: [float(r[k]) for r in rows] for k in (rows[0].keys() if rows else [])}


def _fig_path(out: Path, name: str) -> Path:
    (out / "figures").mkdir(parents=True, exist_ok=True)
    return out / "figures" / name


def show(value: float, unit: str) -> str:
    """A value in SI ``unit`` written in the field's unit: 2.1e10 Pa -> '21 GPa'."""
    u, sc = field_unit(unit, [value])
    return f"{value / sc:.4g} {u}".rstrip() if u not in ("", "-") else f"{value:.4g}"


# ------------------------------------------------------------------------------------------
# Figures
# ------------------------------------------------------------------------------------------
def plot_error_history(errors: list[tuple[str, float]], path: Path, tolerance: float | None = None) -> Path:
    """rms relative error per step (iterations, model versions), each point labelled; a log
    axis only when the errors span more than a factor of ten."""
    fig = new_figure((5, 3.2))
    ax = fig.add_subplot()
    x = list(range(1, len(errors) + 1))
    y = [100 * e for _, e in errors]
    ax.plot(x, y, "o-")
    for xi, yi in zip(x, y):
        ax.annotate(f"{yi:.1f} %", (xi, yi), textcoords="offset points", xytext=(6, 4), fontsize=8)
    ax.set_xticks(x, [n for n, _ in errors], rotation=20 if len(errors) > 4 else 0)
    ax.set_xlim(0.6, len(errors) + 0.6)
    if tolerance:
        ax.axhline(100 * tolerance, ls="--", c="grey", label=f"tolerance {100 * tolerance:g} %")
        ax.legend(fontsize=8)
    finite = [v for v in y if v > 0 and math.isfinite(v)]
    if finite and max(finite) > 10 * min(finite + ([100 * tolerance] if tolerance else [])):
        ax.set_yscale("log")
    else:
        ax.set_ylim(0, 1.15 * max(finite + ([100 * tolerance] if tolerance else [1.0])))
    ax.set_ylabel("rms relative error, %")
    ax.grid(alpha=0.3)
    return save_figure(fig, path)


def measured_curves(cal) -> dict:
    """condition label -> measured Curve, for the measurement rows that carry a curve."""
    from yadecal.calibration.calibrate import condition_label
    base = Path(cal.measurements.path).parent
    return {condition_label(m.condition): Curve.measured(base / m.curve) for m in cal.measurements if m.curve}


def seed_curves(cal) -> dict:
    """condition label -> simulated Curves of the validation seeds (those with an axial curve)."""
    paths = cal.validation_seed_curves or {k: [v] for k, v in cal.validation_curves.items()}
    out = {}
    for label, ps in paths.items():
        curves = []
        for p in ps:
            try:
                curves.append(Curve.simulated(p))
            except (OSError, ValueError, KeyError):
                continue
        if curves:
            out[label] = curves
    return out


def plot_curves(cal, path: Path) -> Path | None:
    """Per test: the validation runs' stress-strain curves (mean and min-max band over the
    packing seeds, first seed's lateral strain dotted) over the measured curve."""
    sims, meas = seed_curves(cal), measured_curves(cal)
    labels = list(dict.fromkeys(list(meas) + list(sims)))
    labels = [k for k in labels if k in sims or k in meas]
    if not labels:
        return None
    fig = new_figure((4.6 * len(labels), 3.8))
    axes = fig.subplots(1, len(labels), squeeze=False)[0]
    for ax, label in zip(axes, labels):
        if label in sims:
            band = seed_band(sims[label])
            n = len(sims[label])
            ax.fill_between(1e3 * band["strain"], band["low"] / 1e6, band["high"] / 1e6, color="tab:blue",
                            alpha=0.25, lw=0, label=f"DEM, {n} seed{'s' if n > 1 else ''} (min–max)")
            ax.plot(1e3 * band["strain"], band["mean"] / 1e6, color="tab:blue", label="DEM mean")
            for c in sims[label]:                  # each seed to its own end, thin
                ax.plot(1e3 * c.strain, c.stress / 1e6, color="tab:blue", lw=0.6, alpha=0.5)
            first = read_curve(cal.validation_curves[label]) if label in cal.validation_curves else {}
            if "lateral_strain" in first:
                ax.plot([1e3 * e for e in first["lateral_strain"]], [s / 1e6 for s in first["axial_stress"]],
                        ":", color="tab:blue", label="DEM lateral (first seed)")
        if label in meas:
            m = meas[label]
            ax.plot(1e3 * m.strain, m.stress / 1e6, "k--", label="measured")
        ax.set_xlabel("axial strain, ‰ (lateral: negative)")
        ax.set_ylabel("axial stress, MPa")
        ax.set_title(label, fontsize=9)
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
    return save_figure(fig, path)


def curve_misfits(cal) -> list[dict]:
    """Per measured curve: misfit of each validation seed per segment (mean ± sd)."""
    sims, meas = seed_curves(cal), measured_curves(cal)
    rows = []
    for label, m in meas.items():
        if label not in sims:
            continue
        per = [curve_misfit(c, m) for c in sims[label]]
        row = {"condition": label, "seeds": len(per)}
        for seg in ("pre_peak", "post_peak", "whole"):
            v = [p[seg] for p in per if math.isfinite(p[seg])]
            row[seg] = (float(np.mean(v)), float(np.std(v, ddof=1)) if len(v) > 1 else 0.0) if v else None
        row["common_strain_max"] = min(p["common_strain_max"] for p in per)
        rows.append(row)
    return rows


def failed_specimen_figure(cal, path: Path) -> tuple[str, Path] | None:
    """The cracks of the validation run (first seed) that broke the most bonds, two views."""
    from yadecal.rockmass.crack_plots import failed_specimen
    best = None
    for label, curve in cal.validation_curves.items():
        cracks_csv = Path(curve).parent / "cracks.csv"
        if cracks_csv.exists():
            cracks = pd.read_csv(cracks_csv)
            if len(cracks) and (best is None or len(cracks) > len(best[2])):
                best = (label, Path(curve).parent, cracks)
    if best is None:
        return None
    label, run_dir, cracks = best
    spheres = []
    try:
        spec = json.loads((run_dir / "run.json").read_text())["specimen"]
        spheres = json.loads(Path(spec).read_text())["spheres"]
    except (OSError, KeyError, ValueError):
        pass
    counts = cracks["mode"].value_counts().to_dict()
    caption = (f"{label}, first seed, at the end of the test: {counts.get('tensile', 0)} tensile and "
               f"{counts.get('shear', 0)} shear cracks over the spheres before loading")
    return caption, failed_specimen(cracks, spheres, path)


# ------------------------------------------------------------------------------------------
# Tables
# ------------------------------------------------------------------------------------------
def comparison_table(rows, tolerance: float | None = None) -> list[str]:
    out = ["| measured quantity | measured | simulated (mean ± sd over seeds) | relative error |" +
           (" within tolerance |" if tolerance else ""),
           "|---|---:|---:|---:|" + ("---|" if tolerance else "")]
    for r in rows:
        sim = "-" if r["simulated"] is None else f"{r['simulated']:.4g} ± {r['simulated_std'] or 0:.2g}"
        err = "-" if r["relative_error"] is None else f"{100 * r['relative_error']:+.2f} %"
        meas = f"{r['measured']:.4g}" + (f" ± {r['measured_std']:.2g}" if r.get("measured_std") else "")
        line = f"| {r['label']} [{r['unit']}] | {meas} | {sim} | {err} |"
        if tolerance:
            ok = r["relative_error"] is not None and abs(r["relative_error"]) <= tolerance
            line += " yes |" if ok else " **no** |"
        out.append(line)
    return out


def anova_markdown(surface, scale: float = 1.0) -> list[str]:
    """Type III ANOVA; sums of squares in (display unit)² when ``scale`` is SI per display unit."""
    df = surface.anova(typ=3).copy()
    for c in df.columns:
        if c in ("ss", "ms"):             # sums of squares and mean squares
            df[c] = df[c] / scale ** 2
    cols = list(df.columns)
    out = ["| source | " + " | ".join(cols) + " |", "|---|" + "---:|" * len(cols)]
    for idx, row in df.iterrows():
        cells = []
        for c in cols:
            v = row[c]
            cells.append("" if v is None or (isinstance(v, float) and v != v) else
                         (f"{v:.4g}" if isinstance(v, (int, float)) else str(v)))
        out.append(f"| {idx} | " + " | ".join(cells) + " |")
    return out


# ------------------------------------------------------------------------------------------
# The first screen
# ------------------------------------------------------------------------------------------
def at_edge(cal) -> list[tuple[str, str]]:
    """(parameter, 'lower'|'upper') for free parameters whose value sits on its range's edge."""
    out = []
    for k, (lo, hi) in cal.project.free.items():
        v = cal.parameters.get(k)
        if v is None or not hi > lo:
            continue
        if v - lo <= EDGE * (hi - lo):
            out.append((k, "lower"))
        elif hi - v <= EDGE * (hi - lo):
            out.append((k, "upper"))
    return out


def z_score(r) -> float | None:
    """(simulated - measured) / combined sd of the measurement and of the seeds, if known."""
    if r["simulated"] is None:
        return None
    sd = math.hypot(r.get("measured_std") or 0.0, r.get("simulated_std") or 0.0)
    return (r["simulated"] - r["measured"]) / sd if sd > 0 else None


def _short(r) -> str:
    if r["simulated"] is None:
        return f"{r['label']}: no result"
    z = z_score(r)
    return (f"{r['label']} {100 * r['relative_error']:+.0f} % ({r['simulated']:.4g} ± {r['simulated_std'] or 0:.2g} "
            f"vs {r['measured']:.4g} {r['unit'] if r['unit'] != '-' else ''}".rstrip()
            + (f", z {z:+.1f})" if z is not None else ")"))


def _listing(rows, most: int = 3) -> str:
    """The worst few misses, largest relative error first; the rest counted."""
    rows = sorted(rows, key=lambda r: -abs(r["relative_error"] or 0.0))
    text = "; ".join(_short(r) for r in rows[:most])
    return text + (f"; and {len(rows) - most} more (table below)" if len(rows) > most else "")


def first_screen(cal, misfits=(), calibration_file: str = "calibration.json") -> list[str]:
    """What was calibrated, how well, what failed, what to do next: a few lines."""
    pr = cal.project
    tol = pr.tolerance
    rows = cal.comparison
    tests = ", ".join(dict.fromkeys(r["test"] for r in rows))
    free = ", ".join(f"{k} = {show(cal.parameters[k], parameter_unit(k))}" for k in pr.free if k in cal.parameters)
    ok = [r for r in rows if r["relative_error"] is not None and abs(r["relative_error"]) <= tol]
    bad = [r for r in rows if r not in ok]
    hard = [r for r in bad if z_score(r) is None or abs(z_score(r)) > Z_FAIL]      # beyond the scatter too
    soft = [r for r in bad if r not in hard]
    scatter = [(r, abs(r["simulated_std"] / r["simulated"])) for r in rows
               if r["simulated_std"] and r["simulated"]]
    widest = max(scatter, key=lambda t: t[1]) if scatter else None
    failed_runs = [f for it in cal.iterations for f in it.failed_runs]
    lines = [f"**Calibrated:** the {pr.model} bonded-sphere model ({pr.specimen.shape}, "
             f"{pr.specimen.n_particles} spheres) against {len(rows)} measured quantities ({tests}); "
             f"found {free}.", ""]
    if not getattr(cal, "complete", True):
        undone = "; ".join(getattr(cal, "left_undone", []) or [])
        lines += [f"**Stopped early:** {cal.stop_reason}" + (f" (left undone: {undone})" if undone else "")
                  + " — the values below are the best validated point so far.", ""]
    from yadecal.calibration.curves import CurveTarget
    curve_keys = {m.key for m in cal.measurements if isinstance(m, CurveTarget)}
    split = ""
    if curve_keys:
        rms = (lambda rs: 100 * math.sqrt(np.mean([r["relative_error"] ** 2 for r in rs]))
               if rs and all(r["relative_error"] is not None for r in rs) else float("nan"))
        split = (f" ({rms([r for r in rows if r['key'] not in curve_keys]):.1f} % over the measured quantities, "
                 f"{rms([r for r in rows if r['key'] in curve_keys]):.1f} % over the curve features)")
    seeds = rows[0].get("seeds", pr.validation_seeds) if rows else pr.validation_seeds
    how = (f"**How well:** rms relative error **{100 * cal.error:.1f} %**{split} over {seeds} "
           f"packing seeds; {len(ok)} of {len(rows)} quantities within the {100 * tol:g} % tolerance, "
           f"{len(ok) + len(soft)} within the scatter of measurement and seeds (|z| ≤ {Z_FAIL:g}).")
    if widest:
        r, s = widest
        how += (f" Seed-to-seed scatter of the model: median ±{100 * float(np.median([t[1] for t in scatter])):.0f} %, "
                f"up to ±{100 * s:.0f} % ({r['label']}).")
    lines += [how, ""]
    unseen = getattr(cal, "unseen", {}) or {}
    if "rows" in unseen:                  # the hold-out (Calibrator.hold_out)
        off = [r for r in unseen["pooled_rows"] if r["relative_error"] is None or abs(r["relative_error"]) > tol]
        lines += [f"**On packings no step ran on** (seeds {', '.join(str(s) for s in unseen['packings'])}): rms "
                  f"relative error {100 * unseen['error']:.1f} %; over all {unseen['pooled_packings']} packings "
                  f"**{100 * unseen['pooled_error']:.1f} %**: "
                  + ("the match holds." if unseen["within_tolerance"] else
                     "the match does **not** hold (" + _listing(off) + "): the validation's match rests on its "
                     "packings; more validation packings or more spheres narrow the packings' scatter."), ""]
    elif unseen.get("note"):
        lines += [f"**On packings no step ran on:** {unseen['note']}.", ""]
    parts = []
    if hard:
        parts.append(_listing(hard))
    if soft:
        parts.append("Outside the tolerance but within the scatter: " + _listing(soft))
    if not bad:
        parts.append("No quantity is outside the tolerance")
    if failed_runs:
        parts.append(f"{len(failed_runs)} DEM run(s) failed (run log below)")
    if getattr(cal, "verdict", ""):
        parts.append(cal.verdict)
    parts += list(getattr(cal, "warnings", []) or [])
    edges = at_edge(cal)
    if edges:
        parts.append("On the edge of its range: " + ", ".join(f"{k} ({side} bound)" for k, side in edges))
    for m in misfits:
        if m["pre_peak"] and m["pre_peak"][0] > tol:
            parts.append(f"The {m['condition']} curve misses the measured one by {100 * m['pre_peak'][0]:.0f} % "
                         "of its peak before the peak")
    lines += [f"**What failed:** {'. '.join(parts)}.", ""]
    lines += [f"**Next:** {' '.join(next_steps(cal, hard, soft, edges, failed_runs, calibration_file))}", ""]
    return lines


def next_steps(cal, hard, soft, edges, failed_runs, calibration_file: str = "calibration.json") -> list[str]:
    """What to do next, from what failed: ``hard`` misses (beyond the scatter), ``soft`` ones
    (beyond the tolerance, within the scatter), parameters on a range edge, failed runs."""
    meas = cal.measurements.path
    steps = []
    if edges:
        steps.append("Widen the range of " + ", ".join(k for k, _ in edges) +
                     " in the project file and calibrate again: the optimum sits on its bound.")
    noisy = [r for r in hard + soft if r["simulated_std"] and r["simulated"] and r["relative_error"] is not None
             and abs(r["simulated_std"] / r["simulated"]) >= abs(r["relative_error"])]
    if hard:
        steps.append(f"Find which physical effect is missing: `yadecal compare --measurements {meas} "
                     f"--calibration {calibration_file} --out compare`, then `yadecal diagnose` with the same "
                     "arguments; calibrate again `--with` the effect it names.")
    elif soft:
        steps.append("Every miss lies within the scatter of measurement and seeds, so no missing effect is "
                     "shown. To tighten the fit: more spheres (--particles) shrink the seed scatter, more "
                     "iterations (max_iterations in the project) refine the optimum.")
    else:
        steps.append("Use these micro-parameters; the seed scatter above is the model's own uncertainty at "
                     "this specimen size. Check quantities that were not fitted with `yadecal compare`.")
    if noisy:
        steps.append("For " + ", ".join(r["label"] for r in noisy) + " the seed scatter is as large as the "
                     "error itself.")
    if failed_runs:
        steps.append("Look at the failed runs in the run log (`yadecal store`) before trusting the surfaces.")
    return steps


# ------------------------------------------------------------------------------------------
# The report
# ------------------------------------------------------------------------------------------
def _image(caption: str, path) -> list[str]:
    return [f"![{caption}](figures/{Path(path).name})", "", f"*{caption}*", ""]


def _details(summary: str, lines: list[str]) -> list[str]:
    return ["<details>", f"<summary>{summary}</summary>", ""] + lines + ["", "</details>", ""]


def write_report(cal, out_dir, title: str = "yadecal calibration", extra_sections=()) -> tuple[Path, Path]:
    """Write report.md and report.html into ``out_dir``; returns their paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    pr = cal.project
    misfits = curve_misfits(cal)
    md: list[str] = [f"# {title}", ""] + first_screen(cal, misfits, str(out / "calibration.json"))
    md += ["## Measured vs simulated", "",
           f"Validation runs at the optimum, "
           f"{cal.comparison[0].get('seeds', pr.validation_seeds) if cal.comparison else pr.validation_seeds} "
           f"packing seeds; {cal.stop_reason}.", ""]
    md += comparison_table(cal.comparison, pr.tolerance)
    curves = plot_curves(cal, _fig_path(out, "curves.png"))
    if curves or misfits:
        md += ["", "## Stress–strain curves", ""]
    if curves:
        md += _image("Validation runs over the measured curves: mean and min–max band of the packing seeds", curves)
    if misfits:
        md += ["Misfit on the common strain axis (rms stress difference / measured peak; split at the "
               "measured peak; mean ± sd over seeds):", "",
               "| curve | seeds | pre-peak | post-peak | whole | common strain up to |", "|---|---:|---:|---:|---:|---:|"]
        for m in misfits:
            cell = (lambda v: "-" if v is None else f"{100 * v[0]:.1f} ± {100 * v[1]:.1f} %")
            md.append(f"| {m['condition']} | {m['seeds']} | {cell(m['pre_peak'])} | {cell(m['post_peak'])} | "
                      f"{cell(m['whole'])} | {1e3 * m['common_strain_max']:.2f} ‰ |")
        md.append("")
    specimen = failed_specimen_figure(cal, _fig_path(out, "failed_specimen.png"))
    if specimen:
        md += ["", "## The failed specimen", ""] + _image(specimen[0], specimen[1])
    errors = [(f"it. {it.number}", it.error) for it in cal.iterations]
    if len(errors) > 1:
        md += ["## Error of each iteration", ""]
        md += _image("rms relative error of the validation runs, per iteration",
                     plot_error_history(errors, _fig_path(out, "error_history.png"), pr.tolerance))
    md += ["## Details", ""]
    md += _details("Micro-parameters found", parameter_table(cal))
    md += _details("Iterations", iteration_table(cal))
    if cal.iterations:
        md += _details(f"Response surfaces and ANOVA (iteration {cal.iterations[-1].number})",
                       surface_sections(cal, out))
    for title_, lines, figs in extra_sections:
        body = list(lines)
        for caption, path in figs:
            body += _image(caption, path)
        md += _details(title_, body)
    md += _details("Run log", run_log(cal))
    md_path = out / "report.md"
    md_path.write_text("\n".join(md))
    html_path = out / "report.html"
    html_path.write_text(markdown_to_html("\n".join(md), out, title=title))
    return md_path, html_path


def snapshots_section(snaps: dict) -> tuple[str, list[str], list]:
    """An extra report section listing the VTK snapshots (yadecal.lab.snapshots) per run."""
    lines = ["Open the files in ParaView (File → Open; each group is a time series start, peak, end): "
             "`specimen-spheres-*.vtk` (radius, displacement, stress; glyph them as spheres by radius), "
             "`specimen-intrs-*.vtk` (bonds: bond_intact, normal_force, shear_force), "
             "`cracks-*.vtu` (mode 1 tensile, 0 shear).", "",
             "| run | folder | start | peak | end | reproduces the stored run |", "|---|---|---:|---:|---:|---|"]
    for label, s in snaps.items():
        st = s.stages
        cell = (lambda k: f"iteration {st[k]['iteration']}, {st[k].get('cracks', 0)} cracks" if k in st else "-")
        lines.append(f"| {label} | `{s.directory}` | {cell('start')} | {cell('peak')} | {cell('end')} | "
                     f"{'yes' if s.reproduced else 'no: ' + s.message} |")
    return "3-D snapshots for ParaView", lines, []


def parameter_table(cal) -> list[str]:
    out = ["| parameter | value | free range |", "|---|---:|---|"]
    for k, v in cal.parameters.items():
        unit = parameter_unit(k)
        rng = cal.project.free.get(k)
        out.append(f"| {k} | {show(v, unit)} | "
                   f"{'' if rng is None else f'{show(rng[0], unit)} – {show(rng[1], unit)}'} |")
    return out + ["", f"Ranges from: {cal.project.ranges_from}."]


def iteration_table(cal) -> list[str]:
    out = ["| iteration | design points | new DEM runs | optimum | D | rms error |",
           "|---:|---:|---:|---|---:|---:|"]
    for it in cal.iterations:
        opt = ", ".join(f"{k} = {show(v, parameter_unit(k))}" for k, v in it.optimum["factors"].items())
        out.append(f"| {it.number} | {it.design_points} | {it.dem_runs} | {opt} | "
                   f"{it.optimum['desirability']:.3f} | {100 * it.error:.2f} % |")
    return out


def response_unit(cal, key: str) -> str:
    """SI unit of a response (a measured quantity's key) for the plots: Pa, or as measured."""
    from yadecal.calibration.measurements import STRESS_UNITS
    for m in cal.measurements:
        if m.key == key:
            return "Pa" if m.unit in STRESS_UNITS else "strain" if m.property == "strain_at_peak" else ""
    return ""


def surface_sections(cal, out: Path) -> list[str]:
    last = cal.iterations[-1]
    md: list[str] = []
    for key, s in last.surfaces.items():
        unit = response_unit(cal, key)
        shown, scale = field_unit(unit, s.y)
        md += [f"### {key}", "", f"{s.order} model: R² {s.r2:.4f}, adjusted R² {s.adj_r2:.4f}, predicted R² "
               f"{s.pred_r2:.4f}, adequate precision {s.adequate_precision:.2f}, CV {s.cv_percent:.2f} %", "",
               f"Type III ANOVA (sums of squares in {shown}²):" if shown not in ("", "-") else "Type III ANOVA:", ""]
        md += anova_markdown(s, scale)
        md += ["", f"Equation in actual units (SI): `{s.equation('actual')}`", ""]
        for a, b in list(itertools.combinations(s.problem.names, 2))[:3]:
            md += _image(f"{key} over {a} × {b} (others at the optimum)",
                         rsm_plots.response_contour(s, _fig_path(out, f"rsm_{key}_{a}_{b}.png"), (a, b),
                                                    hold=last.optimum["factors"], unit=unit))
    if len(last.problem.names) >= 2 and last.goals and last.surfaces:   # (a scaled loop with no
        for a, b in list(itertools.combinations(last.problem.names, 2))[:3]:  # dimensionless factor has none)
            md += _image(f"Overall desirability over {a} × {b}",
                         rsm_plots.desirability_contour(last.surfaces, last.goals,
                                                        _fig_path(out, f"desirability_{a}_{b}.png"),
                                                        (a, b), problem=last.problem,
                                                        hold=last.optimum["factors"]))
    return md


def run_log(cal) -> list[str]:
    failed = [f for it in cal.iterations for f in it.failed_runs]
    md = [f"- new DEM runs: {cal.dem_runs}; from the store: {cal.cached_runs}; failed: {len(failed)}"]
    for key, test, msg in failed[:20]:
        md.append(f"  - `{key}` {test}: {msg.splitlines()[0] if msg else ''}")
    return md


# ------------------------------------------------------------------------------------------
# Markdown -> one self-contained HTML page
# ------------------------------------------------------------------------------------------
STYLE = ("body{font-family:system-ui,sans-serif;max-width:1000px;margin:auto;padding:1em;line-height:1.4}"
         "table{border-collapse:collapse;margin:0.5em 0}td,th{border:1px solid #bbb;padding:2px 6px;"
         "font-size:90%}img{max-width:100%;display:block;margin:1em 0}"
         "details{margin:0.4em 0;padding:0.3em 0.6em;border:1px solid #ddd;border-radius:4px}"
         "summary{cursor:pointer;font-weight:600}code{font-size:85%}")


def markdown_to_html(md: str, base: Path, title: str = "yadecal report") -> str:
    """CommonMark with tables and raw HTML (the <details> blocks) -> one HTML page whose
    images are embedded as data URIs (paths relative to ``base``)."""
    parser = MarkdownIt("commonmark", {"html": True}).enable("table")
    tokens = parser.parse(md)
    for tok in tokens:
        for child in tok.children or []:
            if child.type == "image":
                src = Path(base) / str(child.attrGet("src"))
                if src.exists():
                    child.attrSet("src", "data:image/png;base64," + base64.b64encode(src.read_bytes()).decode())
    body = parser.renderer.render(tokens, parser.options, {})
    from html import escape
    return (f"<!doctype html><html><head><meta charset='utf-8'><title>{escape(title)}</title>"
            f"<style>{STYLE}</style></head><body>\n{body}</body></html>")
