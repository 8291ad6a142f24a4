"""Reproduce the statistics of two calibration papers with yadecal's statistics core.

Paper 000 (BB-DFO, red sandstone): Box-Behnken design, quadratic response surfaces,
fit summary (their Table 4), ANOVA (Table 5), adequate precision and CV, the fitted
equations in actual units (Eq. 11-13) and the desirability optimum.
Paper 001 (Shuichang granite): L25(5^6) orthogonal design and range analysis (Table 6).

Every printed number is set beside the reproduced one.  A mismatch is never "fixed":
each is investigated with the hypotheses below, and the report states which hypothesis
explains it, with numbers.

The command is ``python workflows/reproduce_papers.py [--out DIR] [--reference DIR]``;
this module holds the checks so that tests import them from the package.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import statsmodels.api as sm
from scipy.optimize import brentq

from yadecal.stats.design import gf_orthogonal_array, is_orthogonal_array, level_codes
from yadecal.stats.desirability import Goal, desirability_function, optimize, resolve_goals
from yadecal.stats.problem import Problem
from yadecal.stats.range_analysis import range_analysis
from yadecal.stats.rsm import ResponseSurface, model_matrix, model_terms, term_name

# The papers' tables ship beside a source checkout (../shared/reference), not in the wheel.
REFERENCE = Path(__file__).resolve().parents[3] / "shared" / "reference"

# ---------------------------------------------------------------------------------
# What the papers print (quoted; "<x" means printed as an upper bound)
# ---------------------------------------------------------------------------------
BBD_FACTORS = {"bond_strength_MPa": (50, 150, "MPa"), "contact_modulus_GPa": (20, 60, "GPa"),
               "stiffness_ratio": (1, 3, "")}
BBD_RESPONSES = {"y1": "ucs_MPa", "y2": "youngs_modulus_GPa", "y3": "poissons_ratio"}
TERMS = ["A", "B", "C", "AB", "AC", "BC", "A^2", "B^2", "C^2"]

PRINTED_TABLE4 = {  # order: (R^2, lack-of-fit SS, sequential p)
    "y1": {"linear": ("0.9916", "266.47", "<1e-4"), "2fi": ("0.9943", "181.86", "0.2617"),
           "quadratic": ("0.9995", "16.62", "<5e-4")},
    "y2": {"linear": ("0.9776", "119.59", "<1e-4"), "2fi": ("0.9933", "35.77", "0.0056"),
           "quadratic": ("0.9994", "3.03", "0.0004")},
    "y3": {"linear": ("0.9463", "1.72e-3", "<1e-4"), "2fi": ("0.9463", "1.72e-3", "0.9999"),
           "quadratic": ("0.9998", "7e-6", "<1e-4")},
}
PRINTED_MODEL_F = {"y1": "1480.09", "y2": "1372.12", "y3": "3553.51"}
PRINTED_TERM_F = {
    "y1": ["1.31e4", "0.39", "71.39", "1.81", "19.53", "14.29", "1.53", "31.01", "34.56"],
    "y2": ["0.75", "1.04e4", "1663.26", "0.03", "0.00", "193.74", "0.02", "0.00", "75.09"],
    "y3": ["0.50", "12.50", "30258", "0.00", "0.00", "1.00", "0.01", "1.27", "1692.64"],
}
PRINTED_RESIDUAL_SS = {"y1": "16.62", "y2": "3.03", "y3": "7e-6"}
PRINTED_ADEQ_PRECISION = {"y1": "113.49", "y2": "131.69", "y3": "163.63"}
PRINTED_CV = {"y1": "1.23", "y2": "1.38", "y3": "0.42"}
PRINTED_EQUATIONS = {  # Eq. 11-13, actual units, coefficients as printed
    "y1": {"Intercept": "-6.95", "A": "1.00", "B": "0.46", "C": "9.63", "AC": "0.07", "BC": "0.15",
           "B^2": "-0.01", "C^2": "-4.42"},
    "y2": {"Intercept": "10.76", "B": "1.64", "C": "-11.46", "BC": "-0.23", "C^2": "2.78"},
    "y3": {"Intercept": "0.04", "C": "0.14", "C^2": "-0.02"},
}
LAB_TARGETS = {"y1": 102.61, "y2": 20.78, "y3": 0.258}
IMPORTANCE = 5
PRINTED_OPTIMUM = {"A": "82.07", "B": "20.00", "C": "2.198", "D": "0.914",
                   "y1": "102.61", "y2": "21.77", "y3": "0.258"}

L25_SYMBOLS = {"E_c": "contact_modulus_GPa", "k_rat": "stiffness_ratio", "mu": "friction_coefficient",
               "sigma_b": "bond_tensile_strength_MPa", "c_b": "bond_cohesion_MPa",
               "Phi_b": "bond_friction_angle_deg"}
L25_RESPONSES = {"UCS": "ucs_MPa", "E": "youngs_modulus_GPa", "nu": "poissons_ratio",
                 "TS": "tensile_strength_MPa", "c": "cohesion_MPa", "phi": "friction_angle_deg"}
PRINTED_RANGE = {  # Table 6, columns E_c, k_rat, mu, sigma_b, c_b, Phi_b
    "UCS": ["15.882", "18.656", "21.266", "23.886", "107.58", "13.212"],
    "E": ["56.56", "18.296", "16.4", "8.638", "9.784", "17.104"],
    "nu": ["0.1001", "0.29348", "0.10572", "0.13274", "0.14612", "0.099"],
    "TS": ["0.742", "1.3158", "0.9906", "5.598", "0.8236", "0.464"],
    "c": ["4.346", "8.518", "7.84", "3.818", "9.14", "2.514"],
    "phi": ["2.572", "4.53", "8.71", "3.17", "5.66", "10.124"],
}
PRINTED_RANKING = {
    "UCS": "c_b > sigma_b > mu > k_rat > E_c > Phi_b", "E": "E_c > k_rat > Phi_b > mu > c_b > sigma_b",
    "nu": "k_rat > sigma_b > c_b > mu > E_c > Phi_b", "TS": "sigma_b > k_rat > mu > c_b > E_c > Phi_b",
    "c": "c_b > k_rat > mu > E_c > sigma_b > Phi_b", "phi": "Phi_b > mu > c_b > k_rat > sigma_b > E_c",
}


# ---------------------------------------------------------------------------------
# comparison helpers
# ---------------------------------------------------------------------------------
def half_unit(printed: str) -> float:
    """Half a unit of the last printed digit: '1.31e4' -> 50, '0.2617' -> 5e-5."""
    mant, _, exp = printed.lstrip("<-").partition("e")
    decimals = len(mant.partition(".")[2])
    return 0.5 * 10.0 ** (int(exp or 0) - decimals)


def agrees(value: float, printed: str) -> bool:
    if printed.startswith("<"):
        return value < float(printed[1:])
    return abs(value - float(printed)) <= half_unit(printed) * (1 + 1e-6) + 1e-12 * abs(value)


@dataclass
class Row:
    section: str
    quantity: str
    printed: str
    reproduced: float | str
    note: str = ""

    @property
    def status(self) -> str:
        if isinstance(self.reproduced, str):
            return "match" if self.reproduced == self.printed else "DIFFERS"
        return "match" if agrees(self.reproduced, self.printed) else "DIFFERS"


def fmt(v) -> str:
    if isinstance(v, str):
        return v
    if v == 0 or not np.isfinite(v):
        return f"{v:g}"
    return f"{v:.6g}" if abs(v) >= 1e-3 else f"{v:.4g}"


# ---------------------------------------------------------------------------------
# Paper 000: Box-Behnken, response surfaces, ANOVA, desirability
# ---------------------------------------------------------------------------------
def load_bbd(reference: Path = REFERENCE):
    data = pd.read_csv(reference / "bbdfo_sandstone_design.csv")
    problem = Problem.from_dict(BBD_FACTORS)
    surfaces = {y: ResponseSurface("quadratic").fit(data[problem.names], data[col], problem, y)
                for y, col in BBD_RESPONSES.items()}
    return data, problem, surfaces


def check_fit_summary(surfaces) -> list[Row]:
    rows = []
    for y, res in surfaces.items():
        ms = res.model_summary()
        for order, (r2, lof, p) in PRINTED_TABLE4[y].items():
            rows += [Row("Table 4", f"{y} {order} R²", r2, ms.loc[order, "r2"]),
                     Row("Table 4", f"{y} {order} lack-of-fit SS", lof, ms.loc[order, "lof_ss"],
                         "the SS/MS columns of Table 4 are the lack-of-fit tests"),
                     Row("Table 4", f"{y} {order} sequential p", p, ms.loc[order, "seq_p"])]
        for r in rows[-9:]:
            if r.status != "match" and r.printed.startswith("<") and agrees(r.reproduced, r.printed[1:]):
                r.note = (f"{r.reproduced:.4f} to 4 decimals is the bound itself; the '<' is the paper's "
                          "rounding of the p-value")
        rows.append(Row("Table 4", f"{y} cubic", "aliased",
                        "aliased" if ms.loc["cubic", "aliased"] else "estimable",
                        f"cubic R² of the estimable part {ms.loc['cubic', 'r2']:.4f} (printed 1.0000)"))
    return rows


def check_anova(surfaces) -> list[Row]:
    rows = []
    for y, res in surfaces.items():
        tables = {typ: res.anova(typ) for typ in (1, 2, 3)}
        rows.append(Row("Table 5", f"{y} model F", PRINTED_MODEL_F[y], res.model_f))
        for term, printed in zip(TERMS, PRINTED_TERM_F[y]):
            f3 = tables[3].loc[term, "f"]
            note = ""
            if not agrees(f3, printed):
                others = [f"Type {t}: {tables[t].loc[term, 'f']:.4g}" for t in (1, 2)]
                which = [t for t in (1, 2) if agrees(tables[t].loc[term, "f"], printed)]
                note = ("; ".join(others) + (f" -> Type {which} reproduces it" if which else
                                             " -> no SS type reproduces it"))
            elif not agrees(tables[1].loc[term, "f"], printed):
                note = f"Type I would give {tables[1].loc[term, 'f']:.4g}: the paper used Type II/III"
            rows.append(Row("Table 5", f"{y} F({term})", printed, f3, note))
        rows.append(Row("Table 5", f"{y} residual SS", PRINTED_RESIDUAL_SS[y], res.residual_ss))
        lof = res.lack_of_fit()
        rows.append(Row("Table 5", f"{y} pure error SS", "0.00", lof["pure_error_ss"],
                        "identical centre points: lack of fit not testable" if not lof["testable"] else ""))
        rows.append(Row("Sec. 4.2", f"{y} adequate precision", PRINTED_ADEQ_PRECISION[y], res.adequate_precision))
        rows.append(Row("Sec. 4.2", f"{y} CV %", PRINTED_CV[y], res.cv_percent))
    return rows


def check_equations(data, problem, surfaces) -> tuple[list[Row], dict]:
    """Printed Eq. 11-13 vs (H1) the full quadratic with terms that print as 0.00 left out
    and (H2) a refit of only the printed terms (a reduced model)."""
    rows, findings = [], {}
    letters = ["A", "B", "C"]
    x = data[problem.names].to_numpy(float)
    for y, printed in PRINTED_EQUATIONS.items():
        full = surfaces[y].coefficients("actual")["estimate"]
        kept = [t for t in model_terms(3, "quadratic") if term_name(t, letters) in printed]
        X = model_matrix(x, kept)  # actual-unit columns: a refit in actual units
        reduced = pd.Series(sm.OLS(surfaces[y].y, X).fit().params,
                            index=["Intercept"] + [term_name(t, letters) for t in kept])
        h1 = sum(agrees(full[n], p) for n, p in printed.items())
        h2 = sum(agrees(reduced[n], p) for n, p in printed.items())
        omitted = [n for n in full.index if n not in printed]
        omitted_print_zero = all(abs(full[n]) < 0.005 for n in omitted)
        for n, p in printed.items():
            note = ""
            if not agrees(full[n], p):
                note = (f"exact value {full[n]:.6f} is a tie at 2 decimals; printed rounded half away from zero"
                        if abs(abs(full[n]) * 100 % 1 - 0.5) < 1e-6 else f"reduced refit: {reduced[n]:.4f}")
            rows.append(Row("Eq. 11-13", f"{y} coef {n}", p, float(full[n]), note))
        # what using the printed (truncated) equation costs at the design points
        printed_pred = sum(float(printed[n]) * (np.ones(len(x)) if n == "Intercept" else
                                                np.prod(x ** np.array(t), axis=1))
                           for n, t in [("Intercept", None)] + [(term_name(t, letters), t) for t in kept])
        findings[y] = {"h1_matches": h1, "h2_matches": h2, "n_printed": len(printed),
                       "omitted": omitted, "omitted_print_zero": omitted_print_zero,
                       "omitted_values": {n: float(full[n]) for n in omitted},
                       "max_err_printed_eq": float(np.max(np.abs(printed_pred - surfaces[y].y))),
                       "max_err_full": float(np.max(np.abs(surfaces[y].residuals)))}
    return rows, findings


def _target_goals(limits=None) -> dict:
    limits = limits or {}
    return {y: Goal.target_is_best(LAB_TARGETS[y], *limits.get(y, (None, None)), importance=IMPORTANCE)
            for y in LAB_TARGETS}


def check_desirability(problem, surfaces, n_starts=20) -> tuple[list[Row], dict]:
    """Optimum under Design-Expert's default limits, plus the limit hypotheses for D."""
    printed_pt = np.array([[float(PRINTED_OPTIMUM[k]) for k in "ABC"]])
    base = optimize(surfaces, _target_goals(), problem, n_starts=n_starts, seed=0)
    b = base.best
    names = problem.names
    rows = [Row("Sec. 4.3", "optimum A (MPa)", PRINTED_OPTIMUM["A"], b["factors"][names[0]]),
            Row("Sec. 4.3", "optimum B (GPa)", PRINTED_OPTIMUM["B"], b["factors"][names[1]]),
            Row("Sec. 4.3", "optimum C", PRINTED_OPTIMUM["C"], b["factors"][names[2]]),
            Row("Sec. 4.3", "overall desirability D", PRINTED_OPTIMUM["D"], b["desirability"],
                "limits L, U = observed min/max (Design-Expert default)")]
    rows += [Row("Sec. 4.3", f"predicted {y} at optimum", PRINTED_OPTIMUM[y], b["predicted"][y]) for y in LAB_TARGETS]
    pred_at_printed = {y: float(surfaces[y].predict(printed_pt)[0]) for y in LAB_TARGETS}
    rows += [Row("Sec. 4.3", f"{y} predicted at the printed optimum", PRINTED_OPTIMUM[y], pred_at_printed[y])
             for y in LAB_TARGETS]

    def D_at_printed(goals):
        ev = desirability_function(surfaces, resolve_goals(surfaces, goals), problem)
        return float(ev(problem.to_coded(printed_pt))[0][0])

    scenarios = {}
    # H0: observed min/max; H1: target +-20 %; H2: equal importance 1 instead of 5
    observed = {y: (float(surfaces[y].y.min()), float(surfaces[y].y.max())) for y in LAB_TARGETS}
    pm20 = {y: (0.8 * t, 1.2 * t) for y, t in LAB_TARGETS.items()}
    # H3: the y2 upper limit implied by the printed D at the printed optimum (d1 = d3 = 1):
    # D = d2^(r2 / sum r) -> d2 = D^3 -> U2 = T + (y2hat - T) / (1 - d2); D and y2hat as printed +- rounding
    T2 = LAB_TARGETS["y2"]
    U2 = [T2 + (yh - T2) / (1 - D ** 3) for D in (0.9135, 0.9145) for yh in (21.765, 21.775)]
    u2_mid = T2 + (pred_at_printed["y2"] - T2) / (1 - 0.914 ** 3)
    implied = {**observed, "y2": (observed["y2"][0], u2_mid)}
    for label, lim in (("observed min/max (Design-Expert default)", observed),
                       ("target ± 20 %", pm20),
                       (f"observed, but U(y2) = {u2_mid:.2f} GPa implied by D = 0.914", implied)):
        res = optimize(surfaces, _target_goals(lim), problem, n_starts=n_starts, seed=0)
        scenarios[label] = {"best": res.best, "D_at_printed_point": D_at_printed(_target_goals(lim)),
                            "limits": lim}
    eq_imp = {y: Goal.target_is_best(LAB_TARGETS[y], importance=1) for y in LAB_TARGETS}
    findings = {"scenarios": scenarios, "U2_range": (min(U2), max(U2)), "u2_mid": u2_mid,
                "pred_at_printed": pred_at_printed,
                "D_importance_1_at_printed": D_at_printed(eq_imp),
                "D_importance_5_at_printed": D_at_printed(_target_goals()),
                "n_solutions": len(base.solutions)}
    return rows, findings


def y3_investigation(data, problem, surfaces, n_mc=1000, seed=1) -> dict:
    """Why y3's square-term F values, model F and linear/2FI R² differ from print."""
    res = surfaces["y3"]
    coded = res.x_coded
    y = res.y
    sq = [t for t in res.terms if max(t) == 2]
    others = [t for t in res.terms if max(t) < 2]
    perms = {}
    for order in itertools.permutations(sq):
        terms = others + list(order)
        sse = [float(sm.OLS(y, model_matrix(coded, terms[:i])).fit().ssr) for i in range(len(terms) + 1)]
        seq = {term_name(t, ["A", "B", "C"]): (sse[i] - sse[i + 1]) / res.mse for i, t in enumerate(terms)}
        perms[" -> ".join(term_name(t, ["A", "B", "C"]) for t in order)] = {k: seq[k] for k in ("A^2", "B^2", "C^2")}

    rng = np.random.default_rng(seed)
    centre = np.all(coded == 0, axis=1)
    keys = ["model F", "F(A^2)", "F(B^2)", "F(C^2)", "linear R²", "linear LoF SS", "C at optimum"]
    draws = {k: [] for k in keys}
    a, b = float(PRINTED_OPTIMUM["A"]), float(PRINTED_OPTIMUM["B"])
    for _ in range(n_mc):
        e = rng.uniform(-5e-4, 5e-4, len(y))
        e[centre] = e[centre][0]  # the centre runs are one value, printed once
        r = ResponseSurface("quadratic").fit(problem.to_actual(coded), y + e, problem, "y3")
        an = r.anova(3)
        lin = ResponseSurface("linear").fit(problem.to_actual(coded), y + e, problem, "y3")
        draws.setdefault("F(AB)", []).append(an.loc["AB", "f"])
        draws.setdefault("F(AC)", []).append(an.loc["AC", "f"])
        for k, v in (("model F", r.model_f), ("F(A^2)", an.loc["A^2", "f"]), ("F(B^2)", an.loc["B^2", "f"]),
                     ("F(C^2)", an.loc["C^2", "f"]), ("linear R²", lin.r2),
                     ("linear LoF SS", lin.lack_of_fit()["ss"])):
            draws[k].append(v)
        g = lambda c: r.predict([[a, b, c]])[0] - LAB_TARGETS["y3"]  # noqa: E731
        draws["C at optimum"].append(brentq(g, 1.5, 3.0))
    printed = {"model F": 3553.51, "F(A^2)": 0.01, "F(B^2)": 1.27, "F(C^2)": 1692.64,
               "linear R²": 0.9463, "linear LoF SS": 1.72e-3, "C at optimum": 2.198}
    mc = {}
    for k in keys:
        v = np.asarray(draws[k])
        mc[k] = {"printed": printed[k], "p2.5": float(np.percentile(v, 2.5)),
                 "median": float(np.median(v)), "p97.5": float(np.percentile(v, 97.5)),
                 "share_below_printed": float(np.mean(v <= printed[k]))}
    both_zero = (np.asarray(draws["F(AB)"]) < 0.005) & (np.asarray(draws["F(AC)"]) < 0.005)
    return {"type1_orders": perms, "mc": mc, "n_mc": n_mc, "share_AB_AC_print_0": float(np.mean(both_zero))}


# ---------------------------------------------------------------------------------
# Paper 001: L25 orthogonal array, range analysis
# ---------------------------------------------------------------------------------
def load_l25(reference: Path = REFERENCE) -> pd.DataFrame:
    return pd.read_csv(reference / "l25_granite_design.csv")


def check_range_analysis(data) -> tuple[list[Row], dict]:
    factors = list(L25_SYMBOLS.values())
    symbol = {v: k for k, v in L25_SYMBOLS.items()}
    ra = range_analysis(data, factors, list(L25_RESPONSES.values()))
    codes = np.column_stack([level_codes(data[f]) for f in factors])
    rows = [Row("L25", "design is OA(25, 6, 5, 2)", "yes", "yes" if ra.orthogonal else "no"),
            Row("L25", "GF(5) construction is OA(25, 6, 5, 2)", "yes",
                "yes" if is_orthogonal_array(gf_orthogonal_array(5)) else "no"),
            Row("L25", "design has strength 3", "no", "yes" if is_orthogonal_array(codes, 3) else "no")]
    findings = {}
    for resp, col in L25_RESPONSES.items():
        R = ra.ranges.loc[col]
        K = ra.level_means[col]
        y = data[col].to_numpy(float)
        cell_notes = {}
        for f, p in zip(factors, PRINTED_RANGE[resp]):
            note = ""
            if not agrees(R[f], p):
                diff = float(p) - R[f]
                swap = [symbol[g] for g in factors if g != f and agrees(R[g], p)]
                if swap:
                    note = f"printed value is the R of {swap[0]}: two columns swapped"
                elif pairs := [(a + 1, b + 1) for a, b in itertools.permutations(range(5), 2)
                               if agrees(K[f].iloc[a] - K[f].iloc[b], p)]:
                    a, b = pairs[0]
                    note = (f"printed value is K{a} - K{b} = {K[f].iloc[a - 1]:.5g} - {K[f].iloc[b - 1]:.5g}, "
                            f"not max K - min K: the range was taken between the wrong levels")
                elif abs(diff - round(diff)) <= half_unit(p) * 1.01:
                    note = (f"printed - reproduced = {round(diff):+d} exactly, same decimals: "
                            f"leading digit(s) mistyped")
                else:
                    note = "unexplained"
                cell_notes[symbol[f]] = note
            rows.append(Row("Table 6", f"R {resp} {symbol[f]}", p, float(R[f]), note))
        printed_rank = PRINTED_RANKING[resp].replace(" ", "")
        reproduced_rank = ">".join(symbol[f] for f in ra.ranking[col])
        printed_R = dict(zip(L25_SYMBOLS, map(float, PRINTED_RANGE[resp])))
        self_consistent = ">".join(sorted(printed_R, key=lambda s: -printed_R[s])) == printed_rank
        rows.append(Row("Table 6", f"ranking {resp}", printed_rank.replace(">", " > "),
                        reproduced_rank.replace(">", " > "),
                        "" if self_consistent else "the printed ranking contradicts the printed R values"))
        findings[resp] = {"cells": cell_notes, "single_run_edit": best_single_edit(codes, y, PRINTED_RANGE[resp]),
                          "printed_rank_consistent": self_consistent}
    return rows, findings


def best_single_edit(codes: np.ndarray, y: np.ndarray, printed: list[str], n_grid: int = 8001) -> dict:
    """Could one wrong value in Table 13 explain the printed R row?  Try every run and a
    grid of replacement values; report the most printed R values any single edit matches."""
    tol = np.array([half_unit(p) for p in printed]) * 1.01
    p = np.array([float(v) for v in printed])
    means = np.array([[y[codes[:, j] == lv].mean() for lv in range(5)] for j in range(codes.shape[1])])
    base = int(np.sum(np.abs(means.max(1) - means.min(1) - p) <= tol))
    span = np.ptp(y)
    deltas = np.linspace(-2 * span, 2 * span, n_grid)
    best = (base, None, None)
    for i in range(len(y)):
        hits = np.zeros(n_grid, dtype=int)
        for j in range(codes.shape[1]):
            m = np.tile(means[j], (n_grid, 1))
            m[:, codes[i, j]] += deltas / np.sum(codes[:, j] == codes[i, j])
            hits += np.abs(m.max(1) - m.min(1) - p[j]) <= tol[j]
        k = int(hits.argmax())
        if hits[k] > best[0]:
            best = (int(hits[k]), i + 1, float(y[i] + deltas[k]))
    return {"as_printed": base, "best": best[0], "run": best[1], "value": best[2]}


# ---------------------------------------------------------------------------------
# report
# ---------------------------------------------------------------------------------
def side_by_side(rows: list[Row]) -> str:
    w = max(len(r.quantity) for r in rows)
    lines = [f"{'quantity':<{w}}  {'printed':>14}  {'reproduced':>14}  status   note"]
    for r in rows:
        lines.append(f"{r.quantity:<{w}}  {r.printed:>14}  {fmt(r.reproduced):>14}  {r.status:<7}  {r.note}")
    return "\n".join(lines)


def markdown_table(rows: list[Row]) -> str:
    out = ["| source | quantity | printed | reproduced | status | note |", "|---|---|---|---|---|---|"]
    out += [f"| {r.section} | {r.quantity} | {r.printed} | {fmt(r.reproduced)} | {r.status} | {r.note} |"
            for r in rows]
    return "\n".join(out)


def explanations(sections, eq, des, y3, l25) -> list[str]:
    """The findings in words, with the computed numbers filled in.

    Where a conclusion depends on the numbers (all reproduced or not, inside or outside a
    range, which hypothesis matches), the sentence is chosen by them; the interpretation
    around those numbers is fixed text, and tests/test_reproduce_papers.py checks the numbers
    it rests on — not the wording.
    """
    out = []
    anova = sections["anova"]
    y12 = [r for r in anova if not r.quantity.startswith("y3")]
    n12 = sum(r.status == "match" for r in y12)
    type1 = sorted({r.quantity.split()[1] for r in y12 if r.note.startswith("Type I would")})
    out.append(f"**Table 5, y1 and y2.** {n12} of {len(y12)} printed "
               "quantities (model and term F, residual and pure-error SS, adequate precision, CV) are "
               "reproduced to the printed precision with Type III (partial) sums of squares, as "
               "Design-Expert prints them"
               + (f"; Type I (sequential) sums would change {', '.join(type1)}, so the paper's software "
                  "used partial sums of squares." if n12 == len(y12) and type1 else "."))

    y3rows = [r for r in anova if r.quantity.startswith("y3")]
    ok3 = [r.quantity.split(" ", 1)[1] for r in y3rows if r.status == "match"]
    bad3 = [r.quantity.split(" ", 1)[1] for r in y3rows if r.status != "match"]
    bad4 = [r.quantity.split(" ", 1)[1] for r in sections["fit"] if r.quantity.startswith("y3") and r.status != "match"]
    mc = y3["mc"]
    outside = [k for k, v in mc.items() if not v["p2.5"] <= v["printed"] <= v["p97.5"]]
    perm_hit = [k for k, v in y3["type1_orders"].items()
                if agrees(v["A^2"], "0.01") and agrees(v["B^2"], "1.27") and agrees(v["C^2"], "1692.64")]
    out.append(
        f"**y3 (Poisson's ratio), Tables 4-5.** Reproduced: {', '.join(ok3)}. Not reproduced: "
        f"{', '.join(bad3 + bad4)}. Sums-of-squares type: Type II and III give the values in the table, Type I "
        f"in the {len(y3['type1_orders'])} possible orders of the square terms "
        f"{'reproduces them in order ' + perm_hit[0] if perm_hit else 'never reproduces them'}. Rounding: the "
        f"residual standard deviation of y3 is {sections['y3_std']:.2g}, the size of the rounding unit of the "
        f"tabulated ratios (3 decimals), so the y3 statistics hinge on unprinted digits. Re-drawing each "
        f"tabulated value uniformly within ±0.0005 ({y3['n_mc']} draws) gives 95 % ranges "
        + ", ".join(f"{k} [{v['p2.5']:.4g}, {v['p97.5']:.4g}] (printed {v['printed']:g})"
                    for k, v in mc.items())
        + (". Every printed value lies inside its range: the mismatches are explained by the paper having "
           "analysed unrounded Poisson's ratios." if not outside else
           f". Outside their ranges: {', '.join(outside)}.")
        + f" Caveat: unrounded data give both AB and AC an F that prints as 0.00 in only "
          f"{y3['share_AB_AC_print_0']:.1%} of the draws, while the paper prints 0.00 for both, as the "
          "rounded data give exactly; the printed y3 column is therefore not fully consistent with any one "
          "data set. Not reproducible from the published 3-decimal values; no method change is implied.")

    all_h1 = all(f["h1_matches"] == f["n_printed"] for f in eq.values())
    all_zero = all(f["omitted_print_zero"] for f in eq.values())
    eqtxt = [f"{y}: H1 {f['h1_matches']}/{f['n_printed']}, H2 {f['h2_matches']}/{f['n_printed']}; omitted "
             f"{', '.join(f'{n} = {v:.3g}' for n, v in f['omitted_values'].items() if abs(v) > 1e-12)}; the "
             f"printed equation misses the data by up to {f['max_err_printed_eq']:.3g} at the design points "
             f"(full model: {f['max_err_full']:.3g})" for y, f in eq.items()]
    ties = [r for r in sections["equations"] if r.note.startswith("exact value")]
    out.append("**Eq. 11-13.** Hypotheses: (H1) the full quadratic in actual units, each coefficient rounded "
               "to 2 decimals and terms that print as 0.00 left out; (H2) a reduced model refitted with only "
               "the printed terms. " + "; ".join(eqtxt) + ". "
               + ("H1 explains every printed coefficient" + (" and every omission" if all_zero else "")
                  if all_h1 else "H1 does not explain every coefficient")
               + (f"; {', '.join(r.quantity for r in ties)} is a tie at 2 decimals ({ties[0].reproduced:.6f}),"
                  " printed rounded half away from zero" if ties else "")
               + ". With A in MPa and B in GPa the dropped terms are not negligible (e.g. AB·A·B), so the "
                 "printed equations must not be used for prediction; use the full model.")

    sc = des["scenarios"]
    labels = list(sc)
    base = sc[labels[0]]
    lines = []
    for label, v in sc.items():
        f = list(v["best"]["factors"].values())
        lines.append(f"{label}: optimum A = {f[0]:.2f}, B = {f[1]:.2f}, C = {f[2]:.4f}, D = "
                     f"{v['best']['desirability']:.3f} (D at the printed point {v['D_at_printed_point']:.3f})")
    pa = des["pred_at_printed"]
    lo, hi = des["U2_range"]
    T2 = LAB_TARGETS["y2"]
    cmc = mc["C at optimum"]
    c_best = base["best"]["factors"]["stiffness_ratio"]
    out.append(
        "**Desirability optimum.** At the printed optimum our models predict "
        + ", ".join(f"{y} = {v:.5g}" for y, v in pa.items())
        + " (printed 102.61, 21.77, 0.258). Limit hypotheses: " + "; ".join(lines) + ". "
        f"With y1, y3 on target D = d2^(5/15), so the printed D = 0.914 with ŷ2 = 21.77 needs U(y2) in "
        f"[{lo:.2f}, {hi:.2f}] GPa, {100 * (lo / T2 - 1):.1f}-{100 * (hi / T2 - 1):.1f} % above the target: the "
        f"paper's limits were not the observed range (that gives D = {base['best']['desirability']:.3f}). "
        f"Limits of ±20 % on every response move the optimum to C = "
        f"{sc[labels[1]]['best']['factors']['stiffness_ratio']:.3f}, so only y2's upper limit was that narrow. "
        f"Importance cannot matter with equal r: D at the printed point is {des['D_importance_5_at_printed']:.4f} "
        f"for r = 5 and {des['D_importance_1_at_printed']:.4f} for r = 1. C: the exact y3 target needs "
        f"C = {c_best:.4f} with the model of the printed data; the printed 2.198 lies "
        + ("inside" if cmc["p2.5"] <= 2.198 <= cmc["p97.5"] else "outside")
        + f" the un-rounding range [{cmc['p2.5']:.4f}, {cmc['p97.5']:.4f}]; at the printed C our y2 model "
          f"gives {pa['y2']:.4g} (printed 21.77) against {base['best']['predicted']['y2']:.4g} at C = "
          f"{c_best:.4f}, so the y2 difference is the C difference.")

    full = [resp for resp, f in l25.items() if not f["cells"]]
    l25txt = []
    for resp, f in l25.items():
        if not f["cells"]:
            continue
        se = f["single_run_edit"]
        l25txt.append(f"{resp}: " + "; ".join(f"{sym}: {n}" for sym, n in f["cells"].items())
                      + f" (one wrong Table-13 value could match at most {se['best']} of the 6 printed R; "
                        f"as printed {se['as_printed']})"
                      + ("" if f["printed_rank_consistent"] else " — this printed ranking does not even "
                                                                  "follow its own printed R"))
    consistent = [r for r, f in l25.items() if f["printed_rank_consistent"]]
    single = [r for r, f in l25.items() if f["cells"] and f["single_run_edit"]["best"] == 6]
    out.append(f"**Table 6 (L25 range analysis).** Rows reproduced in full: {', '.join(full) or 'none'}. "
               "The mismatches: " + "; ".join(l25txt) + ". "
               + ("No single wrong value in Table 13 reproduces any mismatching row, so these are errors in "
                  "Table 6 itself. " if not single else
                  "A single wrong value in Table 13 reproduces: " + ", ".join(single) + ". ")
               + f"{len(consistent)} of {len(l25)} printed rankings follow "
               "the printed R values, so the rankings inherit the errors.")
    return out


def run(out_dir: Path, reference: Path = REFERENCE, n_mc: int = 1000, n_starts: int = 20,
        plots: bool = True) -> dict:
    data, problem, surfaces = load_bbd(reference)
    sections = {"Fit summary (Table 4)": check_fit_summary(surfaces)}
    sections["ANOVA, adequate precision, CV (Table 5, Sec. 4.2)"] = check_anova(surfaces)
    eq_rows, eq = check_equations(data, problem, surfaces)
    sections["Equations in actual units (Eq. 11-13)"] = eq_rows
    des_rows, des = check_desirability(problem, surfaces, n_starts=n_starts)
    sections["Desirability optimum (Sec. 4.3)"] = des_rows
    y3 = y3_investigation(data, problem, surfaces, n_mc=n_mc)
    l25_rows, l25 = check_range_analysis(load_l25(reference))
    sections["L25 range analysis (Table 6)"] = l25_rows
    notes = explanations({"fit": sections["Fit summary (Table 4)"],
                          "anova": sections["ANOVA, adequate precision, CV (Table 5, Sec. 4.2)"],
                          "equations": eq_rows, "y3_std": surfaces["y3"].std_dev}, eq, des, y3, l25)

    out_dir.mkdir(parents=True, exist_ok=True)
    md = ["# Reproduction of the papers' statistics", "",
          "Generated by `workflows/reproduce_papers.py` from `bbdfo_sandstone_design.csv` (paper 000) and "
          "`l25_granite_design.csv` (paper 001). *match*: equal to the printed precision (half a unit of the "
          "last printed digit); `<x` means printed as an upper bound.", ""]
    for title, rows in sections.items():
        n_ok = sum(r.status == "match" for r in rows)
        md += [f"## {title} — {n_ok}/{len(rows)} reproduced", "", markdown_table(rows), ""]
    md += ["## Equations as reproduced (actual units, full quadratic)", ""]
    md += [f"- `{surfaces[y].equation('actual')}`" for y in surfaces]
    md += ["", "## Why the mismatches", ""] + [f"- {n}" for n in notes]
    md += ["", "## Hypothesis checks (numbers)", "", "Desirability limit scenarios:", ""]
    for label, s in des["scenarios"].items():
        md.append(f"- {label}: limits {{{', '.join(f'{y}: [{lo:.4g}, {hi:.4g}]' for y, (lo, hi) in s['limits'].items())}}}, "
                  f"best {s['best']['factors']}, D = {s['best']['desirability']:.4f}, predicted {s['best']['predicted']}")
    md += ["", f"y3 un-rounding Monte Carlo ({y3['n_mc']} draws):", "",
           "| quantity | printed | 2.5 % | median | 97.5 % | share ≤ printed |", "|---|---|---|---|---|---|"]
    md += [f"| {k} | {v['printed']:g} | {v['p2.5']:.5g} | {v['median']:.5g} | {v['p97.5']:.5g} | "
           f"{v['share_below_printed']:.2f} |" for k, v in y3["mc"].items()]
    if plots:
        from yadecal.stats.rsm_plots import desirability_contour, diagnostic_plots
        plot_dir = out_dir / "plots"
        paths = [p for res in surfaces.values() for p in diagnostic_plots(res, plot_dir)]
        names = problem.names
        for a, b in itertools.combinations(names, 2):
            paths.append(desirability_contour(surfaces, _target_goals(), plot_dir / f"D_{a}_{b}.png", (a, b),
                                              hold=des["scenarios"][next(iter(des["scenarios"]))]["best"]["factors"]))
        md += ["", "## Plots", ""] + [f"- `{p.relative_to(out_dir)}`" for p in paths]
    report = out_dir / "report.md"
    report.write_text("\n".join(md) + "\n")
    return {"sections": sections, "notes": notes, "equations": eq, "desirability": des, "y3": y3,
            "l25": l25, "report": report}
