"""A small reference DEM in NumPy for cross-checking the YADE scenes (not a replacement)."""
