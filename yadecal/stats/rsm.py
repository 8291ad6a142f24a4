"""Polynomial response surfaces with ANOVA, the way Design-Expert reports them.

Models are fitted by ordinary least squares (statsmodels) in *coded* factors
(-1 ... +1), so that coefficients are comparable between factors; the equation in
actual units is obtained by expanding the coded polynomial exactly.

Terms are named as in Design-Expert: factor letters A, B, C, ... (the letter I is
skipped, as Design-Expert does, because it reads as 1 and as "intercept"), products
``AB``, powers ``A^2``, cubic terms ``ABC``, ``A^2B``, ``A^3``.  A term is stored as
its tuple of exponents: ``(2, 1, 0)`` is ``A^2B``.

>>> import numpy as np
>>> from yadecal.stats.problem import Problem
>>> from yadecal.stats.design import make_design
>>> p = Problem.from_dict({"x1": (0, 10), "x2": (0, 10), "x3": (0, 10)})
>>> d = make_design(p, "box_behnken", center_points=3)
>>> y = 3 + d.actual @ [1.0, 2.0, 0.5]
>>> res = ResponseSurface("linear").fit(d.actual, y, p)
>>> round(res.r2, 6), [round(v, 6) for v in res.coefficients("actual")["estimate"]]
(1.0, [3.0, 1.0, 2.0, 0.5])

Sums of squares
---------------
Type I (sequential, in the term order above), Type II (each term after all terms that
do not contain it, a term containing another if its exponents are all >= the other's,
so ``A^2`` and ``AB`` contain ``A``) and Type III (each term after all other terms; what
Design-Expert prints) are computed as extra sums of squares between statsmodels OLS
fits.  statsmodels' own ``anova_lm`` needs a patsy formula, and patsy does not know
that ``I(A**2)`` is marginal to ``A``, which would make its Type II wrong for response
surfaces; for Types I and III the two agree (checked in the tests).
"""
from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
import statsmodels.api as sm
from scipy import stats
from statsmodels.stats.outliers_influence import variance_inflation_factor

from yadecal.stats.problem import Factor, Problem, as_problem

ORDERS = ("linear", "2fi", "quadratic", "cubic")
Term = tuple  # exponent of each factor, e.g. (1, 1, 0) for AB


# -- terms ---------------------------------------------------------------------

def factor_letters(k: int) -> list[str]:
    """Design-Expert factor letters: A ... H, J ... Z (no I)."""
    letters = [c for c in "ABCDEFGHJKLMNOPQRSTUVWXYZ"]
    if k > len(letters):
        raise ValueError(f"at most {len(letters)} factors can be lettered, got {k}")
    return letters[:k]


def _term_key(t: Term):
    """Design-Expert order: by degree; then more distinct factors first; then A before B."""
    return (sum(t), -sum(e > 0 for e in t), tuple(-e for e in t))


def model_terms(k: int, order: str) -> list[Term]:
    """All terms (intercept excluded) of a full ``order`` model in k factors."""
    if order not in ORDERS:
        raise ValueError(f"unknown model order {order!r}; choose one of {list(ORDERS)}")
    max_degree = {"linear": 1, "2fi": 2, "quadratic": 2, "cubic": 3}[order]
    terms = [t for t in itertools.product(range(max_degree + 1), repeat=k) if 1 <= sum(t) <= max_degree]
    if order == "2fi":
        terms = [t for t in terms if max(t) == 1]
    return sorted(terms, key=_term_key)


def term_name(t: Term, letters: list[str]) -> str:
    if not any(t):
        return "Intercept"
    return "".join(letter + (f"^{e}" if e > 1 else "") for letter, e in zip(letters, t) if e)


def contains(big: Term, small: Term) -> bool:
    """True if ``big`` is a higher-order term built on ``small`` (A^2 and AB contain A)."""
    return big != small and all(b >= s for b, s in zip(big, small))


def model_matrix(coded, terms: list[Term]) -> np.ndarray:
    """Columns: intercept, then one column per term evaluated at the coded points."""
    x = np.atleast_2d(np.asarray(coded, dtype=float))
    cols = [np.ones(len(x))] + [np.prod(x ** np.asarray(t), axis=1) for t in terms]
    return np.column_stack(cols)


def estimable_terms(coded, terms: list[Term]) -> tuple[list[Term], list[Term]]:
    """Split ``terms`` into (estimable, aliased) by adding them in order and keeping
    those that raise the rank of the model matrix, as Design-Expert drops aliased terms."""
    keep: list[Term] = []
    aliased: list[Term] = []
    rank = 1
    for t in terms:
        X = model_matrix(coded, keep + [t])
        r = np.linalg.matrix_rank(X, tol=1e-8 * max(1.0, np.abs(X).max()) * max(X.shape))
        if r > rank:
            keep.append(t)
            rank = r
        else:
            aliased.append(t)
    return keep, aliased


def _replicate_groups(coded) -> np.ndarray:
    """Group label per run: runs at the same design point share a label."""
    _, labels = np.unique(np.round(np.asarray(coded, dtype=float), 9), axis=0, return_inverse=True)
    return labels.ravel()


def _clean_ss(ss: float, total_ss: float) -> float:
    """Sums of squares below 1e-12 of the total are round-off: return 0."""
    return 0.0 if ss <= 1e-12 * total_ss else ss


def _nan_to_none(v):
    if isinstance(v, (float, np.floating)):
        return None if not np.isfinite(v) else float(v)
    if isinstance(v, (np.integer,)):
        return int(v)
    return v


# -- result --------------------------------------------------------------------

@dataclass
class RSMResult:
    """A fitted response surface.  Carries its data and prints its own tables."""

    problem: Problem
    order: str
    response: str
    terms: list
    x_coded: np.ndarray
    y: np.ndarray
    ols: object  # statsmodels RegressionResults
    aliased_terms: list = field(default_factory=list)
    eliminated_terms: list = field(default_factory=list)

    # -- basic quantities ------------------------------------------------------
    @property
    def letters(self) -> list[str]:
        return factor_letters(self.problem.k)

    @property
    def term_names(self) -> list[str]:
        return [term_name(t, self.letters) for t in self.terms]

    @property
    def n(self) -> int:
        return len(self.y)

    @property
    def n_params(self) -> int:
        return len(self.terms) + 1

    @property
    def residual_ss(self) -> float:
        """Residual SS; round-off below 1e-12 of the total SS counts as an exact fit (0)."""
        return _clean_ss(float(self.ols.ssr), self.total_ss)

    @property
    def residual_df(self) -> int:
        return int(round(self.ols.df_resid))

    @property
    def mse(self) -> float:
        return self.residual_ss / self.residual_df if self.residual_df > 0 else float("nan")

    @property
    def total_ss(self) -> float:
        return float(np.sum((self.y - self.y.mean()) ** 2))

    @property
    def model_ss(self) -> float:
        return self.total_ss - self.residual_ss

    @property
    def r2(self) -> float:
        return 1.0 - self.residual_ss / self.total_ss

    @property
    def adj_r2(self) -> float:
        if self.residual_df <= 0:
            return float("nan")
        return 1.0 - self.mse / (self.total_ss / (self.n - 1))

    @property
    def press(self) -> float:
        """Prediction error sum of squares (leave-one-out); NaN if a run has leverage 1."""
        h = self.ols.get_influence().hat_matrix_diag
        if np.any(h > 1 - 1e-10):
            return float("nan")
        return float(np.sum((self.ols.resid / (1 - h)) ** 2))

    @property
    def pred_r2(self) -> float:
        return 1.0 - self.press / self.total_ss

    @property
    def std_dev(self) -> float:
        return math.sqrt(self.mse) if self.residual_df > 0 else float("nan")

    @property
    def mean(self) -> float:
        return float(self.y.mean())

    @property
    def cv_percent(self) -> float:
        """Coefficient of variation, 100 sqrt(MSE) / mean(y)."""
        return 100.0 * self.std_dev / self.mean

    @property
    def adequate_precision(self) -> float:
        """Design-Expert's signal-to-noise ratio: (max yhat - min yhat) / sqrt(mean V(yhat)),
        V(yhat) = p sigma^2 / n averaged over the design points (> 4 is adequate)."""
        fitted = self.ols.fittedvalues
        return float((fitted.max() - fitted.min()) / math.sqrt(self.n_params * self.mse / self.n))

    @property
    def model_f(self) -> float:
        df_model = self.n_params - 1
        if self.residual_df <= 0 or df_model == 0 or self.mse == 0:
            return float("nan")
        return (self.model_ss / df_model) / self.mse

    @property
    def model_p(self) -> float:
        f = self.model_f
        return float(stats.f.sf(f, self.n_params - 1, self.residual_df)) if np.isfinite(f) else float("nan")

    # -- tables -----------------------------------------------------------------
    def _sse(self, terms: list[Term]) -> float:
        return float(sm.OLS(self.y, model_matrix(self.x_coded, terms)).fit().ssr)

    def _term_ss(self, typ: int) -> list[float]:
        full = self.residual_ss
        out = []
        for i, t in enumerate(self.terms):
            if typ == 1:
                ss = self._sse(self.terms[:i]) - self._sse(self.terms[:i + 1])
            elif typ == 2:
                base = [u for u in self.terms if u != t and not contains(u, t)]
                ss = self._sse(base) - self._sse(base + [t])
            elif typ == 3:
                ss = self._sse([u for u in self.terms if u != t]) - full
            else:
                raise ValueError(f"typ must be 1, 2 or 3, got {typ}")
            out.append(max(ss, 0.0))
        return out

    def lack_of_fit(self) -> dict:
        """Lack-of-fit test against pure error from replicated design points.

        ``testable`` is False when there are no replicates (pure-error df 0) or the
        replicates are identical (pure-error SS 0, e.g. DEM reruns on one packing)."""
        groups = _replicate_groups(self.x_coded)
        pe_ss = _clean_ss(float(sum(np.sum((self.y[groups == g] - self.y[groups == g].mean()) ** 2)
                                    for g in np.unique(groups))), self.total_ss)
        pe_df = int(self.n - len(np.unique(groups)))
        lof_ss = max(self.residual_ss - pe_ss, 0.0)
        lof_df = self.residual_df - pe_df
        testable = pe_df > 0 and lof_df > 0 and pe_ss > 0
        f = (lof_ss / lof_df) / (pe_ss / pe_df) if testable else float("nan")
        p = float(stats.f.sf(f, lof_df, pe_df)) if testable else float("nan")
        return {"ss": lof_ss, "df": lof_df, "f": f, "p": p, "pure_error_ss": pe_ss,
                "pure_error_df": pe_df, "testable": bool(testable)}

    def anova(self, typ: int = 3) -> pd.DataFrame:
        """ANOVA table: Model, one row per term, Residual, Lack of Fit, Pure Error, Cor Total.

        Columns ss, df, ms, f, p.  ``typ`` chooses the term sums of squares (Design-Expert
        prints Type III); Model is the regression sum of squares in every case."""
        mse, dfr = self.mse, self.residual_df

        def row(ss, df, test=True):
            ms = ss / df if df > 0 else float("nan")
            f = ms / mse if test and dfr > 0 and mse > 0 and df > 0 else float("nan")
            p = float(stats.f.sf(f, df, dfr)) if np.isfinite(f) else float("nan")
            return {"ss": ss, "df": df, "ms": ms, "f": f, "p": p}

        rows = {"Model": row(self.model_ss, self.n_params - 1)}
        for name, ss in zip(self.term_names, self._term_ss(typ)):
            rows[name] = row(ss, 1)
        rows["Residual"] = row(self.residual_ss, dfr, test=False)
        lof = self.lack_of_fit()
        rows["Lack of Fit"] = {"ss": lof["ss"], "df": lof["df"],
                               "ms": lof["ss"] / lof["df"] if lof["df"] > 0 else float("nan"),
                               "f": lof["f"], "p": lof["p"]}
        rows["Pure Error"] = row(lof["pure_error_ss"], lof["pure_error_df"], test=False)
        rows["Cor Total"] = row(self.total_ss, self.n - 1, test=False)
        return pd.DataFrame.from_dict(rows, orient="index")[["ss", "df", "ms", "f", "p"]]

    def coefficients(self, units: str = "coded") -> pd.DataFrame:
        """Coefficient table.  ``coded``: estimate, standard error, 95 % CI, VIF;
        ``actual``: the estimate of each term of the equation in actual units."""
        names = ["Intercept"] + self.term_names
        if units == "coded":
            ci = np.asarray(self.ols.conf_int(0.05))
            X = model_matrix(self.x_coded, self.terms)
            vif = [float("nan")] + [variance_inflation_factor(X, j) for j in range(1, X.shape[1])]
            return pd.DataFrame({"estimate": self.ols.params, "std_err": self.ols.bse,
                                 "ci_low": ci[:, 0], "ci_high": ci[:, 1], "vif": vif}, index=names)
        if units == "actual":
            poly = self._actual_polynomial()
            terms = sorted(poly, key=_term_key)
            return pd.DataFrame({"estimate": [poly[t] for t in terms]},
                                index=[term_name(t, self.letters) for t in terms])
        raise ValueError(f"units must be 'coded' or 'actual', got {units!r}")

    def _actual_polynomial(self) -> dict:
        """Expand sum b_t prod((x_j - c_j)/h_j)^e_j into monomials of the actual x_j."""
        c = np.array([f.centre for f in self.problem.factors])
        h = np.array([f.half_range for f in self.problem.factors])
        out: dict[Term, float] = {}
        for t, b in zip([(0,) * self.problem.k] + self.terms, np.asarray(self.ols.params)):
            for ms in itertools.product(*(range(e + 1) for e in t)):
                coef = b
                for e, m, cj, hj in zip(t, ms, c, h):
                    coef *= math.comb(e, m) * (-cj) ** (e - m) / hj ** e
                out[ms] = out.get(ms, 0.0) + coef
        return out

    def equation(self, units: str = "actual", decimals: int | None = None,
                 drop_zeros: bool = False) -> str:
        """The fitted polynomial as text, e.g. ``y = -6.95 + 1.00A + 0.46B ...``.

        ``decimals=None`` prints 6 significant figures; ``drop_zeros`` hides terms whose
        printed coefficient is zero at that precision."""
        coefs = self.coefficients(units)["estimate"]
        coefs = coefs.where(coefs.abs() > 1e-12 * coefs.abs().max(), 0.0)  # round-off -> 0
        fmt = (lambda v: f"{v:.{decimals}f}") if decimals is not None else (lambda v: f"{v:.6g}")
        parts = []
        for name, v in coefs.items():
            text = fmt(abs(v))
            if drop_zeros and name != "Intercept" and float(text) == 0:
                continue
            sign = "-" if v < 0 and float(text) != 0 else "+"
            body = text if name == "Intercept" else f"{text}{name}"
            parts.append((sign, body))
        first_sign, first = parts[0]
        s = ("-" if first_sign == "-" else "") + first
        s += "".join(f" {sign} {body}" for sign, body in parts[1:])
        return f"{self.response} = {s}"

    def model_summary(self) -> pd.DataFrame:
        """Design-Expert's fit summary for this data: linear -> 2FI -> quadratic -> cubic."""
        return sequential_model_summary(self.x_coded, self.y, self.problem, self.response)

    # -- prediction ---------------------------------------------------------------
    def predict(self, X_actual, return_ci: bool = False, alpha: float = 0.05):
        """Predicted mean response at actual factor settings ((n, k), (k,) or a DataFrame).

        With ``return_ci`` returns ``(yhat, lower, upper)``: the 100(1-alpha) % confidence
        interval of the mean response."""
        coded = self.problem.to_coded(_as_matrix(X_actual, self.problem))
        X = model_matrix(coded, self.terms)
        yhat = X @ np.asarray(self.ols.params)
        if not return_ci:
            return yhat
        se = np.sqrt(np.einsum("ij,jk,ik->i", X, np.asarray(self.ols.cov_params()), X))
        q = stats.t.ppf(1 - alpha / 2, self.residual_df)
        return yhat, yhat - q * se, yhat + q * se

    @property
    def fitted(self) -> np.ndarray:
        return np.asarray(self.ols.fittedvalues)

    @property
    def residuals(self) -> np.ndarray:
        return np.asarray(self.ols.resid)

    # -- reporting -------------------------------------------------------------------
    def fit_statistics(self) -> dict:
        return {"std_dev": self.std_dev, "mean": self.mean, "cv_percent": self.cv_percent,
                "r2": self.r2, "adj_r2": self.adj_r2, "pred_r2": self.pred_r2, "press": self.press,
                "adequate_precision": self.adequate_precision}

    def summary(self) -> str:
        legend = ", ".join(f"{L} = {f.name}" + (f" [{f.unit}]" if f.unit else "")
                           for L, f in zip(self.letters, self.problem.factors))
        lof = self.lack_of_fit()
        lines = [f"Response {self.response}: {self.order} model, {self.n} runs ({legend})"]
        if self.aliased_terms:
            lines.append("Aliased terms removed: " + ", ".join(term_name(t, self.letters) for t in self.aliased_terms))
        if self.eliminated_terms:
            lines.append("Eliminated (backward, hierarchical): " +
                         ", ".join(term_name(t, self.letters) for t in self.eliminated_terms))
        lines += ["", "ANOVA (Type III partial sums of squares)",
                  format_table(self.anova(3)), ""]
        if not lof["testable"]:
            lines.append("Lack of fit: not testable (pure error SS is 0 or has 0 df: replicates "
                         "identical or absent; rerun centre points on different packings)")
        st = self.fit_statistics()
        lines += ["", "  ".join(f"{k} = {v:.6g}" for k, v in st.items()), "",
                  "Coefficients in coded factors", format_table(self.coefficients("coded")), "",
                  "Equation in coded factors:", "  " + self.equation("coded"),
                  "Equation in actual factors:", "  " + self.equation("actual")]
        return "\n".join(lines)

    def to_dict(self) -> dict:
        """JSON-able summary: fit statistics, Type III ANOVA, lack of fit, equations, coefficients."""
        a = self.anova(3)
        lof = self.lack_of_fit()
        d = {"response": self.response, "order": self.order,
             "factors": dict(zip(self.letters, self.problem.names)),
             "terms": self.term_names,
             "aliased_terms": [term_name(t, self.letters) for t in self.aliased_terms],
             "eliminated_terms": [term_name(t, self.letters) for t in self.eliminated_terms],
             "r2": self.r2, "adj_r2": self.adj_r2, "pred_r2": self.pred_r2,
             "model_f": self.model_f, "model_p": self.model_p,
             "residual_ss": self.residual_ss, "residual_df": self.residual_df,
             "adequate_precision": self.adequate_precision, "cv_percent": self.cv_percent,
             "std_dev": self.std_dev, "mean": self.mean,
             "anova": [{"term": name, "ss": r.ss, "df": int(r.df), "f": r.f, "p": r.p}
                       for name, r in a.iterrows()],
             "lack_of_fit": lof,
             "equation_actual": self.equation("actual"), "equation_coded": self.equation("coded"),
             "coefficients_coded": self.coefficients("coded")["estimate"].to_dict(),
             "coefficients_actual": self.coefficients("actual")["estimate"].to_dict()}
        return to_jsonable(d)


def to_jsonable(obj):
    """Nested dicts/lists with numpy scalars -> plain Python; NaN and inf -> None."""
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    return _nan_to_none(obj)


def format_table(df: pd.DataFrame) -> str:
    return df.to_string(float_format=lambda v: f"{v:.6g}", na_rep="")


def _as_matrix(X, problem: Problem) -> np.ndarray:
    if isinstance(X, pd.DataFrame):
        missing = [n for n in problem.names if n not in X.columns]
        if missing:
            raise KeyError(f"factor column(s) {missing} missing; columns are {list(X.columns)}")
        X = X[problem.names].to_numpy(dtype=float)
    x = np.atleast_2d(np.asarray(X, dtype=float))
    if x.shape[1] != problem.k:
        raise ValueError(f"expected {problem.k} factor columns ({problem.names}), got {x.shape[1]}")
    return x


# -- estimator -------------------------------------------------------------------

class ResponseSurface:
    """Polynomial response-surface model, fitted in coded factors.

    ``order``: ``linear``, ``2fi``, ``quadratic`` or ``cubic``.  Terms the design cannot
    estimate are dropped as aliased (never an error).  ``eliminate=True`` runs
    hierarchical backward elimination: repeatedly remove the term with the largest
    Type III p-value above ``alpha`` among the terms no other kept term contains.
    """

    def __init__(self, order: str = "quadratic", eliminate: bool = False, alpha: float = 0.1):
        if order not in ORDERS:
            raise ValueError(f"unknown model order {order!r}; choose one of {list(ORDERS)}")
        if not 0 < alpha < 1:
            raise ValueError(f"alpha must lie in (0, 1), got {alpha}")
        self.order, self.eliminate, self.alpha = order, eliminate, alpha

    def fit(self, X_actual, y, problem=None, response: str | None = None) -> RSMResult:
        """Fit to factor settings in actual units.  ``problem`` defaults to the data's
        min/max per factor (columns of a DataFrame give the names)."""
        if problem is None:
            problem = problem_from_data(X_actual)
        problem = as_problem(problem)
        x = _as_matrix(X_actual, problem)
        yv = np.asarray(y, dtype=float).ravel()
        if len(yv) != len(x):
            raise ValueError(f"{len(x)} runs but {len(yv)} responses")
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(yv))):
            raise ValueError("factor settings and responses must be finite (no NaN)")
        response = response or (getattr(y, "name", None) or "y")
        coded = problem.to_coded(x)
        terms, aliased = estimable_terms(coded, model_terms(problem.k, self.order))
        result = _fit_terms(problem, self.order, str(response), terms, coded, yv, aliased)
        if self.eliminate:
            result = _backward_eliminate(result, self.alpha)
        return result


def _fit_terms(problem, order, response, terms, coded, y, aliased=(), eliminated=()) -> RSMResult:
    ols = sm.OLS(y, model_matrix(coded, terms)).fit()
    return RSMResult(problem, order, response, list(terms), coded, y, ols,
                     list(aliased), list(eliminated))


def _backward_eliminate(result: RSMResult, alpha: float) -> RSMResult:
    while result.terms and result.residual_df > 0:
        p = result.anova(3)["p"].iloc[1:1 + len(result.terms)].to_numpy()
        removable = [i for i, t in enumerate(result.terms)
                     if not any(contains(u, t) for u in result.terms)]
        worst = max(removable, key=lambda i: -1.0 if np.isnan(p[i]) else p[i])
        if not p[worst] > alpha:
            break
        kept = [t for i, t in enumerate(result.terms) if i != worst]
        result = _fit_terms(result.problem, result.order, result.response, kept, result.x_coded,
                            result.y, result.aliased_terms, result.eliminated_terms + [result.terms[worst]])
    return result


def problem_from_data(X) -> Problem:
    """A Problem spanning the data's min/max per factor column (names from a DataFrame)."""
    if isinstance(X, pd.DataFrame):
        names, x = list(map(str, X.columns)), X.to_numpy(dtype=float)
    else:
        x = np.atleast_2d(np.asarray(X, dtype=float))
        names = [f"x{j + 1}" for j in range(x.shape[1])]
    return Problem(tuple(Factor(n, float(lo), float(hi)) for n, lo, hi in zip(names, x.min(0), x.max(0))))


def sequential_model_summary(x_coded, y, problem: Problem, response: str = "y") -> pd.DataFrame:
    """Fit summary: each model order against the previous one (sequential SS, F, p),
    its lack of fit, and R^2, adjusted R^2, predicted R^2.  ``aliased`` flags an order
    the design cannot estimate in full (its estimable part is fitted and reported)."""
    rows, prev = {}, None
    for order in ORDERS:
        terms, aliased = estimable_terms(x_coded, model_terms(problem.k, order))
        res = _fit_terms(problem, order, response, terms, x_coded, np.asarray(y, float), aliased)
        if prev is None:
            seq_ss, seq_df = res.model_ss, res.n_params - 1
        else:
            seq_ss = max(prev.residual_ss - res.residual_ss, 0.0)
            seq_df = res.n_params - prev.n_params
        ok = seq_df > 0 and res.residual_df > 0 and res.mse > 0
        f = (seq_ss / seq_df) / res.mse if ok else float("nan")
        lof = res.lack_of_fit()
        rows[order] = {"source": f"{order} vs {'mean' if prev is None else prev.order}",
                       "seq_ss": seq_ss, "seq_df": seq_df,
                       "seq_ms": seq_ss / seq_df if seq_df > 0 else float("nan"),
                       "seq_f": f, "seq_p": float(stats.f.sf(f, seq_df, res.residual_df)) if ok else float("nan"),
                       "lof_ss": lof["ss"], "lof_df": lof["df"], "lof_f": lof["f"], "lof_p": lof["p"],
                       "std_dev": res.std_dev, "r2": res.r2, "adj_r2": res.adj_r2,
                       "pred_r2": res.pred_r2, "press": res.press, "aliased": bool(aliased)}
        prev = res
    return pd.DataFrame.from_dict(rows, orient="index")


__all__ = ["ORDERS", "ResponseSurface", "RSMResult", "model_terms", "term_name", "factor_letters",
           "model_matrix", "estimable_terms", "sequential_model_summary", "contains",
           "problem_from_data", "to_jsonable", "format_table"]
