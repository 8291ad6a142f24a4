"""Calibration: measurements and project files in, a validated set of micro-parameters out
(designs of lab runs, response surfaces, desirability optimum, validation by real DEM runs),
with its report."""
