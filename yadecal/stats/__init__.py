"""Statistics, pure functions: the problem description (names and bounds), designed
experiments, quadratic response surfaces with ANOVA, desirability optimisation, range
analysis, strength envelopes, and their plots.  No DEM runs here."""
from yadecal.stats.problem import Factor, Problem

__all__ = ["Factor", "Problem"]
