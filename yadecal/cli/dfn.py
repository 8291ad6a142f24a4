"""``yadecal dfn``: joint-set statistics -> disc parameters (Eq. 4-7 of 001) -> a seeded DFN."""
from __future__ import annotations

import json

import click

from yadecal.cli.options import check_out_dir, check_out_file


@click.command("dfn")
@click.argument("csv_file", type=click.Path(exists=True, dir_okay=False))
@click.option("--box", "box", type=float, default=10.0, show_default=True,
              help="Side of the cubic generation box, m (the paper used 10 m).")
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of the Monte Carlo DFN.")
@click.option("--margin", type=float, default=0.0, show_default=True,
              help="Also generate discs centred up to this far outside the box, m.")
@click.option("--json", "json_out", type=click.Path(dir_okay=False), default=None, callback=check_out_file,
              help="Write {sets: [{set, mean_radius_m, linear_density_per_m, volume_density_per_m3, "
                   "discs_generated}], discs, table3} here.")
@click.option("--plots", "plots_dir", type=click.Path(file_okay=False), default=None, callback=check_out_dir,
              help="Write stereonet, rose diagram and trace map PNGs into this directory.")
def dfn_cmd(csv_file, box, seed, margin, json_out, plots_dir):
    """Derive disc parameters of each joint set in CSV_FILE and generate a DFN.

    Mean disc radius r = 2 l / pi with l the mean FULL trace length (2 x the half trace
    length of the CSV); linear density 1/spacing; volume density lambda_d / (2 pi r^2).
    """
    from yadecal.rockmass import dfn as dfnlib
    try:
        sets = dfnlib.read_sets(csv_file)
        net = dfnlib.generate(sets, box, seed=seed, margin=margin)
    except (dfnlib.DFNError, ValueError) as exc:
        raise click.ClickException(str(exc)) from None
    rows = []
    click.echo(f"{'set':4s} {'l_mean m':>9s} {'r_mean m':>9s} {'lam_d /m':>9s} {'lam_V /m3':>10s} "
               f"{'expected':>9s} {'discs':>6s}")
    for s in sets:
        p = s.disc_parameters()
        row = {"set": s.name, "mean_radius_m": p["mean_radius_m"],
               "linear_density_per_m": p["linear_density_per_m"],
               "volume_density_per_m3": p["volume_density_per_m3"],
               "discs_generated": net.count(s.name),
               "discs_expected": net.expected[s.name], "mean_trace_length_m": p["mean_trace_length_m"]}
        rows.append(row)
        click.echo(f"{s.name:4s} {row['mean_trace_length_m']:9.3f} {row['mean_radius_m']:9.3f} "
                   f"{row['linear_density_per_m']:9.3f} {row['volume_density_per_m3']:10.4f} "
                   f"{row['discs_expected']:9.1f} {row['discs_generated']:6d}")
    click.echo(f"box {box:g} m (margin {margin:g} m), seed {seed}: {len(net.discs)} discs, "
               f"disc area / box volume {net.p32():.2f} m2/m3")
    if plots_dir:
        from yadecal.rockmass.dfn_plots import save_all
        for path in save_all(sets, net, plots_dir):
            click.echo(f"wrote {path}")
    if json_out:
        with open(json_out, "w") as f:
            json.dump({"sets": rows, "box_m": box, "seed": seed, "margin_m": margin,
                       "table3": dfnlib.table3_reproduction(sets), "dfn": net.as_dict()}, f, indent=1)
