"""``yadecal calibrate``: calibrate micro-parameters against lab measurements on YADE."""
from __future__ import annotations

from pathlib import Path

import click

from yadecal.cli.lab import store_option
from yadecal.cli.options import out_dir_option, particles_option, setting_option
from yadecal.calibration.measurements import MeasurementError
from yadecal.lab.parameters import ParameterError


def load_inputs(measurements, rock):
    from yadecal.calibration.measurements import load_measurements
    try:
        return load_measurements(measurements, rock=rock)
    except MeasurementError as exc:
        raise click.UsageError(str(exc)) from None


def effect_names(text, option: str) -> tuple:
    """A comma-separated list of effects of the catalogue (``yadecal effects``)."""
    from yadecal.diagnosis import effects as catalogue
    names = tuple(e.strip() for e in (text or "").split(",") if e.strip())
    for name in names:
        try:
            catalogue.get(name)
        except ParameterError as exc:
            raise click.BadParameter(f"{exc} (see `yadecal effects`)", param_hint=option) from None
    return names


def build_project(meas, lab, project_file, particles, budget, workers, effects, scheduler, cluster, tolerance,
                  progress=True):
    from dataclasses import replace

    from yadecal.diagnosis import effects as catalogue
    from yadecal.calibration.project import default_specimen, load_project
    from yadecal.calibration.ranges import default_project
    names = effect_names(effects, "--with")
    over = {k: v for k, v in {"budget": budget, "workers": workers, "scheduler": scheduler,
                              "cluster": cluster, "tolerance": tolerance}.items() if v is not None}
    try:
        if project_file:      # everything the file and the options say is checked before any run
            project = load_project(project_file, meas)
            if particles is not None:
                over["specimen"] = replace(project.specimen, n_particles=particles)
            return catalogue.apply_effects(replace(project, **over), names or project.effects)
        project = default_project(meas, lab, default_specimen(particles), progress=progress,   # a pilot run
                                  **({"workers": workers} if workers is not None else {}))
        return catalogue.apply_effects(replace(project, **over), names)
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
@setting_option("budget", type=int, default=None, help="At most this many new DEM runs.")
@setting_option("tolerance", type=float, default=None, help="Relative error allowed on every quantity (0.05 = 5 %).")
@setting_option("unseen_packings", type=int, default=None,
                help="Packings no step runs on, where the answer is run once more (default 2; 0: none).")
@particles_option(default=None, help="Target sphere count of the specimens (default 500).")
@setting_option("workers", type=int, default=None, help="YADE processes side by side on this machine (default 2).")
@click.option("--scheduler", default=None, help="Address of a running dask.distributed scheduler to run batches on.")
@click.option("--cluster", type=click.Choice(["slurm", "pbs"]), default=None,
              help="Start dask-jobqueue workers on a SLURM or PBS cluster.")
@store_option
@out_dir_option(help="Output folder: calibration.json, report.html, report.md, figures/.")
@click.option("--quiet", is_flag=True, help="No progress bars.")
@click.option("--fit-curves", is_flag=True,
              help="Measured curves (curve column) become targets: pre-peak shape, strain at peak, post-peak drop.")
@click.option("--vtk", "vtk_dir", type=click.Path(file_okay=False), default=None,
              help="Write the validation runs (first seed) at start, peak and end for ParaView into this folder.")
def calibrate_cmd(measurements, rock, project_file, effects, budget, tolerance, unseen_packings, particles, workers,
                  scheduler, cluster, store, out_dir, quiet, fit_curves, vtk_dir):
    """Calibrate micro-parameters so that the virtual lab matches the measurements.

    The budget plan (pilot, design, validation rounds) is printed before the first run.
    Design over the dimensionless micro-parameters only (kn/ks, friction, bond strength
    ratio; bond strength and contact modulus follow in closed form by dimensional scaling)
    -> batch of YADE runs -> quadratic response surfaces with ANOVA -> desirability optimum
    -> validation over packing seeds (more seeds when the scatter asks for it) -> the next
    round reuses every run, until every quantity is within tolerance and resolved, a quantity
    is out of the model's reach, or the budget is spent (calibration.json is then marked
    incomplete and the command exits 1).  The answer is then run once more on packings no
    step ran on (--unseen-packings), and what it reads there is reported beside the
    validation.  Re-running with the same inputs performs no new DEM run; an interrupted
    calibration resumes from the run store.
    """
    from yadecal.lab.cluster import client_for
    from yadecal.lab.laboratory import Laboratory
    from yadecal.lab.engines.yade import YadeEngine
    meas = load_inputs(measurements, rock)
    out = Path(out_dir)
    if fit_curves:                       # a curve that cannot be a target: said before any DEM run
        from yadecal.calibration.curves import curve_targets
        try:
            curve_targets(meas)
        except MeasurementError as exc:
            raise click.UsageError(str(exc)) from None
    lab = Laboratory(store, YadeEngine())
    project, pilot_runs = plan_and_build(meas, lab, project_file, particles, budget, workers, effects, scheduler,
                                         cluster, tolerance, progress=not quiet, log=click.echo)
    if unseen_packings is not None:
        from dataclasses import replace
        project = replace(project, unseen_packings=unseen_packings)
    lab.engine.timeout = project.timeout
    client = client_for(project.scheduler, project.cluster, project.workers)
    run_calibration(lab, project, meas, out, client=client, progress=not quiet, pilot_runs=pilot_runs,
                    curve_targets=fit_curves, vtk_dir=vtk_dir)


def plan_and_build(meas, lab, project_file, particles, budget, workers, effects, scheduler, cluster, tolerance,
                   progress=True, log=click.echo, budget_name=None):
    """Say the budget plan, run the pilot (default project) inside the budget, build the
    project.  Returns (project, pilot runs spent)."""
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
        log(plan.describe() + " — before the pilot run; the calibration re-plans what is left "
            "once the pilot has fixed the ranges")
    try:
        project = build_project(meas, lab, project_file, particles, budget if project_file else total - pilot_runs,
                                workers, effects,
                                scheduler, cluster, tolerance, progress=progress)
    except CalibrationStopped as exc:
        raise click.ClickException(exc.sentence) from None
    return project, pilot_runs


def run_calibration(lab, project, meas, out: Path, client=None, progress=True, pilot_runs=0, method="auto",
                    name="calibration.json", report=True, fail=True, curve_targets=False, vtk_dir=None):
    """Calibrate and write ``name`` (+ the report).  Every foreseeable stop writes what was
    computed and, with ``fail``, ends the command with one sentence and a non-zero exit."""
    from yadecal.calibration.budget import CalibrationStopped
    from yadecal.calibration.calibrate import Calibrator
    from yadecal.calibration.result import save_calibration
    out.mkdir(parents=True, exist_ok=True)
    try:
        calibrator = Calibrator(lab, project, meas, client=client, progress=progress, log=click.echo, method=method,
                                curve_targets=curve_targets)
        cal = calibrator.run()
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
        extra = []
        if vtk_dir:                      # the validation runs (first seed) in 3-D, for ParaView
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
        click.echo(f"wrote {out / name}, {html_path} and {md}")
    else:
        click.echo(cal.summary())
    if cal.interrupted:                  # during the hold-out: the answer is written, then the stop
        sentence = (f"interrupted during the run on unseen packings; the calibration's answer is in {out / name}, "
                    "and the same command resumes the hold-out from the run store")
        if not fail:
            raise KeyboardInterrupt(sentence)
        click.echo(sentence, err=True)
        click.get_current_context().exit(130)
    if not cal.complete and fail:
        raise click.ClickException(f"the calibration stopped early ({cal.stop_reason}); the best validated point "
                                   f"so far is in {out / name}, marked incomplete")
    return cal
