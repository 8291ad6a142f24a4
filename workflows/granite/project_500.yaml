# Shuichang granite at 500 spheres, for the diagnosis (workflows/diagnose_granite.py): the
# fully bonded cohfrict base, no moments.  kn/ks fixed at 2.  The Brazilian disc of a
# 500-sphere prism has 6 spheres across; the calibrator enlarges it to 10 across
# (yadecal/lab/specimen.py, DISC_SPHERES_ACROSS_FOR_CALIBRATION).
model: cohfrict
free:
  bond_tensile_strength: [10.0e6, 150.0e6]
  bond_shear_strength: [50.0e6, 800.0e6]
  contact_modulus: [100.0e9, 400.0e9]
  friction_angle: [10, 50]
fixed: {stiffness_ratio: 2.0}
specimen: {n_particles: 500}
design: {kind: box_behnken, centre_points: 2}
tolerance: 0.05
budget: 400
validation_seeds: 2
max_iterations: 1
engine: {workers: 1}
