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
def calibrate_cmd(measurements, rock, project_file, effects, budget, tolerance, particles, workers,
                  scheduler, cluster, store, out_dir, quiet):
    """Calibrate micro-parameters so that the virtual lab matches the measurements.

    The budget plan (pilot, design, validation rounds) is printed before the first run.
    Design over the dimensionless micro-parameters only (kn/ks, friction, bond strength
    ratio; bond strength and contact modulus follow in closed form by dimensional scaling)
    -> batch of YADE runs -> quadratic response surfaces with ANOVA -> desirability optimum
    -> validation over packing seeds (more seeds when the scatter asks for it) -> the next
    round reuses every run, until every quantity is within tolerance and resolved, a quantity
    is out of the model's reach, or the budget is spent (calibration.json is then marked
    incomplete and the command exits 1).  Re-running with the same inputs performs no new
    DEM run; an interrupted calibration resumes from the run store.
    """
    from yadecal.lab.cluster import client_for
    from yadecal.lab.laboratory import Laboratory
    from yadecal.lab.engines.yade import YadeEngine
    meas = load_inputs(measurements, rock)
    out = Path(out_dir)
    lab = Laboratory(store, YadeEngine())
    project, pilot_runs = plan_and_build(meas, lab, project_file, particles, budget, workers, effects, scheduler,
                                         cluster, tolerance, progress=not quiet, log=click.echo)
    lab.engine.timeout = project.timeout
    client = client_for(project.scheduler, project.cluster, project.workers)
    run_calibration(lab, project, meas, out, client=client, progress=not quiet, pilot_runs=pilot_runs)


def plan_and_build(meas, lab, project_file, particles, budget, workers, effects, scheduler, cluster, tolerance,
                   progress=True, log=click.echo, budget_name=None):
    """Say the budget plan, run the pilot (default project) inside the budget, build the
    project.  Returns (project, pilot runs spent)."""
    from dataclasses import replace

    from yadecal.calibration.budget import CalibrationStopped
    from yadecal.calibration.project import Project
    from yadecal.calibration.ranges import default_plan
    total = budget if budget is not None else Project.__dataclass_fields__["budget"].default
    pilot_runs = 0
    if not project_file:
        try:
            plan = default_plan(meas, total)
        except ValueError as exc:
            raise click.UsageError(str(exc)) from None
        pilot_runs = plan.runs_of("pilot")
        if total < 4 * pilot_runs:
            raise click.UsageError(f"{budget_name or f'--budget {total}'} does not cover the pilot run "
                                   f"({pilot_runs} DEM runs, one per test) and one validation round "
                                   f"({3 * pilot_runs}); give at least {pilot_runs + 3 * pilot_runs}")
        log(plan.describe())
    try:
        project = build_project(meas, lab, project_file, particles, budget if project_file else total - pilot_runs,
                                workers, effects,
                                scheduler, cluster, tolerance, progress=progress)
    except CalibrationStopped as exc:
        raise click.ClickException(exc.sentence) from None
    return project, pilot_runs


def run_calibration(lab, project, meas, out: Path, client=None, progress=True, pilot_runs=0, method="auto",
                    name="calibration.json", report=True, fail=True):
    """Calibrate and write ``name`` (+ the report).  Every foreseeable stop writes what was
    computed and, with ``fail``, ends the command with one sentence and a non-zero exit."""
    from yadecal.calibration.budget import CalibrationStopped
    from yadecal.calibration.calibrate import Calibrator, save_calibration
    out.mkdir(parents=True, exist_ok=True)
    try:
        cal = Calibrator(lab, project, meas, client=client, progress=progress, log=click.echo, method=method).run()
    except CalibrationStopped as exc:
        if exc.calibration is not None:
            exc.calibration.plan = {**exc.calibration.plan, "pilot_runs": pilot_runs}
            save_calibration(exc.calibration, out / name)
        if fail:
            raise click.ClickException(f"{exc.sentence}; what was computed is in {out / name}") from None
        return exc.calibration
    cal.plan = {**cal.plan, "pilot_runs": pilot_runs}
    save_calibration(cal, out / name)
    if report:
        from yadecal.calibration.report import write_report
        md, html_path = write_report(cal, out)
        click.echo(cal.summary())
        click.echo(f"wrote {out / name}, {html_path} and {md}")
    else:
        click.echo(cal.summary())
    if not cal.complete and fail:
        raise click.ClickException(f"the calibration stopped early ({cal.stop_reason}); the best validated point "
                                   f"so far is in {out / name}, marked incomplete")
    return cal
