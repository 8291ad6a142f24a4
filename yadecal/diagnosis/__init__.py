"""Diagnosis: compare a calibrated model with the measurements, say where it fails, screen
and confirm the physical effects that could be missing (the effects catalogue), and twin
experiments that test the diagnosis on data with a known hidden effect."""

# How a candidate is confirmed (Diagnoser's confirm_by); here, where the command line can read it
# without importing the statistics.
CONFIRM_BY = ("refit", "screened_optimum", "recalibration", "scaled")
