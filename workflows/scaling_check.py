"""How well does dimensional scaling hold in YADE?

At fixed dimensionless micro-parameters (kn/ks, friction, shear/tensile bond strength ratio)
a quasi-static bonded-particle model should give strengths proportional to the bond strength,
moduli proportional to the contact modulus, the same Poisson's ratio, and a triaxial result at
confinement s3 and bond strength sb equal to lambda x the one at s3 / lambda and sb / lambda.
This runs those pairs on the same packings and prints the ratios (1.000 = exact scaling).

    python workflows/scaling_check.py [--particles 300] [--seeds 1 2] [--store DIR] [--json OUT]
"""
import argparse
import json

from yadecal.lab.laboratory import Laboratory
from yadecal.lab.specimen import Specimen

BASE = {"bond_tensile_strength": 20e6, "bond_shear_strength": 20e6, "contact_modulus": 20e9,
        "stiffness_ratio": 2.0, "friction_angle": 30.0}


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--particles", type=int, default=300)
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--factor", type=float, default=2.0)
    ap.add_argument("--store", default=None)
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    lab = Laboratory(a.store)
    f = a.factor
    cases = {   # name -> (material, test, confining pressure)
        "ucs ref": (BASE, "ucs", 0.0),
        "ucs strength x f": ({**BASE, "bond_tensile_strength": f * 20e6, "bond_shear_strength": f * 20e6}, "ucs", 0.0),
        "ucs modulus x f": ({**BASE, "contact_modulus": f * 20e9}, "ucs", 0.0),
        "tension ref": (BASE, "direct_tension", 0.0),
        "tension strength x f": ({**BASE, "bond_tensile_strength": f * 20e6, "bond_shear_strength": f * 20e6},
                                 "direct_tension", 0.0),
        "triaxial ref 5 MPa": (BASE, "triaxial_compression", 5e6),
        "triaxial strength x f, f x 5 MPa": ({**BASE, "bond_tensile_strength": f * 20e6,
                                              "bond_shear_strength": f * 20e6}, "triaxial_compression", f * 5e6),
    }
    reqs = []
    for seed in a.seeds:
        spec = Specimen(n_particles=a.particles, seed=seed)
        for name, (mat, test, cp) in cases.items():
            cond = {"confining_pressure": cp} if test.startswith("triaxial") else {}
            reqs.append(((seed, name), lab.request(test, material=mat, conditions=cond, specimen=spec)))
    res = dict(zip([k for k, _ in reqs], lab.run_many([q for _, q in reqs], workers=1, desc="scaling check")))

    def prop(seed, name, p):
        r = res[(seed, name)]
        return r.properties.get(p) if r.ok else float("nan")

    checks = [  # (label, numerator case, denominator case, property, expected ratio)
        ("UCS peak: strength x f / ref", "ucs strength x f", "ucs ref", "peak_stress", f),
        ("E: strength x f / ref", "ucs strength x f", "ucs ref", "youngs_modulus", 1.0),
        ("nu: strength x f / ref", "ucs strength x f", "ucs ref", "poissons_ratio", 1.0),
        ("E: modulus x f / ref", "ucs modulus x f", "ucs ref", "youngs_modulus", f),
        ("UCS peak: modulus x f / ref", "ucs modulus x f", "ucs ref", "peak_stress", 1.0),
        ("nu: modulus x f / ref", "ucs modulus x f", "ucs ref", "poissons_ratio", 1.0),
        ("tensile strength: strength x f / ref", "tension strength x f", "tension ref", "tensile_strength", f),
        ("triaxial peak: (strength, s3) x f / ref", "triaxial strength x f, f x 5 MPa", "triaxial ref 5 MPa",
         "peak_stress", f),
    ]
    out = []
    print(f"{'check':44s} " + " ".join(f"seed {s:>3d}" for s in a.seeds) + "   (ratio / expected; 1 = exact)")
    for label, num, den, p, expected in checks:
        vals = [prop(s, num, p) / prop(s, den, p) / expected for s in a.seeds]
        out.append({"check": label, "normalised_ratio": vals})
        print(f"{label:44s} " + " ".join(f"{v:8.4f}" for v in vals))
    wall = sum(r.wall_time_s for r in res.values() if not r.cached)
    print(f"{len(res)} runs, {wall:.0f} s of new DEM wall time, {a.particles} spheres")
    if a.json:
        json.dump({"particles": a.particles, "seeds": a.seeds, "factor": f, "checks": out}, open(a.json, "w"), indent=1)


if __name__ == "__main__":
    main()
