# The base model of docs/tutorial.md: fully bonded cohfrict spheres, bond strength (tensile =
# shear) and contact modulus free, kn/ks and friction fixed; 150 spheres so that the whole
# tutorial runs in well under an hour on one core.
model: cohfrict
free:
  bond_tensile_strength: [10.0e6, 40.0e6]
  contact_modulus: [10.0e9, 40.0e9]
fixed: {stiffness_ratio: 2.0, friction_angle: 30.0}
tied:
  bond_shear_strength: {to: bond_tensile_strength, factor: 1.0}
specimen: {n_particles: 150}
design: {kind: central_composite, centre_points: 3}
tolerance: 0.05
budget: 200
validation_seeds: 3
max_iterations: 1
engine: {workers: 1}
