# Calibration of the frictional part of a non-bonded (granular) model on LIGGGHTS against a
# friction angle at a porosity (003_da92f10f9c887c06.txt, Fig. 10c; the numbers and where
# they come from are in friction_porosity.csv).  Run by workflows/calibrate_granular_friction.py.
engines:
  triaxial_compression: liggghts     # the measured triaxial test runs on LIGGGHTS
free:
  friction_angle: [15, 45]           # grain-grain sliding friction angle, deg (mu 0.27-1.0)
  compaction_friction_deg: [0, 30]   # friction while the grains settle: sets the porosity
liggghts:
  rolling_model: "off"               # make rolling_strength free with rolling_model: epsd2
specimen: {n_particles: 500, width: 0.05, height: 0.1, size_ratio: 1.66, seed: 1}
design: {kind: central_composite, centre_points: 3}
tolerance: 0.05
budget: 60
validation_seeds: 3
max_iterations: 2
engine: {workers: 1, timeout: 900}
