"""Specimens with openings (paper 000, Sec. 5): intact prism and three equal-area openings
(circle, square, D-shape) in uniaxial compression with one parameter set; strength, modulus,
peak strain, crack counts by mode, crack maps, crack groups and their order of appearance.

    PYTHONPATH=. python workflows/openings.py [--particles N] [--thickness T] [--seed S]
        [--json OUT] [--out DIR] [--calibration calibration.json] [--model cohfrict|jcfpm]
        [--store DIR] [--workers K] [--tension]
    PYTHONPATH=. python workflows/openings.py --combine DIR [DIR ...]   # seeds side by side

Geometry: the paper's plate, 100 mm wide (x) x 150 mm high (y, the load axis); thickness
(z, the opening's axis) ``--thickness`` (default the paper's 25 mm; the default 4000 spheres
have a mean radius of about 2.3 mm, so that the circle's radius is about 4.4 mean radii).  A
thinner plate resolves the hole with fewer spheres but buckles out of its plane: the lateral
walls of the UCS test stand off, and a 10 mm plate of 2500 spheres buckled at 8 MPa, before
any bond broke.  The table flags a run whose Poisson's ratio is outside [0, 0.5] (the lateral
strain of a buckling plate grows out of proportion); openings of the
paper's area 314.16 mm^2 (circle r = 10 mm, square 17.72 mm, D-shape 22.10 x 16.58 mm),
centred.  All four specimens are cut from one packing (``yadecal.lab.specimen``).

Parameters: ``--calibration`` (a JSON whose ``parameters`` maps micro-parameter name -> SI
value; the model from its ``model`` or ``project.model``, else cohfrict) or, by default, the
paper's Table 6 values mapped by name onto YADE's JCFpm model (whose bond limits act on
pi min(R)^2 like PFC's parallel bonds, and which classes every break itself) (E_c 19.46 GPa, kn/ks 2.17, bond strengths 83 MPa, sd 0.5 MPa, mu 0.1,
density 2925): NOT a calibration of the YADE model, so absolute values differ from Table 7;
the comparison is of ratios (strength reduction) and of the crack pattern.

Outputs in ``--out`` (default out/openings): table.txt, openings.json (or ``--json``),
details.json (groups, order, findings), crack_map_<specimen>.png, crack_counts.png.

``--combine DIR ...`` reads the openings.json / details.json of runs with different seeds
(one ``--out`` each) and prints the table per seed, the mean reduction per shape and the
seed-to-seed range of the intact strength, without running anything (no run keys involved, so
it also works after the scene has changed).
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from yadecal.rockmass.crack_plots import counts_plot, crack_map  # noqa: E402
from yadecal.rockmass.cracks import (Frame, appearance_order, classify, follows_sequence,  # noqa: E402
                            group_table, load_cracks)
from yadecal.lab.laboratory import Laboratory  # noqa: E402
from yadecal.lab.specimen import Specimen, equal_area_openings, load, prepare  # noqa: E402
from yadecal.rockmass.openings import NAMES, PAPER, combine  # noqa: E402

PAPER_AREA = math.pi * 0.010 ** 2           # circle r = 10 mm
DEFAULT_PARAMETERS = {                      # Table 6, mapped by name (see the docstring)
    "contact_modulus": 19.46e9, "stiffness_ratio": 2.17, "bond_tensile_strength": 83e6,
    "bond_shear_strength": 83e6, "strength_cv": 0.5 / 83, "friction_angle": math.degrees(math.atan(0.1)),
    "density": 2925.0}
SEQUENCE = ("roof_floor", "sidewalls", "corners", "diagonal_band")


def parameters(args) -> tuple[str, dict, str]:
    if args.calibration:
        cal = json.loads(Path(args.calibration).read_text())
        model = args.model or cal.get("model") or cal.get("project", {}).get("model") or "cohfrict"
        return model, dict(cal["parameters"]), f"calibration {args.calibration}"
    model = args.model or "jcfpm"
    p = dict(DEFAULT_PARAMETERS)
    if model == "jcfpm":
        p["residual_friction_angle"] = p["friction_angle"]
    return model, p, "paper 000 Table 6 mapped by name (not calibrated for YADE)"


def specimens(args) -> dict:
    base = Specimen(width=0.1, height=0.15, thickness=args.thickness, n_particles=args.particles,
                    size_ratio=1.6, seed=args.seed)
    sizes = equal_area_openings(PAPER_AREA * (base.width / 0.1) ** 2)
    return {"intact": base, **{k: base.with_opening(k, *v) for k, v in sizes.items()}}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--particles", type=int, default=4000, help="spheres in the intact plate")
    ap.add_argument("--thickness", type=float, default=0.025, help="plate thickness (m)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--json", help="write the table as JSON here (default OUT/openings.json)")
    ap.add_argument("--out", default="out/openings")
    ap.add_argument("--calibration", help="JSON with 'parameters': name -> SI value")
    ap.add_argument("--model", choices=("cohfrict", "jcfpm"))
    ap.add_argument("--store", default=None, help="run store (default: yadecal's)")
    ap.add_argument("--workers", type=int, default=1, help="YADE processes at a time")
    ap.add_argument("--tension", action="store_true",
                    help="also pull the intact plate apart (direct_tension): its tensile strength "
                         "tells whether the roof should crack before the sidewalls (UCS / T > 3)")
    ap.add_argument("--combine", nargs="+", metavar="DIR",
                    help="only summarise earlier --out directories (one per seed)")
    args = ap.parse_args(argv)
    if args.combine:
        text = combine([Path(d) for d in args.combine])
        print(text)
        if args.out != ap.get_default("out"):          # an explicit --out: keep a copy
            Path(args.out).mkdir(parents=True, exist_ok=True)
            (Path(args.out) / "combined.txt").write_text(text + "\n")
        return 0
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    model, material, source = parameters(args)
    specs = specimens(args)
    lab = Laboratory(args.store)
    reqs = [lab.request("ucs", model=model, material=material, specimen=specs[n]) for n in NAMES]
    if args.tension:
        reqs.append(lab.request("direct_tension", model=model, material=material,
                                specimen=specs["intact"]))
    done = lab.run_many(reqs, workers=args.workers, desc="openings")
    results = dict(zip(NAMES, done))
    tension = done[len(NAMES)] if args.tension else None
    if tension is not None and not tension.ok:
        print(f"direct tension: FAILED {tension.message}")
        tension = None
    bad = [n for n, r in results.items() if not r.ok]
    if bad:
        for n in bad:
            print(f"{n}: FAILED {results[n].message}")
        return 1

    ref_r = math.sqrt(specs["circle"].opening_area() / math.pi)
    rows, details, map_runs = [], {"parameters": material, "model": model, "source": source,
                                   "seed": args.seed, "particles": args.particles,
                                   "thickness": args.thickness, "specimens": {}}, {}
    for n in NAMES:
        r = results[n]
        p = r.properties
        run_dir = Path(r.curve).parent
        data = load(prepare(specs[n], lab.store.root, lab.engine))
        frame = Frame.from_specimen_data(data, reference_half_size=ref_r)
        cr = load_cracks(run_dir / "cracks.csv")
        curve = pd.read_csv(r.curve)
        groups = classify(cr, frame)
        table = group_table(cr, groups)
        order = appearance_order(table)
        e_pk = float(p["strain_at_peak"])
        strains = [0.7 * e_pk, e_pk, float(curve["axial_strain"].max())]
        crack_map(cr, frame, strains, out / f"crack_map_{n}.png", spheres=data["spheres"],
                  title=f"{n}: cracks up to 70 % of the peak strain, the peak, the end")
        map_runs[n] = (cr, curve)
        row = {"specimen": n, "peak_stress_MPa": p["peak_stress"] / 1e6,
               "youngs_modulus_GPa": p["youngs_modulus"] / 1e9, "strain_at_peak": e_pk,
               "cracks_tensile": int(p["broken_bonds_tensile"]), "cracks_shear": int(p["broken_bonds_shear"])}
        rows.append(row)
        pre = cr[cr["axial_strain"] <= e_pk]
        first = cr.iloc[0] if len(cr) else None
        details["specimens"][n] = {
            "run_id": r.key, "run_dir": str(run_dir), "n_particles": p.get("n_particles"),
            "n_bonds": p.get("n_bonds"), "porosity": data["porosity"],
            "mean_radius_mm": 1e3 * data["mean_radius"], "opening": data.get("opening"),
            "cracks_before_peak": {"tensile": int((pre["mode"] == "tensile").sum()),
                                   "shear": int((pre["mode"] == "shear").sum())},
            "first_3_cracks_strain": float(cr["axial_strain"].iloc[2]) if len(cr) >= 3 else None,
            "first_crack": None if first is None else {
                "strain": float(first["axial_strain"]), "mode": first["mode"], "group": groups[0]},
            "groups": table.to_dict(orient="records"), "order": order,
            "poissons_ratio": p.get("poissons_ratio"),
            "suspect_buckling": not 0.0 <= float(p.get("poissons_ratio", 0.0)) <= 0.5,
            "dem_time_s": r.dem_time_s, "steps": p.get("steps")}
    counts_plot(map_runs, out / "crack_counts.png")

    intact = rows[0]
    lines = [f"model {model}; parameters: {source}",
             f"plate 100 x 150 x {1e3 * args.thickness:g} mm, {args.particles} spheres (intact), "
             f"opening area {1e6 * specs['circle'].opening_area():.1f} mm^2",
             f"{'specimen':9s} {'peak MPa':>9s} {'reduction':>9s} {'paper':>14s} {'E GPa':>7s} "
             f"{'paper':>6s} {'eps_p ‰':>8s} {'paper':>6s} {'tens':>5s} {'shear':>5s}  crack order"]
    for row in rows:
        n = row["specimen"]
        red = 100 * (1 - row["peak_stress_MPa"] / intact["peak_stress_MPa"])
        pred = 100 * (1 - PAPER[n][0] / PAPER["intact"][0])
        row_red = "" if n == "intact" else f"{red:8.1f}%"
        pap = f"{PAPER[n][0]:.2f}" + ("" if n == "intact" else f" ({pred:.1f}%)")
        details["specimens"][n]["strength_reduction_pct"] = None if n == "intact" else red
        lines.append(f"{n:9s} {row['peak_stress_MPa']:9.2f} {row_red:>9s} {pap:>14s} "
                     f"{row['youngs_modulus_GPa']:7.2f} {PAPER[n][1]:6.2f} {1e3 * row['strain_at_peak']:8.2f} "
                     f"{PAPER[n][2]:6.2f} {row['cracks_tensile']:5d} {row['cracks_shear']:5d}  "
                     f"{' > '.join(details['specimens'][n]['order'])}"
                     + (f"   [nu = {details['specimens'][n]['poissons_ratio']:.2f}: buckled out of "
                        "plane? not a compression result]" if details["specimens"][n]["suspect_buckling"] else ""))

    if tension is not None:
        t = tension.properties["tensile_strength"] / 1e6
        ratio = intact["peak_stress_MPa"] / t
        details["direct_tension"] = {"run_id": tension.key, "tensile_strength_MPa": t,
                                     "strain_at_peak": tension.properties["strain_at_peak"],
                                     "ucs_over_tensile": ratio}
        lines.append(f"direct tension of the intact plate: {t:.2f} MPa; UCS / T = {ratio:.2f} "
                     "(an elastic plate cracks at the roof before the sidewalls only if > 3)")

    # the paper's qualitative findings, checked on these numbers
    red = {n: 100 * (1 - r["peak_stress_MPa"] / intact["peak_stress_MPa"]) for n, r in zip(NAMES, rows)}
    e = {r["specimen"]: r["youngs_modulus_GPa"] for r in rows}
    ep = {r["specimen"]: r["strain_at_peak"] for r in rows}
    holes = NAMES[1:]
    first3 = {n: details["specimens"][n]["first_3_cracks_strain"] for n in NAMES}
    findings = {
        "every opening lowers the strength": all(red[n] > 0 for n in holes),
        "strength reduction within the paper's 21-32 %": all(21 <= red[n] <= 32 for n in holes),
        "strength order D-shape > circle > square": red["d_shape"] < red["circle"] < red["square"],
        "E slightly lower with an opening (0-15 %)": all(0 < 1 - e[n] / e["intact"] < 0.15 for n in holes),
        "opening shape has little influence on E (spread < 5 %)":
            (max(e[n] for n in holes) - min(e[n] for n in holes)) / e["intact"] < 0.05,
        "peak strain lower with an opening": all(ep[n] < ep["intact"] for n in holes),
        "cracking starts earlier with an opening":
            all(first3[n] is not None and first3["intact"] is not None and first3[n] < first3["intact"]
                for n in holes),
    }
    for n in holes:
        order = details["specimens"][n]["order"]
        findings[f"{n}: roof/floor cracks first"] = bool(order) and order[0] == "roof_floor"
        findings[f"{n}: crack sequence roof/floor > sidewalls > corners > diagonal"] = \
            follows_sequence(order, SEQUENCE)
    details["findings"] = findings
    lines.append("")
    lines.append("paper's findings (Table 7 and Sec. 5.2) on these runs:")
    for k, v in findings.items():
        lines.append(f"  [{'reproduced' if v else 'NOT reproduced'}] {k}")
    text = "\n".join(lines)
    print(text)
    (out / "table.txt").write_text(text + "\n")
    Path(args.json or out / "openings.json").write_text(json.dumps(rows, indent=1))
    (out / "details.json").write_text(json.dumps(details, indent=1, default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main())
