"""yadecal: calibrate bonded-particle DEM models of rock on open engines (YADE, LIGGGHTS).

The pipeline, one subpackage a step:

- :mod:`yadecal.lab` — the virtual laboratory (parameters, specimens, engines, run store);
- :mod:`yadecal.stats` — designs, response surfaces with ANOVA, desirability;
- :mod:`yadecal.calibration` — measurements and projects in, validated micro-parameters out;
- :mod:`yadecal.diagnosis` — where a calibrated model fails and which effect is missing;
- :mod:`yadecal.rockmass` — fracture networks, joints and openings;
- :mod:`yadecal.refdem` — a reference DEM for cross-checks;
- :mod:`yadecal.cli` — the ``yadecal`` command.

Units: SI inside (Pa, m, s, kg/m3); conversion only at the edges (measurement files, reports).
"""
__version__ = "0.1.0"
__all__ = ["Factor", "Problem", "__version__"]


def __getattr__(name):      # Factor and Problem on first use: ``import yadecal`` stays light (no numpy)
    if name in ("Factor", "Problem"):
        from yadecal.stats import problem
        return getattr(problem, name)
    raise AttributeError(f"module 'yadecal' has no attribute {name!r}")
