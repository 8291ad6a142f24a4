# Shuichang granite (001_235eceba908ae238.txt): UCS 125.7 MPa, E 55.2 GPa, nu 0.183,
# Brazilian 6.65 MPa (UCS/T = 19), Mohr-Coulomb c 12.35 MPa, phi 41.5 deg over sigma3 10-25 MPa.
# Base model: fully bonded cohfrict, no moments.  kn/ks is fixed at 2 (nu ~ 0.18 on these
# packings) to keep the design at four factors.
model: cohfrict
free:
  bond_tensile_strength: [10.0e6, 150.0e6]
  bond_shear_strength: [50.0e6, 500.0e6]
  contact_modulus: [100.0e9, 400.0e9]
  friction_angle: [15, 50]
fixed: {stiffness_ratio: 2.0}
specimen: {n_particles: 300}   # the Brazilian disc needs >= 50 spheres (>= 257 here)
design: {kind: box_behnken, centre_points: 2}
tolerance: 0.05
budget: 400
max_iterations: 1
