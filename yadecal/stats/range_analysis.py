"""Range analysis of an orthogonal-array (Taguchi) experiment.

For every factor and response: the level means K_1 ... K_s (the mean response over the
runs at each level of the factor), the range R = max K - min K, and the factors ranked
by R, largest first.  In an orthogonal array every level of one factor meets every
level of any other factor equally often, so the level means of one factor are not
biased by the others; :attr:`RangeAnalysis.orthogonal` says whether the data are such
an array.

>>> import pandas as pd
>>> df = pd.DataFrame({"a": [1, 1, 2, 2], "b": [1, 2, 1, 2], "y": [1.0, 2.0, 5.0, 6.0]})
>>> ra = range_analysis(df, ["a", "b"], ["y"])
>>> ra.ranges.loc["y"].to_dict(), ra.ranking["y"]
({'a': 4.0, 'b': 1.0}, ['a', 'b'])
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from yadecal.stats.design import is_orthogonal_array, level_codes


@dataclass
class RangeAnalysis:
    """``level_means[response]``: DataFrame, rows = level index 1 ... s, columns = factors
    (the actual level values are in ``levels``); ``ranges``: responses x factors R;
    ``ranking[response]``: factors by decreasing R."""

    factors: list
    responses: list
    levels: dict
    level_means: dict
    ranges: pd.DataFrame
    ranking: dict
    orthogonal: bool

    def table(self) -> str:
        lines = [f"Orthogonal array (strength 2): {'yes' if self.orthogonal else 'NO'}"]
        for r in self.responses:
            lines += ["", f"Response {r}: level means K_i", self.level_means[r].to_string(float_format="%.5g"),
                      "R   " + "  ".join(f"{f}={self.ranges.loc[r, f]:.5g}" for f in self.factors),
                      "Ranking: " + " > ".join(self.ranking[r])]
        return "\n".join(lines)

    def to_dict(self) -> dict:
        return {"orthogonal": self.orthogonal,
                "levels": {f: [float(v) for v in vals] for f, vals in self.levels.items()},
                "responses": {r: {"level_means": {f: [float(v) for v in self.level_means[r][f].dropna()]
                                                  for f in self.factors},
                                  "range": {f: float(self.ranges.loc[r, f]) for f in self.factors},
                                  "ranking": list(self.ranking[r])}
                              for r in self.responses}}


def range_analysis(data: pd.DataFrame, factors: list[str], responses: list[str]) -> RangeAnalysis:
    """Level means, ranges R and factor ranking of ``responses`` over ``factors``."""
    missing = [c for c in list(factors) + list(responses) if c not in data.columns]
    if missing:
        raise KeyError(f"column(s) {missing} not in the data; columns are {list(data.columns)}")
    codes = np.column_stack([level_codes(data[f]) for f in factors])
    levels = {f: np.unique(data[f].to_numpy(dtype=float)) for f in factors}
    level_means, ranges, ranking = {}, {}, {}
    for r in responses:
        y = data[r].to_numpy(dtype=float)
        # one Series per factor, indexed by level code; mixed-level arrays leave NaN
        means = pd.DataFrame({f: pd.Series(y).groupby(codes[:, j]).mean() for j, f in enumerate(factors)})
        means.index = [f"K{i + 1}" for i in range(len(means))]
        level_means[r] = means
        ranges[r] = {f: float(means[f].max() - means[f].min()) for f in factors}
        ranking[r] = sorted(factors, key=lambda f: -ranges[r][f])
    return RangeAnalysis(list(factors), list(responses), levels, level_means,
                         pd.DataFrame.from_dict(ranges, orient="index")[list(factors)], ranking,
                         is_orthogonal_array(codes, strength=2) if len(factors) >= 2 else True)


__all__ = ["RangeAnalysis", "range_analysis"]
