"""``yadecal calibrate``: calibrate micro-parameters against lab measurements on YADE."""
from __future__ import annotations

from pathlib import Path

import click

from yadecal.cli.lab import store_option
from yadecal.calibration.measurements import MeasurementError
from yadecal.lab.parameters import ParameterError


def load_inputs(measurements, rock):
    from yadecal.calibration.measurements import load_measurements
    try:
        return load_measurements(measurements, rock=rock)
    except MeasurementError as exc:
        raise click.UsageError(str(exc)) from None


def build_project(meas, lab, project_file, particles, budget, workers, effects, scheduler, cluster, tolerance,
                  progress=True):
    from dataclasses import replace

    from yadecal.diagnosis.effects import apply_effects
    from yadecal.calibration.project import load_project
    from yadecal.calibration.ranges import default_project
    from yadecal.lab.specimen import Specimen
    try:
        if project_file:
            project = load_project(project_file)
        else:
            project = default_project(meas, lab, Specimen(n_particles=particles or 500), progress=progress)
        over = {k: v for k, v in {"budget": budget, "workers": workers, "scheduler": scheduler,
                                  "cluster": cluster, "tolerance": tolerance}.items() if v is not None}
        if particles and project_file:
            over["specimen"] = replace(project.specimen, n_particles=particles)
        project = replace(project, **over)
        names = tuple(e for e in (effects or "").split(",") if e) or project.effects
        return apply_effects(project, names)
    except (ParameterError, ValueError) as exc:
        raise click.UsageError(str(exc)) from None


@click.command("calibrate")
@click.option("--measurements", "measurements", required=True, type=click.Path(exists=True, dir_okay=False),
              help="Lab measurements CSV (long format: test, confining_pressure_MPa, property, value, unit[, std, ...]).")
@click.option("--rock", default=None, help="Select the rows of one rock (a 'rock' column) in a multi-rock file.")
@click.option("--project", "project_file", type=click.Path(exists=True, dir_okay=False), default=None,
              help="YAML project: model, free micro-parameters and ranges, fixed ones, specimen, design, "
                   "tolerance, budget (see yadecal/calibration/project.py). Default: derived from the measurements.")
@click.option("--with", "effects", default=None, metavar="EFFECT[,EFFECT]",
              help="Switch physical effects on (see `yadecal effects`), e.g. --with rolling_resistance.")
@click.option("--budget", type=int, default=None, help="At most this many new DEM runs.")
@click.option("--tolerance", type=float, default=None, help="Relative error allowed on every quantity (0.05 = 5 %).")
@click.option("--particles", type=int, default=None, help="Target sphere count of the specimens (default 500).")
@click.option("--workers", type=int, default=None, help="YADE processes side by side on this machine (default 2).")
@click.option("--scheduler", default=None, help="Address of a running dask.distributed scheduler to run batches on.")
@click.option("--cluster", type=click.Choice(["slurm", "pbs"]), default=None,
              help="Start dask-jobqueue workers on a SLURM or PBS cluster.")
@store_option
@click.option("--out", "out_dir", required=True, type=click.Path(file_okay=False),
              help="Output folder: calibration.json, report.html, report.md, figures/.")
@click.option("--quiet", is_flag=True, help="No progress bars.")
@click.option("--fit-curves", is_flag=True,
              help="Measured curves (curve column) become targets: pre-peak shape, strain at peak, post-peak drop.")
@click.option("--vtk", "vtk_dir", type=click.Path(file_okay=False), default=None,
              help="Write the validation runs (first seed) at start, peak and end for ParaView into this folder.")
def calibrate_cmd(measurements, rock, project_file, effects, budget, tolerance, particles, workers,
                  scheduler, cluster, store, out_dir, quiet, fit_curves, vtk_dir):
    """Calibrate micro-parameters so that the virtual lab matches the measurements.

    Design (Box-Behnken, centre replicates on different packing seeds) -> batch of YADE runs
    -> quadratic response surfaces with ANOVA -> desirability optimum -> validation runs of
    the real DEM at the optimum over 3 packing seeds -> refine around the optimum until every
    quantity is within tolerance or the budget is spent.  Re-running with the same inputs
    performs no new DEM run; an interrupted calibration resumes from the run store.
    """
    from yadecal.calibration.calibrate import Calibrator, save_calibration
    from yadecal.lab.cluster import client_for
    from yadecal.lab.laboratory import Laboratory
    from yadecal.lab.engines.yade import YadeEngine
    from yadecal.calibration.report import write_report
    meas = load_inputs(measurements, rock)
    if fit_curves:                       # a curve that cannot be a target: said before any DEM run
        from yadecal.calibration.curves import curve_targets
        try:
            curve_targets(meas)
        except MeasurementError as exc:
            raise click.UsageError(str(exc)) from None
    lab = Laboratory(store, YadeEngine())
    project = build_project(meas, lab, project_file, particles, budget, workers, effects, scheduler,
                            cluster, tolerance, progress=not quiet)
    lab.engine.timeout = project.timeout
    client = client_for(project.scheduler, project.cluster, project.workers)
    calibrator = Calibrator(lab, project, meas, client=client, progress=not quiet, log=click.echo,
                            curve_targets=fit_curves)
    cal = calibrator.run()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    save_calibration(cal, out / "calibration.json")
    extra = []
    if vtk_dir:                          # the validation runs (first seed) in 3-D, for ParaView
        from yadecal.calibration.calibrate import condition_label
        from yadecal.calibration.report import snapshots_section
        from yadecal.cli.lab import report_snapshots
        from yadecal.lab.snapshots import record_many
        reqs = calibrator.requests({k: cal.parameters[k] for k in project.free}, project.specimen.seed)
        snaps = record_many(lab, {condition_label(c): q for c, q in reqs.items()
                                  if calibrator.lab_for(c[0]) is lab}, vtk_dir)
        report_snapshots(snaps)
        extra.append(snapshots_section(snaps))
    md, html_path = write_report(cal, out, extra_sections=extra)
    click.echo(cal.summary())
    click.echo(f"wrote {out / 'calibration.json'}, {html_path} and {md}")
