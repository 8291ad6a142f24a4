"""The reference DEM (yadecal.refdem) against YADE on one specimen, UCS at several strain rates:
does a change of rate move both codes alike (inertia) or one of them alone (a chaotic change of
the failure path)?  This is why tests/test_refdem.py compares the codes at 0.4 /s.

    python workflows/refdem_vs_yade_rate.py [--particles 300] [--rates 0.4,0.8] [--store DIR]
"""
import argparse

from yadecal.lab.laboratory import Laboratory
from yadecal.lab.specimen import Specimen, prepare
from yadecal.refdem import model as refdem

CASES = {"ucs": {}, "ucs_kr3": {"stiffness_ratio": 3.0}}      # as tests/test_refdem.py


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--particles", type=int, default=300)
    ap.add_argument("--rates", default="0.4,0.8")
    ap.add_argument("--store", default=None)
    a = ap.parse_args()
    lab = Laboratory(a.store)
    spec = Specimen(n_particles=a.particles)
    path = prepare(spec, lab.store.root, lab.engine)
    for rate in map(float, a.rates.split(",")):
        for name, mat in CASES.items():
            q = lab.request("ucs", material=mat, specimen=spec, conditions={"strain_rate": rate})
            y = lab.run(q).properties
            r = refdem.run("ucs", path, q.material, q.conditions, q.numerics)["properties"]
            print(f"rate {rate:g} /s {name:8s} UCS YADE {y['peak_stress'] / 1e6:.3f} MPa, reference "
                  f"{r['peak_stress'] / 1e6:.3f} MPa ({100 * (r['peak_stress'] / y['peak_stress'] - 1):+.1f} %); "
                  f"E {100 * (r['youngs_modulus'] / y['youngs_modulus'] - 1):+.2f} %", flush=True)


if __name__ == "__main__":
    main()
