"""yadecal: calibrate bonded-particle DEM models of rock on open engines (YADE, LIGGGHTS).

Units: SI inside (Pa, m, s, kg/m3); conversion only at the edges (measurement files, reports).
"""
from .problem import Factor, Problem

__version__ = "0.1.0"
__all__ = ["Factor", "Problem", "__version__"]
