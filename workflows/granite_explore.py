"""Which effect (or pair) can reach the Shuichang granite's UCS/T (18.9) at all?  Single DEM
runs, before any diagnosis: each case is one micro-parameter set (effects switched on by their
parameters), run as UCS, direct tension and (with --brazilian) a Brazilian test on the disc
enlarged to 10 spheres across, on one packing.  Prints UCS, T, UCS/T, E, nu, the bond
coordination number (bonds per sphere) and the porosity of each specimen.  For the Brazilian
test it prints the lab's T_br (the load at which the disc failed at its centre,
curves.brazilian_failure, since session 4) beside the peak of the whole curve (T_pk,
tensile_strength_peak: what the lab reported before).

    python workflows/granite_explore.py [--particles 500] [--seed 1] [--brazilian] [--store DIR]
        [--case "label:bond_detection_factor=1.4,unbonded_fraction=0.3"] ...

Without --case the built-in cases below run.  Specimen factors (compaction_friction_deg,
clump_spheres, clump_aspect) go to the packing, numerical settings (bond_detection_factor) to
the scene, the rest to the material.  Bond strengths set the scale only: UCS/T depends on the
dimensionless factors (shear/tensile bond strength, friction, effects).
"""
import argparse
import json
from pathlib import Path

from yadecal.lab.laboratory import Laboratory
from yadecal.lab.parameters import NUMERICS
from yadecal.lab.specimen import Specimen, bond_coordination_number, disc_resolution

BASE = {"bond_tensile_strength": 20e6, "bond_shear_strength": 200e6, "contact_modulus": 250e9,
        "stiffness_ratio": 2.0, "friction_angle": 30.0}
SPECIMEN_KEYS = ("compaction_friction_deg", "clump_spheres", "clump_aspect")
CASES = [
    "base:",
    "friction50:friction_angle=50",
    "rolling:rolling_stiffness=1.0,rolling_strength=0.3",
    "range1.4:bond_detection_factor=1.4",
    "range1.4,shear/tens2:bond_detection_factor=1.4,bond_shear_strength=40e6",
    "range1.4+unbonded0.3:bond_detection_factor=1.4,unbonded_fraction=0.3",
    "range1.4+unbonded0.5:bond_detection_factor=1.4,unbonded_fraction=0.5",
    "range1.6+unbonded0.6:bond_detection_factor=1.6,unbonded_fraction=0.6",
    "range1.4+cv0.5:bond_detection_factor=1.4,strength_cv=0.5",
    "range1.2+rolling0.1:bond_detection_factor=1.2,rolling_stiffness=0.5,rolling_strength=0.1",
    "range1.4+rolling:bond_detection_factor=1.4,rolling_stiffness=1.0,rolling_strength=0.3",
    "range1.4+rolling,s/t3:bond_detection_factor=1.4,rolling_stiffness=1.0,rolling_strength=0.3,"
    "bond_shear_strength=60e6",
    "clump1.6:clump_aspect=1.6",
    "clump1.9:clump_aspect=1.9",
    "clump1.6+range1.2:clump_aspect=1.6,bond_detection_factor=1.2",
    "clump1.9+range1.4:clump_aspect=1.9,bond_detection_factor=1.4",
]


def parse_case(text):
    label, _, body = text.partition(":")
    values = {}
    for item in filter(None, body.split(",")):
        k, _, v = item.partition("=")
        values[k.strip()] = float(v)
    return label, values


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--particles", type=int, default=500)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--case", action="append", default=None)
    ap.add_argument("--brazilian", action="store_true", help="also the Brazilian test on the 10-across disc")
    ap.add_argument("--tests", default="ucs,direct_tension")
    ap.add_argument("--store", default=None)
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    lab = Laboratory(a.store)
    tests = a.tests.split(",") + (["brazilian"] if a.brazilian else [])
    rows = []
    print(f"{'case':34s} {'UCS MPa':>8s} {'T_dt':>6s} {'T_br':>6s} {'UCS/Tdt':>7s} {'UCS/Tbr':>7s} "
          f"{'T_pk':>6s} {'UCS/T_pk':>8s} {'E GPa':>6s} {'nu':>5s} {'bonds/sph':>9s} {'porosity':>8s}", flush=True)
    for text in (a.case or CASES):
        label, over = parse_case(text)
        spec = Specimen(n_particles=a.particles, seed=a.seed,
                        **{k: (int(v) if k == "clump_spheres" else v) for k, v in over.items() if k in SPECIMEN_KEYS})
        numerics = {k: v for k, v in over.items() if k in NUMERICS}
        material = {**BASE, **{k: v for k, v in over.items() if k not in NUMERICS and k not in SPECIMEN_KEYS}}
        res = {}
        for test in tests:
            s = disc_resolution(spec)[0] if test == "brazilian" else spec
            r = lab.run(lab.request(test, material=material, specimen=s, numerics=numerics))
            res[test] = dict(r.properties) if r.ok else {"failed": r.message}
        u, dt, br = res.get("ucs", {}), res.get("direct_tension", {}), res.get("brazilian", {})

        def mpa(d, k):
            return d.get(k) / 1e6 if isinstance(d.get(k), (int, float)) else float("nan")
        ucs, tdt, tbr = mpa(u, "peak_stress"), mpa(dt, "tensile_strength"), mpa(br, "tensile_strength")
        tc = mpa(br, "tensile_strength_peak")
        cn = bond_coordination_number(u.get("n_bonds"), u.get("n_particles"))
        row = {"case": label, "overrides": over, "ucs_MPa": ucs, "direct_tension_MPa": tdt,
               "brazilian_MPa": tbr, "brazilian_peak_MPa": tc, "brazilian_valid": br.get("brazilian_valid"), "youngs_modulus_GPa": mpa(u, "youngs_modulus") / 1e3,
               "poissons_ratio": u.get("poissons_ratio"), "bond_coordination_number": cn,
               "porosity": u.get("porosity"), "failed": {t: d["failed"] for t, d in res.items() if "failed" in d}}
        rows.append(row)
        print(f"{label:34s} {ucs:8.1f} {tdt:6.1f} {tbr:6.1f} {ucs / tdt:7.1f} {ucs / tbr:7.1f} "
              f"{tc:6.1f} {ucs / tc:8.1f} "
              f"{row['youngs_modulus_GPa']:6.1f} {row['poissons_ratio'] or float('nan'):5.2f} "
              f"{cn or float('nan'):9.2f} {row['porosity'] or float('nan'):8.3f}"
              + (f"  failed: {row['failed']}" if row["failed"] else ""), flush=True)
    if a.json:
        Path(a.json).write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
