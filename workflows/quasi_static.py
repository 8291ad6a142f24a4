"""Is the loading quasi-static?  Run the same UCS (and direct tension) at a series of strain
rates, side by side, and print how the peak moves as the rate is halved.

    python workflows/quasi_static.py [--particles 500] [--rates 1.6,0.8,0.4,0.2,0.1] [--json OUT]

workflows/timestep_choice.py measures the same against the time step too, on several seeds.
"""
import argparse
import json

from yadecal.lab.laboratory import Laboratory
from yadecal.lab.specimen import Specimen


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--particles", type=int, default=500)
    ap.add_argument("--rates", default="1.6,0.8,0.4,0.2,0.1")
    ap.add_argument("--tests", default="ucs,direct_tension")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--store", default=None)
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    lab = Laboratory(a.store)
    rates = [float(r) for r in a.rates.split(",")]
    spec = Specimen(n_particles=a.particles)
    reqs = [lab.request(t, conditions={"strain_rate": r}, specimen=spec)
            for t in a.tests.split(",") for r in rates]
    res = lab.run_many(reqs, workers=a.workers)
    rows = []
    for req, r in zip(reqs, res):
        p = r.properties
        peak = p.get("peak_stress", p.get("tensile_strength"))
        rows.append({"test": req.test, "strain_rate": req.conditions["strain_rate"], "status": r.status,
                     "peak_MPa": None if peak is None else peak / 1e6,
                     "E_GPa": None if "youngs_modulus" not in p else p["youngs_modulus"] / 1e9,
                     "wall_time_s": r.wall_time_s, "message": r.message})
    print(f"{'test':16s} {'rate 1/s':>9s} {'peak MPa':>9s} {'change':>8s} {'E GPa':>7s} {'wall s':>7s}")
    for n, row in enumerate(rows):
        prev = rows[n - 1] if n and rows[n - 1]["test"] == row["test"] else None
        change = "" if not prev or not prev["peak_MPa"] or not row["peak_MPa"] else \
            f"{100 * (row['peak_MPa'] / prev['peak_MPa'] - 1):+.1f}%"
        e = f"{row['E_GPa']:.2f}" if row["E_GPa"] else "-"
        pk = f"{row['peak_MPa']:.2f}" if row["peak_MPa"] else row["status"]
        print(f"{row['test']:16s} {row['strain_rate']:9.3f} {pk:>9s} {change:>8s} {e:>7s} {row['wall_time_s']:7.1f}")
    if a.json:
        json.dump(rows, open(a.json, "w"), indent=1)


if __name__ == "__main__":
    main()
