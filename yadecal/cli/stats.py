"""Command-line front ends of the statistics core: ``yadecal rsm``, ``optimize``, ``range``.

Each command reads a CSV with one row per run (factor settings in actual units and
the measured responses), so it works on any designed experiment, whoever ran it.
"""
from __future__ import annotations

import json
from pathlib import Path

import click

from yadecal.cli.options import LazyChoice, check_out_file

# numpy, pandas, scipy and statsmodels are imported inside the commands: building the
# command line (``yadecal --help``, ``yadecal params``) must not pay for them.


def _names(value: str, option: str) -> list[str]:
    names = [v.strip() for v in (value or "").split(",") if v.strip()]
    if not names:
        raise click.BadParameter("give at least one column name, comma-separated", param_hint=option)
    return names


def _read_runs(path: str, columns: list[str]):
    """Read the run table (a pandas DataFrame); every named column must exist and be numeric
    without gaps."""
    import numpy as np
    import pandas as pd
    try:
        df = pd.read_csv(path)
    except (OSError, pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
        raise click.ClickException(f"{path}: cannot read as CSV ({exc})")
    for c in columns:
        if c not in df.columns:
            raise click.ClickException(f"{path}: no column {c!r}; columns are {list(df.columns)}")
        values = pd.to_numeric(df[c], errors="coerce")
        bad = np.flatnonzero(values.isna().to_numpy())
        if bad.size:
            raise click.ClickException(f"{path}: column {c!r} has missing or non-numeric values "
                                       f"in data row(s) {[int(i) + 1 for i in bad]}")
        df[c] = values.astype(float)
    return df


def _key_values(items, option: str, parse=float) -> dict:
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise click.BadParameter(f"expected RESPONSE=VALUE, got {item!r}", param_hint=option)
        try:
            out[key.strip()] = parse(value.strip())
        except ValueError as exc:
            raise click.BadParameter(f"{item!r}: {exc}", param_hint=option)
    return out


def _limits(text: str) -> tuple[float, float]:
    low, sep, high = text.partition(":")
    if not sep:
        raise ValueError("limits are written LOW:HIGH")
    return float(low), float(high)


def _write_json(path, payload) -> None:
    from yadecal.stats.rsm import to_jsonable
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Path(path).write_text(json.dumps(to_jsonable(payload), indent=2, allow_nan=False))
    click.echo(f"wrote {path}")


_FACTORS = click.option("--factors", required=True,
                        help="Comma-separated factor columns (micro-parameters), in actual units.")
_MODEL = click.option("--model", type=LazyChoice("yadecal.stats.rsm", "ORDERS", "ORDER"), default="quadratic",
                      show_default=True, help="Polynomial order of the response surface: linear, 2fi, "
                                              "quadratic or cubic (yadecal.stats.rsm.ORDERS).")
_JSON = click.option("--json", "json_out", type=click.Path(dir_okay=False), callback=check_out_file,
                     help="Also write the results as JSON to this file.")


@click.command("rsm")
@click.argument("data", type=click.Path(exists=True, dir_okay=False))
@_FACTORS
@click.option("--responses", required=True, help="Comma-separated response columns (macro-properties).")
@_MODEL
@click.option("--eliminate", is_flag=True,
              help="Hierarchical backward elimination of insignificant terms.")
@click.option("--alpha", type=float, default=0.1, show_default=True,
              help="p-value above which --eliminate removes a term.")
@_JSON
def rsm_cmd(data, factors, responses, model, eliminate, alpha, json_out):
    """Fit response surfaces and print the fit summary, ANOVA and coefficients.

    For each response: the sequential model comparison (linear, 2FI, quadratic, cubic;
    aliased models flagged), the Type III ANOVA of the chosen model with lack of fit
    against pure error, R², adjusted and predicted R², adequate precision, CV %, and the
    coefficients in coded factors and the equation in actual factors.  Factor ranges
    (coded -1/+1) are the data's min/max per factor column.
    """
    from yadecal.stats.rsm import ResponseSurface, format_table, problem_from_data
    fac, resp = _names(factors, "--factors"), _names(responses, "--responses")
    df = _read_runs(data, fac + resp)
    problem = problem_from_data(df[fac])
    payload = {}
    for r in resp:
        res = ResponseSurface(model, eliminate=eliminate, alpha=alpha).fit(df[fac], df[r], problem, r)
        summary = res.model_summary()
        click.echo(f"=== {r} ===")
        click.echo("Fit summary (sequential model sums of squares)")
        click.echo(format_table(summary))
        click.echo("")
        click.echo(res.summary())
        click.echo("")
        payload[r] = {**res.to_dict(), "model_summary": summary.reset_index(names="model").to_dict("records")}
    if json_out:
        _write_json(json_out, payload)


@click.command("optimize")
@click.argument("data", type=click.Path(exists=True, dir_okay=False))
@_FACTORS
@click.option("--target", "targets", multiple=True, metavar="RESPONSE=VALUE",
              help="Target-is-best goal, e.g. the laboratory value: --target ucs=102.61. Repeatable.")
@click.option("--maximize", "maxima", multiple=True, metavar="RESPONSE", help="Larger-is-better goal.")
@click.option("--minimize", "minima", multiple=True, metavar="RESPONSE", help="Smaller-is-better goal.")
@click.option("--limits", "limits", multiple=True, metavar="RESPONSE=LOW:HIGH",
              help="Desirability limits L, U of a response (default: its observed min and max).")
@click.option("--importance", "importances", multiple=True, metavar="RESPONSE=R",
              help="Importance r (1-5) of a response in the overall desirability (default 3).")
@_MODEL
@click.option("--n-starts", type=int, default=30, show_default=True, help="Optimiser starting points.")
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of the starting points.")
@_JSON
def optimize_cmd(data, factors, targets, maxima, minima, limits, importances, model, n_starts, seed,
                 json_out):
    """Find the factor settings of maximum overall desirability (Derringer-Suich).

    Each response with a goal gets a quadratic (or --model) response surface; the
    individual desirabilities are combined as the importance-weighted geometric mean D
    and D is maximised within the factor ranges of the data by multi-start search.
    Prints the best solution and the other distinct good solutions.
    """
    from yadecal.stats.desirability import Goal, optimize
    from yadecal.stats.rsm import ResponseSurface, problem_from_data
    fac = _names(factors, "--factors")
    goal_kind = {**{r: "maximize" for r in maxima}, **{r: "minimize" for r in minima}}
    target_values = _key_values(targets, "--target")
    goal_kind.update({r: "target" for r in target_values})
    if not goal_kind:
        raise click.UsageError("give at least one goal: --target, --maximize or --minimize")
    lim = _key_values(limits, "--limits", _limits)
    imp = _key_values(importances, "--importance")
    for opt, given in (("--limits", lim), ("--importance", imp)):
        stray = set(given) - set(goal_kind)
        if stray:
            raise click.BadParameter(f"{sorted(stray)} have no goal", param_hint=opt)
    df = _read_runs(data, fac + list(goal_kind))
    problem = problem_from_data(df[fac])
    try:
        goals = {r: Goal(kind, target=target_values.get(r), low=lim.get(r, (None, None))[0],
                         high=lim.get(r, (None, None))[1], importance=imp.get(r, 3.0))
                 for r, kind in goal_kind.items()}
        surfaces = {r: ResponseSurface(model).fit(df[fac], df[r], problem, r) for r in goal_kind}
        result = optimize(surfaces, goals, problem, n_starts=n_starts, seed=seed)
    except ValueError as exc:
        raise click.ClickException(str(exc))
    for rank, sol in enumerate(result.solutions, 1):
        facs = ", ".join(f"{k} = {v:.6g}" for k, v in sol["factors"].items())
        pred = ", ".join(f"{k} = {v:.6g} (d = {sol['individual'][k]:.4f})" for k, v in sol["predicted"].items())
        click.echo(f"#{rank}  D = {sol['desirability']:.4f}  {facs}\n     predicted: {pred}")
    if json_out:
        _write_json(json_out, result.to_dict())


@click.command("range")
@click.argument("data", type=click.Path(exists=True, dir_okay=False))
@_FACTORS
@click.option("--responses", required=True, help="Comma-separated response columns.")
@_JSON
def range_cmd(data, factors, responses, json_out):
    """Range analysis of an orthogonal-array (Taguchi) experiment.

    For each response: the level means K_i of every factor, the range R = max K - min K,
    and the factors ranked by R (larger R, stronger influence).  Also checks that the
    factor columns form an orthogonal array.
    """
    from yadecal.stats.range_analysis import range_analysis
    fac, resp = _names(factors, "--factors"), _names(responses, "--responses")
    df = _read_runs(data, fac + resp)
    ra = range_analysis(df, fac, resp)
    click.echo(ra.table())
    if json_out:
        _write_json(json_out, ra.to_dict())
