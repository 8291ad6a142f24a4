"""Diagnosis: compare a calibrated model with the measurements, say where it fails, screen
and confirm the physical effects that could be missing (the effects catalogue), and twin
experiments that test the diagnosis on data with a known hidden effect."""
