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
from yadecal.diagnosis.scaled_refit import factor_words

VERDICT_WORDS = {"base_fits": "the base model fits", "effect_missing": "an effect is missing",
                 "unexplained": "the base does not fit and nothing in the catalogue explains it",
                 "undecided": "no verdict (not enough confirmed runs)"}


def _chosen(diag):
    return next((c for c in diag.ranking if c.effect == diag.missing_effect and c.comparison is not None), None)


def failing_words(comp) -> str:
    """The quantities a comparison leaves outside their uncertainty, in the field's words."""
    return "; ".join(f"{r['label']} {100 * r['relative_error']:+.1f} % (z = {r['z']:+.1f})"
                     for r in comp.failing if r["relative_error"] is not None) or "none"


def headline(diag) -> str:
    """One sentence after the verdict: the error from the base as given to the named model
    version, and which quantities still fail there."""
    if diag.baseline is None:
        return ""
    steps = [f"rms error {100 * diag.baseline.error:.1f} % (base as given)"]
    if diag.reference is not None and diag.reference_name != "base as given":
        steps.append(f"{100 * diag.reference.error:.1f} % ({diag.reference_name})")
    chosen, final = _chosen(diag), None
    if chosen is not None:
        steps.append(f"{100 * chosen.confirmed_error:.1f} % (base + {chosen.effect}, confirmed on the validation "
                     "packings)")
        if chosen.unseen_error is not None:
            steps.append(f"{100 * chosen.unseen_error:.1f} % on {len(diag.unseen_packings)} packings no step had run "
                         f"on (the reference {100 * chosen.unseen_reference_error:.1f} % there)")
        final = chosen.comparison
    elif diag.reference is not None:
        final = diag.reference
    n = len(final.rows) if final is not None else 0
    failing = (f"; {len(final.failing)} of {n} quantities still fail (|z| > 2): {failing_words(final)}"
               if final is not None and final.failing else
               "; every quantity within its uncertainty (|z| ≤ 2)" if final is not None else "")
    return " → ".join(steps) + failing + "."


def budget_lines(diag, base_calibration: dict | None, total_budget: int) -> list[str]:
    """The budget, what each phase was planned to cost, and what was spent: what the budget
    charged (the base calibration's runs, new or served by the store, and the diagnosis's new
    runs), then the diagnosis's runs read from the run store, which it does not charge."""
    lines = []
    base_runs = (base_calibration or {}).get("dem_runs") or 0
    spent = (f"- DEM runs: {base_runs + diag.dem_runs} of the budget of {total_budget}"
             + (f" — base calibration {base_runs} (pilot included; at most {base_calibration['budget']})"
                if base_calibration else "")
             + f", diagnosis {diag.dem_runs} new of the {diag.budget} left"
             + (f"; {diag.cached_runs} more read from the run store" if diag.cached_runs else "")
             + ".")
    lines.append(spent)
    if base_calibration and base_calibration.get("verdict"):
        lines.append(f"- Base calibration: {base_calibration['verdict']}")
    if diag.plan:
        lines.append("- Plan, said before the diagnosis's first run (new DEM runs at most): "
                     + ", ".join(f"{p} {r}" for p, r in diag.plan.items()) + f"; {sum(diag.plan.values())} in all.")
    checked = sorted((c for c in diag.ranking if c.checked_error is not None), key=lambda c: c.checked_error)
    if checked:
        lines.append(f"- Ranked after a check (each run at the screen's optimum and re-tuned on {diag.checked_on}; "
                     "the screen's projection only chose what to check): "
                     + ", ".join(f"{c.effect} {100 * c.checked_error:.1f} % (projected {100 * c.screened_error:.1f} %)"
                                 for c in checked) + ".")
    return lines


def write_diagnosis(diag, measurements, out_dir, base_calibration: dict | None = None,
                    total_budget: int | None = None) -> Path:
    """``base_calibration``: the base calibration this command ran first (its budget share,
    DEM runs, verdict), None when a calibration was given; ``total_budget``: the command's
    whole --budget (the diagnosis's own ``diag.budget`` is what the base left)."""
    out = Path(out_dir)
    (out / "figures").mkdir(parents=True, exist_ok=True)
    data = diag.to_json()
    data["base_calibration"] = base_calibration
    data["total_budget"] = total_budget if total_budget is not None else diag.budget
    (out / "diagnosis.json").write_text(json.dumps(data, indent=1, default=float))
    md = ["# Which physical effect is missing?", "", f"Measurements: `{measurements.path}`.", "",
          f"**Verdict: {VERDICT_WORDS[diag.verdict]}"
          + (f": {diag.missing_effect}" if diag.missing_effect else "") + ".** " + headline(diag), ""]
    if not diag.complete:
        md += [f"**Incomplete:** {diag.stopped}."
               + (f" Not done: {', '.join(diag.left_undone)}." if diag.left_undone else ""), ""]
    md += budget_lines(diag, base_calibration, data["total_budget"]) + ["", "## How the verdict was reached", ""]
    md += [f"- {w}" for w in diag.explanation]
    if diag.baseline is None:
        (out / "report.md").write_text("\n".join(md))
        (out / "report.html").write_text(markdown_to_html("\n".join(md), out))
        return out / "diagnosis.json"
    n = diag.n_quantities
    ref = diag.reference
    md += ["", "## Ranking (one measure: the rms relative error over the validation packings)", "",
           "Projected: the screen's linear projection; checked: run at the screen's optimum and "
           f"re-fitted there, on {diag.checked_on} (what the ranking uses); confirmed: re-fitted "
           "and run on the validation packings; unseen: the confirmed point on packings no step had "
           "run on, with the reference there in brackets (only for a candidate that explained the "
           "misfit); base factors: the base's dimensionless factors the scaled screen's projection "
           "chose with the candidate.", "",
           "| model version | parameters | base factors | projected error | checked error | confirmed error | "
           "unseen packings | needed to earn its penalty | penalised score |",
           "|---|---|---|---:|---:|---:|---:|---:|---:|",
           f"| base as given | | | | | {100 * diag.baseline.error:.2f} % | | | |"]
    if diag.base_projection:
        bp = diag.base_projection
        md.append(f"| base re-tuned alone (screen) | | {factor_words(bp['factors']) or '-'} | "
                  f"{100 * bp['projected_error']:.2f} % | | | | | |")
    if diag.reference_name != "base as given":
        md.append(f"| {diag.reference_name} | | | | | {100 * ref.error:.2f} % | | | {diag.baseline_score:.1f} |")
    for c in diag.ranking:
        s = "-" if c.screened_error is None else f"{100 * c.screened_error:.2f} %"
        ch = ("-" if c.checked_error is None else f"{100 * c.checked_error:.2f} %" if math.isfinite(c.checked_error)
              else "not physical")
        k = "-" if c.confirmed_error is None else f"{100 * c.confirmed_error:.2f} %"
        need = f"{100 * required_error(ref.error, len(c.parameters), n):.2f} %"
        b = "-" if c.score is None else f"{c.score:.1f}"
        f = factor_words(c.projected_factors) if c.projected_factors else "-"
        u = ("-" if c.unseen_error is None else f"{100 * c.unseen_error:.2f} % ({100 * c.unseen_reference_error:.2f} %)"
             + ("" if c.holds_unseen else ", does not hold"))
        md.append(f"| {c.effect} | {', '.join(c.parameters)} | {f} | {s} | {ch} | {k} | {u} | {need} | {b} |")
    versions = {"base": diag.baseline}
    if diag.reference_name != "base as given":
        versions[diag.reference_name] = ref
    for c in diag.ranking:
        if c.comparison is not None:
            versions[f"base + {c.effect}"] = c.comparison
        if c.unseen_comparison is not None:       # the hold-out: the same point on packings no step ran on
            versions[f"base + {c.effect}, unseen packings"] = c.unseen_comparison
    md += ["", "## Error per measurement and model version", "",
           "| measured quantity | " + " | ".join(versions) + " |", "|---|" + "---:|" * len(versions)]
    for i, row in enumerate(diag.baseline.rows):
        cells = []
        for comp in versions.values():
            e = comp.rows[i]["relative_error"]
            cells.append("-" if e is None else f"{100 * e:+.1f} %")
        md.append(f"| {row['label']} | " + " | ".join(cells) + " |")
    md += ["", "## Specimens: porosity and bond coordination number", "",
           "One row per packing; the tests that ran on it (σ3 in MPa) are listed.", "",
           "| model version | seed | spheres | porosity | bonds per sphere | tests |",
           "|---|---:|---:|---:|---:|---|"]
    for name, comp in versions.items():
        packings: dict = {}
        for sp in comp.specimens:
            key = (sp["seed"], sp["spheres"], sp["porosity"], sp["bond_coordination_number"])
            test = sp["test"] + (f" {sp['confining_pressure_MPa']:g}" if sp["confining_pressure_MPa"] else "")
            packings.setdefault(key, []).append(test)
        for (seed, spheres, por, z), tests in packings.items():
            md.append(f"| {name} | {seed} | {spheres} | {'-' if por is None else f'{por:.3f}'} | "
                      f"{'-' if z is None else f'{z:.2f}'} | {', '.join(tests)} |")
    plot_error_history([(k, v.error) for k, v in versions.items()], out / "figures" / "error_history.png")
    plot_residuals(versions, out / "figures" / "residuals.png", "normalised residuals before and after")
    md += ["", "## Baseline findings", ""] + [f"- {f}" for f in diag.baseline.findings]
    md += ["", "![error across model versions](figures/error_history.png)", "",
           "![residuals before and after](figures/residuals.png)", ""]
    (out / "report.md").write_text("\n".join(md))
    (out / "report.html").write_text(markdown_to_html("\n".join(md), out))
    return out / "diagnosis.json"
