"""Shared access to the reference data of the papers (paper 000: BB-DFO sandstone)."""
from pathlib import Path

import pandas as pd

from yadecal.stats.problem import Problem

REFERENCE = Path(__file__).resolve().parent.parent.parent / "shared" / "reference"   # shared/ beside the checkout
BBD = pd.read_csv(REFERENCE / "bbdfo_sandstone_design.csv")
L25 = pd.read_csv(REFERENCE / "l25_granite_design.csv")
BBD_PROBLEM = Problem.from_dict({"bond_strength_MPa": (50, 150, "MPa"), "contact_modulus_GPa": (20, 60, "GPa"),
                                 "stiffness_ratio": (1, 3)})
RESPONSES = {"y1": "ucs_MPa", "y2": "youngs_modulus_GPa", "y3": "poissons_ratio"}
