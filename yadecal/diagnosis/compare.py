"""Where the calibrated model fails: every measurement against the model, residuals grouped
by test, property and condition, derived quantities, and plain-words findings.

Residuals:
- relative  r = (simulated - measured) / |measured|
- normalised z = (simulated - measured) / u, with u^2 = std_measured^2 + std_seeds^2 (the
  DEM's seed-to-seed scatter); u is floored at ``floor`` x |measured| so that a quantity
  measured without a std and simulated with identical seeds is not judged infinitely precise.
A measurement "fails" when |z| > 2.
"""
from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import dataclass, field

import numpy as np

from yadecal.calibration.measurements import Measurements
from yadecal.stats.strength import (closest_monotone, closest_straight, confinement_gain, mohr_coulomb_sigma1,
                                    mohr_coulomb_triaxial)

Z_FAIL = 2.0
PACKINGS_DISAGREE = 0.05        # packings whose rms errors differ by more are said to disagree
STRAIGHT_WORTH_SAYING = 0.05    # a straight envelope's floor (rms over UCS, c, phi) said above this
NAMES = {"peak_stress": "peak stress", "youngs_modulus": "Young's modulus", "poissons_ratio": "Poisson's ratio",
         "tensile_strength": "tensile strength", "cohesion": "cohesion", "friction_angle": "friction angle",
         "peak_shear_stress": "peak shear stress", "residual_shear_stress": "residual shear stress",
         "strain_at_peak": "strain at peak"}
TESTS = {"ucs": "UCS", "triaxial_compression": "triaxial", "triaxial_extension": "triaxial extension",
         "direct_tension": "direct tension", "brazilian": "Brazilian", "uniaxial_strain": "uniaxial strain",
         "direct_shear": "direct shear"}


@dataclass
class Comparison:
    rows: list                       # per measurement: measured, simulated, std, r, z, fails
    derived: list                    # derived quantities, model vs measured
    findings: list                   # plain-words sentences
    error: float                     # rms relative error
    chi2: float                      # sum of z^2
    figures: list = field(default_factory=list)
    symptoms: list = field(default_factory=list)     # keys of effects.SYMPTOMS
    candidates: list = field(default_factory=list)   # effects that cure them: {effect, cures}
    specimens: list = field(default_factory=list)    # porosity and bond coordination of every run
    per_packing: dict = field(default_factory=dict)  # packing (seed) -> rms relative error of its runs alone
    error_se: float | None = None    # standard error of ``error`` from the packings' scatter (rms_error_se)

    @property
    def failing(self) -> list:
        return [r for r in self.rows if r["fails"]]

    def to_json(self) -> dict:
        return {"error": self.error, "chi2": self.chi2, "rows": self.rows, "derived": self.derived,
                "findings": self.findings, "failing": len(self.failing), "symptoms": self.symptoms,
                "candidates": self.candidates, "specimens": self.specimens,
                "per_packing": {str(k): v for k, v in self.per_packing.items()}, "error_se": self.error_se}

    def markdown(self) -> list[str]:
        out = ["| measured quantity | measured | model ± seeds | relative | normalised | |",
               "|---|---:|---:|---:|---:|---|"]
        for r in self.rows:
            sim = "-" if r["simulated"] is None else f"{r['simulated']:.4g} ± {r['simulated_std'] or 0:.2g}"
            rel = "-" if r["relative_error"] is None else f"{100 * r['relative_error']:+.1f} %"
            z = "-" if r["z"] is None else f"{r['z']:+.1f}"
            out.append(f"| {r['label']} [{r['unit']}] | {r['measured']:.4g} | {sim} | {rel} | {z} | "
                       f"{'**fails**' if r['fails'] else 'ok'} |")
        if len(self.per_packing) > 1:
            out += ["", "rms error of each packing alone: " + ", ".join(
                f"packing {k} {100 * v:.1f} %" for k, v in sorted(self.per_packing.items()))]
        if self.derived:
            out += ["", "| derived quantity | measured | model |", "|---|---:|---:|"]
            for d in self.derived:
                meas = "-" if d["measured"] is None else f"{d['measured']:.4g}"
                mod = "-" if d["model"] is None else f"{d['model']:.4g}"
                out.append(f"| {d['name']} | {meas} | {mod} |")
        out += ["", "Findings:", ""] + [f"- {f}" for f in self.findings]
        if self.specimens:
            out += ["", "| test | σ3 MPa | seed | spheres | porosity | bond coordination number |",
                    "|---|---:|---:|---:|---:|---:|"]
            for sp in self.specimens:
                z = sp["bond_coordination_number"]
                out.append(f"| {sp['test']} | {sp['confining_pressure_MPa']:g} | {sp['seed']} | {sp['spheres']} | "
                           f"{sp['porosity']:.3f} | {'-' if z is None else f'{z:.2f}'} |")
        return out


def residual_rows(measurements: Measurements, simulated: dict, simulated_std: dict,
                  floor: float = 0.02) -> list[dict]:
    """``simulated``/``simulated_std``: measurement key -> SI value (mean and sd over seeds)."""
    rows = []
    for m in measurements:
        sim = simulated.get(m.key)
        sim = None if sim is None or not math.isfinite(sim) else float(sim)
        sd = simulated_std.get(m.key)
        sd = 0.0 if sd is None or not math.isfinite(sd) else float(sd)
        rel = z = None
        if sim is not None:
            rel = (sim - m.value) / abs(m.value) if m.value else sim - m.value
            u = math.sqrt((m.std or 0.0) ** 2 + sd ** 2)
            u = max(u, floor * abs(m.value), 1e-30)
            z = (sim - m.value) / u
        rows.append({"key": m.key, "label": m.label, "test": m.test, "property": m.property,
                     "confining_pressure_MPa": m.confining_pressure / 1e6, "joint_dip_deg": m.joint_dip,
                     "unit": m.unit, "measured": m.to_display(m.value), "measured_std": m.to_display(m.std),
                     "simulated": m.to_display(sim), "simulated_std": m.to_display(sd),
                     "relative_error": rel, "z": z, "fails": z is not None and abs(z) > Z_FAIL})
    return rows


def _direction(rel: float) -> str:
    ratio = 1 + rel
    if ratio >= 1.5:
        return f"{ratio:.1f}× too high"
    if ratio <= 1 / 1.5:
        return f"{1 / ratio:.1f}× too low"
    return f"{100 * abs(rel):.0f} % too {'high' if rel > 0 else 'low'}"


def findings_for(rows: list[dict]) -> list[str]:
    """Plain-words statements: which tests/conditions fail, in which direction, with trends."""
    out = []
    groups = defaultdict(list)
    for r in rows:
        if r["simulated"] is not None:
            groups[(r["test"], r["property"])].append(r)
    for (test, prop), g in groups.items():
        what = f"{TESTS.get(test, test)} {NAMES.get(prop, prop)}"
        fails = [r for r in g if r["fails"]]
        dips = sorted({r["joint_dip_deg"] for r in g if r["joint_dip_deg"] is not None})
        if len(dips) >= 3:
            out += _dip_findings(what, g)
            continue
        if len(g) == 1:
            r = g[0]
            if r["fails"]:
                out.append(f"{what} {_direction(r['relative_error'])} "
                           f"({r['simulated']:.4g} vs {r['measured']:.4g} {r['unit']}, z = {r['z']:+.1f})")
            continue
        g = sorted(g, key=lambda r: r["confining_pressure_MPa"])
        if not fails:
            continue
        signs = {np.sign(r["relative_error"]) for r in fails}
        word = "too high" if signs == {1.0} else "too low" if signs == {-1.0} else "off in both directions"
        start = min(r["confining_pressure_MPa"] for r in fails)
        rels = [abs(r["relative_error"]) for r in g]
        cps = [r["confining_pressure_MPa"] for r in g]
        trend = ""
        if len(g) >= 3 and np.ptp(cps) > 0:
            rho = np.corrcoef(cps, rels)[0, 1]
            if rho > 0.8:
                trend = ", growing with σ3"
            elif rho < -0.8:
                trend = ", shrinking with σ3"
        where = "at every σ3" if len(fails) == len(g) else f"at σ3 ≥ {start:g} MPa"
        worst = max(fails, key=lambda r: abs(r["relative_error"]))
        out.append(f"{what} {word} {where}{trend} (worst {100 * worst['relative_error']:+.0f} % at "
                   f"σ3 = {worst['confining_pressure_MPa']:g} MPa)")
    if not out:
        out.append("every measurement is matched within its uncertainty (|z| ≤ 2)")
    return out


def _dip_findings(what: str, g: list[dict]) -> list[str]:
    g = sorted(g, key=lambda r: r["joint_dip_deg"])
    dips = [r["joint_dip_deg"] for r in g]
    meas = [r["measured"] for r in g]
    sim = [r["simulated"] for r in g]
    sim_span = (max(sim) - min(sim)) / max(abs(np.mean(sim)), 1e-30)
    meas_span = (max(meas) - min(meas)) / max(abs(np.mean(meas)), 1e-30)
    out = []
    if any(r["fails"] for r in g):
        kmin = int(np.argmin(meas))
        shape = (f"measured U-shape with minimum at {dips[kmin]:g}°" if 0 < kmin < len(g) - 1
                 else f"measured {'rising' if meas[-1] > meas[0] else 'falling'} with dip")
        model = "independent of joint dip" if sim_span < 0.1 else \
            f"model varies {100 * sim_span:.0f} % with dip (measured {100 * meas_span:.0f} %)"
        out.append(f"{what} {model}, {shape}")
    return out


def derived_quantities(measurements: Measurements, simulated: dict, extra_runs: dict | None = None) -> list[dict]:
    """UCS/T, Mohr–Coulomb friction angle and cohesion from the triaxial set, anisotropy over dip,
    E and nu against confinement -- model vs measured where both exist."""
    rows = {m.key: m for m in measurements}
    out = []
    ucs = [m for m in measurements if m.test in ("ucs", "triaxial_compression") and m.confining_pressure == 0
           and m.property == "peak_stress" and m.joint_dip is None]
    ten = [m for m in measurements if m.property == "tensile_strength"]
    if ucs and ten:
        mm = ucs[0].value / ten[0].value
        s_u, s_t = simulated.get(ucs[0].key), simulated.get(ten[0].key)
        model = s_u / s_t if s_u and s_t else None
        out.append({"name": "UCS / tensile strength", "measured": mm, "model": model})
    peaks = sorted([m for m in measurements if m.test in ("ucs", "triaxial_compression")
                    and m.property == "peak_stress" and m.joint_dip is None], key=lambda m: m.confining_pressure)
    if len({m.confining_pressure for m in peaks}) >= 2:
        mfit = mohr_coulomb_triaxial([m.confining_pressure for m in peaks], [m.value for m in peaks])
        sims = [simulated.get(m.key) for m in peaks]
        sfit = mohr_coulomb_triaxial([m.confining_pressure for m in peaks], sims) if all(
            s is not None and math.isfinite(s) for s in sims) else None
        out.append({"name": "Mohr–Coulomb friction angle, deg", "measured": mfit["friction_angle"],
                    "model": sfit and sfit["friction_angle"]})
        out.append({"name": "Mohr–Coulomb cohesion, MPa", "measured": mfit["cohesion"] / 1e6,
                    "model": sfit and sfit["cohesion"] / 1e6})
    for m in measurements:
        if m.property in ("friction_angle", "cohesion") and m.key in rows:
            sim = simulated.get(m.key)
            scale = 1e6 if m.property == "cohesion" else 1.0
            out.append({"name": f"{m.label} (envelope)", "measured": m.value / scale,
                        "model": None if sim is None else sim / scale})
    triple = envelope_rows(measurements)
    if triple:
        u, c, phi = triple
        lo = c.confining_range[0]
        sims = [simulated.get(m.key) for m in triple]
        model = confinement_gain(*sims, lo) if all(v is not None and math.isfinite(v) for v in sims) else None
        out.append({"name": f"σ1 at σ3 = {lo / 1e6:g} MPa on the envelope / UCS",
                    "measured": confinement_gain(u.value, c.value, phi.value, lo), "model": model})
    by_dip = [m for m in measurements if m.joint_dip is not None and m.property == "peak_stress"]
    if len({m.joint_dip for m in by_dip}) >= 2:
        mv = [m.value for m in by_dip]
        sv = [simulated.get(m.key) for m in by_dip]
        out.append({"name": "anisotropy ratio (max/min strength over dip)", "measured": max(mv) / min(mv),
                    "model": max(sv) / min(sv) if all(sv) else None})
    for prop in ("youngs_modulus", "poissons_ratio"):
        ms = sorted([m for m in measurements if m.property == prop and m.test in ("ucs", "triaxial_compression")],
                    key=lambda m: m.confining_pressure)
        if len(ms) >= 2:
            slope_m = np.polyfit([m.confining_pressure / 1e6 for m in ms], [m.value for m in ms], 1)[0]
            sims = [simulated.get(m.key) for m in ms]
            slope_s = np.polyfit([m.confining_pressure / 1e6 for m in ms], sims, 1)[0] if all(sims) else None
            unit = 1e9 if prop == "youngs_modulus" else 1.0
            out.append({"name": f"d({NAMES[prop]})/dσ3 per MPa" + (" (GPa)" if unit > 1 else ""),
                        "measured": slope_m / unit, "model": None if slope_s is None else slope_s / unit})
    return out


def envelope_rows(measurements: Measurements) -> tuple | None:
    """(UCS peak, cohesion, friction angle) when the UCS and a triaxial envelope fitted over a
    range of confinement were both measured (the granite's kind of data), else None."""
    def one(test, prop, envelope):
        ms = [m for m in measurements if m.test == test and m.property == prop and m.joint_dip is None
              and bool(m.confining_range) == envelope]
        return ms[0] if ms else None
    u = one("ucs", "peak_stress", False)
    c, phi = one("triaxial_compression", "cohesion", True), one("triaxial_compression", "friction_angle", True)
    return (u, c, phi) if u and c and phi else None


def consistency_findings(measurements: Measurements) -> list[str]:
    """What the measurements say of each other before any run: a UCS above the strength of the
    triaxial envelope at its lowest confinement, and what the closest model whose strength rises
    with confinement can match of UCS, c and phi then (``strength.closest_monotone``); a UCS far
    from the intercept of its triaxial line, and what a model whose envelope is one straight line
    from sigma3 = 0 can match then, over the three and over every measured quantity
    (``strength.closest_straight``)."""
    triple = envelope_rows(measurements)
    if not triple:
        return []
    u, c, phi = triple
    out = []
    lo = c.confining_range[0]
    gain = confinement_gain(u.value, c.value, phi.value, lo)
    if gain < 1.0:
        words = (f"the measurements disagree with each other: the UCS ({u.value / 1e6:.1f} MPa) lies above the "
                 f"triaxial envelope's strength at σ3 = {lo / 1e6:g} MPa ({gain * u.value / 1e6:.1f} MPa), which no "
                 f"strength rising with confinement can do")
        try:
            best = closest_monotone(u.value, c.value, phi.value, lo)
            du, dc, dphi = (100 * v for v in best["relative_changes"])
            words += (f"; the closest model that does is off by UCS {du:+.1f} %, cohesion {dc:+.1f} %, "
                      f"friction angle {dphi:+.1f} % (rms {100 * best['rms']:.1f} % over the three)")
        except ValueError:
            pass
        out.append(words)
    try:
        line = closest_straight(u.value, c.value, phi.value)
    except ValueError:
        return out
    if line["rms"] > STRAIGHT_WORTH_SAYING:
        du, dc, dphi = (100 * v for v in line["relative_changes"])
        intercept = mohr_coulomb_sigma1(c.value, phi.value, 0.0)
        out.append(f"the UCS ({u.value / 1e6:.1f} MPa) is {u.value / intercept:.2f}x the intercept of the triaxial "
                   f"line ({intercept / 1e6:.1f} MPa): a model whose envelope is one straight line from σ3 = 0 "
                   f"is off by at least UCS {du:+.1f} %, cohesion {dc:+.1f} %, friction angle {dphi:+.1f} % "
                   f"(rms {100 * line['rms']:.1f} % over the three, "
                   f"{100 * math.sqrt(line['sum_of_squares'] / len(measurements)):.1f} % over all "
                   f"{len(measurements)} quantities with the others exact); to do better its UCS must lie "
                   f"above its own triaxial line")
    return out


def symptoms_of(rows: list[dict], derived: list[dict]) -> list[str]:
    """The misfit in the field's words (keys of effects.SYMPTOMS): what an effect must cure."""
    out = []
    by = {d["name"]: d for d in derived}

    def ratio(name):
        d = by.get(name)
        if d and d["measured"] and d["model"] and d["measured"] > 0 and d["model"] > 0:
            return d["model"] / d["measured"]
        return None

    def failing(prop, test=None, sign=0):
        return [r for r in rows if r["fails"] and r["property"] == prop and (test is None or r["test"] in test)
                and (sign == 0 or np.sign(r["relative_error"]) == sign)]

    ut = ratio("UCS / tensile strength")
    if ut is not None and ut < 0.8:
        out.append("low_ucs_over_t")
    elif ut is not None and ut > 1.25:
        out.append("high_ucs_over_t")
    phi = by.get("Mohr–Coulomb friction angle, deg")
    phis = [d for n, d in by.items() if "friction angle" in n and "(envelope)" in n]
    if (phi and phi["model"] is not None and phi["model"] < phi["measured"] - 3) or failing("friction_angle", sign=-1) \
            or any(d["model"] is not None and d["model"] < d["measured"] - 3 for d in phis):
        out.append("low_friction_angle")
    tri = sorted([r for r in rows if r["test"] == "triaxial_compression" and r["property"] == "peak_stress"
                  and r["relative_error"] is not None], key=lambda r: r["confining_pressure_MPa"])
    if tri and any(r["fails"] and r["relative_error"] < 0 for r in tri) and \
            (len(tri) == 1 or tri[-1]["relative_error"] < tri[0]["relative_error"]):
        out.append("flat_envelope")
    unconfined = ("ucs",)
    if failing("youngs_modulus", sign=+1):
        out.append("too_stiff_for_porosity")
    if failing("youngs_modulus", sign=-1):
        out.append("too_soft")
    if failing("poissons_ratio", sign=-1):
        out.append("low_poisson")
    if failing("poissons_ratio", sign=+1):
        out.append("high_poisson")
    if failing("peak_stress", unconfined, sign=-1):
        out.append("too_weak")
    if failing("peak_stress", unconfined, sign=+1) and failing("tensile_strength", sign=+1):
        out.append("too_strong")
    if failing("strain_at_peak", sign=-1):
        out.append("brittle")
    dips = {r["joint_dip_deg"] for r in rows if r["joint_dip_deg"] is not None}
    if len(dips) >= 2 and any(r["fails"] for r in rows if r["joint_dip_deg"] is not None):
        out.append("anisotropy")
    return out


def rows_rms(rows: list[dict]) -> float:
    """The rms relative error over the rows (``residual_rows``) the model gives; nan if none."""
    rels = [r["relative_error"] for r in rows if r["relative_error"] is not None]
    return math.sqrt(sum(x * x for x in rels) / len(rels)) if rels else float("nan")


def rms_error(measurements: Measurements, simulated: dict) -> float:
    """The rms relative error of ``simulated`` (measurement key -> SI value), as ``compare`` has it."""
    return rows_rms(residual_rows(measurements, simulated, {}))


def packing_errors(measurements: Measurements, by_packing: dict) -> dict:
    """packing -> the rms relative error of that packing's runs alone, for the packings that
    gave every measured quantity (``by_packing``: packing -> measurement key -> SI value)."""
    return {k: rms_error(measurements, sim) for k, sim in by_packing.items()
            if all(sim.get(m.key) is not None and math.isfinite(sim[m.key]) for m in measurements)}


def rms_error_se(measurements: Measurements, by_packing: dict) -> float | None:
    """The standard error of the rms relative error of the packings' mean, from the packings'
    own scatter (``by_packing``: packing -> measurement key -> SI value); None with fewer than
    two complete packings.  Delta method: with e = sqrt(mean r_i^2) over the N quantities and
    s_i the standard error of r_i (the packings' sd / sqrt(n) / |measured|),
    se(e) = sqrt(sum (r_i s_i)^2) / (N e)."""
    full = [sim for sim in by_packing.values()
            if all(sim.get(m.key) is not None and math.isfinite(sim[m.key]) for m in measurements)]
    if len(full) < 2 or not len(measurements):
        return None
    terms = []
    for m in measurements:
        v = np.array([sim[m.key] for sim in full])
        scale = abs(m.value) or 1.0
        r = (v.mean() - m.value) / scale
        terms.append((r, v.std(ddof=1) / math.sqrt(len(v)) / scale))
    e = math.sqrt(sum(r * r for r, _ in terms) / len(terms))
    return math.sqrt(sum((r * s) ** 2 for r, s in terms)) / (len(terms) * e) if e > 0 else 0.0


def packings_finding(per_packing: dict) -> list[str]:
    """One sentence when the packings' own errors differ by more than PACKINGS_DISAGREE."""
    if len(per_packing) < 2:
        return []
    (lo_k, lo), (hi_k, hi) = min(per_packing.items(), key=lambda kv: kv[1]), max(per_packing.items(), key=lambda kv: kv[1])
    if hi - lo <= PACKINGS_DISAGREE:
        return []
    return [f"the packings disagree: rms error {100 * lo:.1f} % on packing {lo_k}, {100 * hi:.1f} % on packing "
            f"{hi_k}; an error that differs from another by less than that may be the packings, not the model"]


def compare(measurements: Measurements, simulated: dict, simulated_std: dict,
            by_packing: dict | None = None) -> Comparison:
    """The model (mean and sd over packings, measurement key -> SI value) against the
    measurements; ``by_packing`` (packing -> key -> value): each packing's own error too."""
    from yadecal.diagnosis.effects import SYMPTOMS, candidates_for
    rows = residual_rows(measurements, simulated, simulated_std)
    err = rows_rms(rows)
    chi2 = float(sum(r["z"] ** 2 for r in rows if r["z"] is not None))
    derived = derived_quantities(measurements, simulated)
    per_packing = packing_errors(measurements, by_packing or {})
    error_se = rms_error_se(measurements, by_packing or {})
    findings = findings_for(rows) + packings_finding(per_packing) + consistency_findings(measurements)
    symptoms = symptoms_of(rows, derived) if any(r["fails"] for r in rows) else []
    cands = [{"effect": e, "cures": [SYMPTOMS[s] for s in hit]} for e, hit in candidates_for(symptoms)]
    if symptoms:
        findings.append("symptoms: " + "; ".join(SYMPTOMS[s] for s in symptoms))
        findings.append("candidates before any run: " + ("; ".join(
            f"{c['effect']} (cures {', '.join(c['cures'])})" for c in cands) or "none in the catalogue"))
    return Comparison(rows, derived, findings, err, chi2, symptoms=symptoms, candidates=cands,
                      per_packing=per_packing, error_se=error_se)


def plot_residuals(comparisons: dict, path, title: str = "") -> str:
    """Normalised residuals against each condition; one marker set per model version."""
    from yadecal.stats.rsm_plots import new_figure, save_figure
    fig = new_figure(figsize=(9, 4.4))
    grid = fig.add_gridspec(2, 2, height_ratios=[5, 1])
    axes = [fig.add_subplot(grid[0, 0]), fig.add_subplot(grid[0, 1])]
    key = fig.add_subplot(grid[1, :])           # one legend for both panels, where it hides nothing
    key.axis("off")
    for n, (name, comp) in enumerate(comparisons.items()):
        xs = [r["confining_pressure_MPa"] + 0.15 * n for r in comp.rows if r["z"] is not None]
        zs = [r["z"] for r in comp.rows if r["z"] is not None]
        axes[0].scatter(xs, zs, label=f"{name} (rms {100 * comp.error:.1f} %)", s=25)
        labels = [r["label"] for r in comp.rows]
        axes[1].barh(np.arange(len(labels)) + 0.8 * n / max(len(comparisons), 1),
                     [100 * (r["relative_error"] or 0) for r in comp.rows],
                     height=0.8 / max(len(comparisons), 1), label=name)
        axes[1].set_yticks(np.arange(len(labels)), labels, fontsize=6)
        dips = [(r["joint_dip_deg"], r["z"]) for r in comp.rows if r["joint_dip_deg"] is not None and r["z"] is not None]
        if dips:
            axes[0].scatter([d for d, _ in dips], [z for _, z in dips], marker="^", s=25)
    for ax in axes[:1]:
        ax.axhspan(-Z_FAIL, Z_FAIL, color="green", alpha=0.1)
        ax.axhline(0, c="k", lw=0.5)
        ax.set_xlabel("confining pressure σ3, MPa (▲: joint dip, deg)")
        ax.set_ylabel("normalised residual z")
    key.legend(*axes[0].get_legend_handles_labels(), loc="center", ncol=2, fontsize=7, frameon=False)
    axes[1].axvline(0, c="k", lw=0.5)
    axes[1].set_xlabel("relative error, %")
    if title:
        fig.suptitle(title)
    return str(save_figure(fig, path))
