"""Specimens with openings (paper 000, Sec. 5): what the paper reports, and several seeds'
results side by side.  The runs themselves are made by ``workflows/openings.py``; this module
holds the part a test can check without an engine."""
from __future__ import annotations

import json
from pathlib import Path

PAPER = {  # Table 7 (PFC2D): peak stress MPa, E GPa, peak strain (per mille)
    "intact": (102.86, 22.02, 4.44), "circle": (75.91, 19.75, 3.60),
    "square": (69.98, 19.90, 3.59), "d_shape": (81.12, 20.07, 3.73)}
NAMES = ("intact", "circle", "square", "d_shape")


def seed_of(details: dict) -> int | None:
    if "seed" in details:
        return details["seed"]
    run = Path(details["specimens"]["intact"]["run_dir"]) / "run.json"   # older outputs
    return json.loads(run.read_text())["numerics"].get("seed") if run.exists() else None


def combine(dirs: list[Path]) -> str:
    """The tables of several seeds side by side (from their openings.json / details.json)."""
    runs = []
    for d in dirs:
        details = json.loads((d / "details.json").read_text())
        rows = {r["specimen"]: r for r in json.loads((d / "openings.json").read_text())}
        runs.append((seed_of(details), rows, details))
    lines = [f"{'specimen':9s} {'seed':>4s} {'peak MPa':>9s} {'reduction':>9s} {'E GPa':>7s} "
             f"{'eps_p ‰':>8s} {'tens':>5s} {'shear':>5s} {'pre-peak t/s':>12s}  crack order"]
    red = {n: [] for n in NAMES[1:]}
    for n in NAMES:
        for seed, rows, details in runs:
            r, d = rows[n], details["specimens"][n]
            rd = 100 * (1 - r["peak_stress_MPa"] / rows["intact"]["peak_stress_MPa"])
            if n != "intact":
                red[n].append(rd)
            pre = d["cracks_before_peak"]
            lines.append(f"{n:9s} {seed!s:>4s} {r['peak_stress_MPa']:9.2f} "
                         f"{'' if n == 'intact' else f'{rd:8.1f}%':>9s} {r['youngs_modulus_GPa']:7.2f} "
                         f"{1e3 * r['strain_at_peak']:8.2f} {r['cracks_tensile']:5d} {r['cracks_shear']:5d} "
                         f"{pre['tensile']:>6d}/{pre['shear']:<5d}  {' > '.join(d['order'])}")
    peaks = [rows["intact"]["peak_stress_MPa"] for _, rows, _ in runs]
    mean_pk = sum(peaks) / len(peaks)
    lines.append("")
    lines.append(f"intact peak over {len(runs)} seed(s): mean {mean_pk:.2f} MPa, range "
                 f"{min(peaks):.2f}-{max(peaks):.2f} ({100 * (max(peaks) - min(peaks)) / mean_pk:.1f} % of the mean)")
    for n in NAMES[1:]:
        pred = 100 * (1 - PAPER[n][0] / PAPER["intact"][0])
        lines.append(f"{n:9s} reduction: mean {sum(red[n]) / len(red[n]):5.1f} %, range "
                     f"{min(red[n]):5.1f}-{max(red[n]):5.1f} %   (paper {pred:.1f} %)")
    orders = []
    for seed, rows, _ in runs:
        by = sorted(NAMES[1:], key=lambda n: -rows[n]["peak_stress_MPa"])
        orders.append(f"seed {seed}: " + " > ".join(by))
    lines.append("strength order (strongest first): " + "; ".join(orders) + "   (paper: d_shape > circle > square)")
    return "\n".join(lines)
