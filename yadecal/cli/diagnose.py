"""``yadecal compare``, ``yadecal diagnose``, ``yadecal effects``: where a calibrated model
fails and which physical effect is missing."""
from __future__ import annotations

import json
import math
import signal
import threading
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path

import click

from yadecal.cli.calibrate import effect_names, load_inputs
from yadecal.cli.lab import store_option
from yadecal.diagnosis import CONFIRM_BY
from yadecal.cli.options import out_dir_option, particles_option, setting_option


BASE_SHARE = 0.4     # of the diagnose budget, for the base calibration when none is given
# The default budget keeps the default path's full effort (three candidates checked with two
# tries each on two packings, one confirmed, the hold-out: 550 runs at 7 quantities, 5 tests,
# 5 base parameters) after a base calibration that stops out of reach at 100 runs, as it did on
# the 500-sphere twins of sessions 16 and 18.  It rose from 540 in session 18, when the check
# (session 17) and the base's re-fit (session 18) came to difference on both their packings:
# 440 runs then left 2 checked with 1 try and no hold-out (tests/test_effects_verdicts.py).
DEFAULT_BUDGET = 660


@contextmanager
def _sigterm_interrupts():
    """SIGTERM stops the command like Ctrl-C (a KeyboardInterrupt), also between DEM batches
    (inside a batch the lab's own handler stops the engines first), so that what was computed
    is written before it exits."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        raise KeyboardInterrupt(signal.Signals(signum).name)
    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _stop_interrupted(ctx, out: Path, stopped: str):
    """One sentence on stderr and exit code 130 (the shell's for an interrupt)."""
    click.echo(f"{stopped}; what was computed is in {out / 'diagnosis.json'}, marked incomplete", err=True)
    ctx.exit(130)


def _lab(store):
    from yadecal.lab.laboratory import Laboratory
    return Laboratory(store)


def _load_calibration(path):
    from yadecal.calibration.result import load_calibration
    try:
        return load_calibration(path)
    except (OSError, ValueError, KeyError) as exc:
        raise click.UsageError(f"{path}: cannot read the calibration: {exc}") from None


@click.command("effects")
def effects_cmd():
    """List the physical effects a bonded-sphere model may be missing, with their parameters,
    ranges, physical explanation and signature (which quantities they raise or lower)."""
    from yadecal.diagnosis.effects import EFFECTS
    for e in EFFECTS.values():
        params = ", ".join(f"{k} [{lo:g}, {hi:g}]" for k, (lo, hi) in e.free.items())
        sig = ", ".join(f"{'raises' if v > 0 else 'lowers'} {k}" for k, v in e.signature.items())
        click.echo(f"{e.name}: {params}\n    {e.explanation}\n    cures: {'; '.join(e.symptoms())}\n"
                   f"    signature: {sig}" + (f"\n    source: {e.source}" if e.source else "") + "\n")


@click.command("compare")
@click.option("--measurements", required=True, type=click.Path(exists=True, dir_okay=False),
              help="Lab measurements CSV (may hold quantities the calibration did not use).")
@click.option("--rock", default=None, help="Rows of one rock in a multi-rock file.")
@click.option("--calibration", "calibration", required=True, type=click.Path(exists=True, dir_okay=False),
              help="calibration.json written by `yadecal calibrate`.")
@store_option
@out_dir_option(help="Output folder: comparison.json, comparison.md, residuals.png.")
@click.option("--quiet", is_flag=True)
def compare_cmd(measurements, rock, calibration, store, out_dir, quiet):
    """Every measurement against the calibrated model: relative and normalised residuals
    (by the measurement's std and the DEM's seed-to-seed scatter), grouped by test,
    property and condition; derived quantities (UCS/T, Mohr–Coulomb friction angle and
    cohesion, anisotropy over joint dip, E and nu against confinement); a residual plot and
    the findings in plain words.  Writes comparison.json, comparison.md and residuals.png."""
    from yadecal.calibration.calibrate import Calibrator
    from yadecal.diagnosis.compare import compare, plot_residuals
    meas = load_inputs(measurements, rock)
    cal = _load_calibration(calibration)
    lab = _lab(store)
    calibrator = Calibrator(lab, cal["project"], meas, progress=not quiet, log=lambda s: None)
    mean, std, _ = calibrator.seed_statistics(cal["factors"], "model runs")
    comp = compare(meas, mean, std, by_packing=calibrator.responses_by_packing(cal["factors"]))
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    comp.figures.append(plot_residuals({"calibrated model": comp}, out / "residuals.png"))
    (out / "comparison.json").write_text(json.dumps(comp.to_json(), indent=1, default=float))
    (out / "comparison.md").write_text("\n".join(["# Model vs measurements", ""] + comp.markdown()
                                                 + ["", "![residuals](residuals.png)"]))
    click.echo("\n".join(comp.markdown()))
    click.echo(f"wrote {out / 'comparison.json'}, {out / 'comparison.md'}, {out / 'residuals.png'}")


@click.command("diagnose")
@click.option("--measurements", required=True, type=click.Path(exists=True, dir_okay=False))
@click.option("--rock", default=None, help="Rows of one rock in a multi-rock file.")
@click.option("--calibration", "calibration", type=click.Path(exists=True, dir_okay=False), default=None,
              help="Base calibration.json; without it the base model is calibrated first.")
@click.option("--effects", default=None, metavar="A,B,...", help="Candidate effects (default: all; see `yadecal effects`).")
@setting_option("budget", type=int, default=DEFAULT_BUDGET, show_default=True,
                help="New DEM runs at most, the base calibration's share (at most 40 %) included.")
@click.option("--confirm", type=click.IntRange(min=0), default=2, show_default=True,
              help="Candidates to confirm with real DEM runs.")
@click.option("--confirm-by", type=click.Choice(CONFIRM_BY), default="refit",
              show_default=True, help="Re-fit every parameter by a Gauss-Newton step from the screen's optimum, "
                                      "only run the validation seeds there, recalibrate with the effect, or re-fit "
                                      "by the scaled method (bond-strength and modulus scales in closed form).")
@click.option("--rank-packings", type=click.IntRange(min=1), default=None,
              help="Packings each check runs on before the ranking (default 2; at most the validation packings).")
@click.option("--unseen-packings", type=click.IntRange(min=0), default=None,
              help="Packings no other step runs on, where the explaining candidate and the reference are run "
                   "again before an effect is named (default: the project's, 2; 0: no hold-out).")
@particles_option(default=None, help="Sphere count when the base model is calibrated here.")
@setting_option("workers", type=int, default=None, help="YADE processes side by side on this machine (default 2).")
@store_option
@out_dir_option(help="Output folder: diagnosis.json, report.md, report.html.")
@click.option("--quiet", is_flag=True)
@click.pass_context
def diagnose_cmd(ctx, measurements, rock, calibration, effects, budget, confirm, confirm_by, rank_packings,
                 unseen_packings, particles, workers, store, out_dir, quiet):
    """Which physical effect is missing?  Without --calibration the base model is calibrated
    first, on at most 40 % of the budget (it stops early when quantities are out of its
    reach).  Then the base is re-fitted, every candidate effect is screened at three levels on
    one packing, the best are checked by real runs on the first validation packings
    (--rank-packings) and ranked by that checked error, and the
    best is confirmed (--confirm-by) on the validation packings, with the effect switched off
    as a control; an effect is named only if it also explains the misfit on packings no step
    ran on (--unseen-packings).  One measure throughout: the rms relative error, penalised for the extra
    parameters.  Verdict: base_fits, effect_missing (with the proof), unexplained (with the
    best partial candidates), or undecided when stopped before a confirmation.  Writes
    diagnosis.json and report.md/html: the verdict and the quantities still failing, the
    budget per phase, the ranking, the error per quantity and model version, residual plots.

    The plan of every phase is said before its first run.  A diagnosis stopped by its budget
    is written, marked incomplete, and the command exits 1; one stopped by Ctrl-C or SIGTERM
    is written the same way, with the phases left undone, and exits 130.  Every finished DEM
    run is in the run store: the same command resumes without repeating one."""
    with _sigterm_interrupts():
        _diagnose(ctx, measurements, rock, calibration, effects, budget, confirm, confirm_by, rank_packings,
                  unseen_packings, particles, workers, store, out_dir, quiet)


def _diagnose(ctx, measurements, rock, calibration, effects, budget, confirm, confirm_by, rank_packings,
              unseen_packings, particles, workers, store, out_dir, quiet):
    from yadecal.calibration.budget import BudgetExhausted
    from yadecal.cli.calibrate import plan_and_build, run_calibration
    from yadecal.diagnosis.diagnose import Diagnoser, Diagnosis
    from yadecal.diagnosis.report import write_diagnosis
    meas = load_inputs(measurements, rock)
    names = list(effect_names(effects, "--effects")) or None
    lab = _lab(store)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    spent, base_info, base_seeds = 0, None, 0
    if calibration:
        cal = _load_calibration(calibration)
        project, factors = cal["project"], cal["factors"]
        # the hold-out's packings come after every packing that calibration used (an older
        # calibration.json does not say; then only the validation packings are excluded)
        used = cal.get("packings_used") or [0]
        if not isinstance(used, list) or not all(isinstance(s, int) for s in used):
            raise click.UsageError(f"{calibration}: packings_used must be a list of packing numbers, "
                                   f"not {used!r}")
        base_seeds = max(used)
        if workers is not None:
            project = replace(project, workers=workers)
    else:
        # the base calibration is a phase of this budget: at most BASE_SHARE of it, and it
        # stops as soon as it finds quantities out of the base model's reach
        base_budget = max(1, int(BASE_SHARE * budget))
        click.echo(f"diagnosis budget {budget} DEM runs: base calibration (pilot included) at most {base_budget}, "
                   f"the screen and confirmations the rest")
        tests = len(meas.conditions())
        if base_budget < 4 * tests:
            raise click.UsageError(f"--budget {budget} leaves the base calibration {base_budget} DEM runs, less than "
                                   f"a pilot and one validation round ({4 * tests}); give --budget at least "
                                   f"{math.ceil(4 * tests / BASE_SHARE)}, or a base --calibration")
        share = f"the base calibration's share of --budget {budget} ({base_budget} runs)"
        try:
            project, pilot_runs = plan_and_build(meas, lab, None, particles, base_budget, workers, None, None, None,
                                                 None, progress=not quiet, log=click.echo, budget_name=share)
            base = run_calibration(lab, project, meas, out, progress=not quiet, pilot_runs=pilot_runs,
                                   name="base_calibration.json", report=False, fail=False)
        except KeyboardInterrupt as exc:            # Ctrl-C or SIGTERM before the diagnosis began
            stopped = ("interrupted during the base calibration" + (f" ({exc})" if str(exc) else "")
                       + "; every finished run is in the run store, and the same command resumes from it")
            diag = Diagnosis("undecided", None, None, "base as given", None, [], 0, budget - base_budget,
                             complete=False, stopped=stopped, interrupted=True,
                             explanation=[f"no verdict: {stopped}"],
                             left_undone=["base calibration (pilot included)", "the diagnosis (every phase)"])
            write_diagnosis(diag, meas, out, base_calibration={"budget": base_budget, "dem_runs": None,
                                                               "verdict": None, "interrupted": True})
            _stop_interrupted(ctx, out, stopped)
        if base is None:
            raise click.ClickException(f"the base calibration produced nothing to diagnose; see "
                                       f"{out / 'base_calibration.json'}")
        # the runs behind the base (new or served by the store): a rerun plans as the first run did
        spent = pilot_runs + max(base.dem_runs, base.runs_used)
        if base.verdict:
            click.echo(f"base calibration: {base.verdict}")
        elif not base.validated:
            click.echo("base calibration: no validated point; the diagnosis starts from the best design point")
        factors = {k: base.parameters[k] for k in project.free}
        # the diagnosis's hold-out packings come after every packing the base calibration used
        base_seeds = max(base.packings_used, default=0)
        base_info = {"budget": base_budget, "dem_runs": spent, "verdict": base.verdict,
                     "validated": bool(base.validated)}
    left = budget - spent
    if left <= 0:
        raise click.ClickException(f"the base calibration used the whole budget ({spent} DEM runs of {budget}); "
                                   f"nothing left to screen effects — raise --budget")
    click.echo(f"diagnosis: {left} DEM runs left for the screen and confirmations")
    try:
        ranking = {} if rank_packings is None else {"rank_packings": rank_packings}
        if unseen_packings is not None:
            ranking["unseen_packings"] = unseen_packings
        if base_seeds:
            ranking["unseen_after"] = base_seeds
        diag = Diagnoser(lab, meas, project, factors, effects=names, budget=left, confirm=confirm,
                         confirm_by=confirm_by, progress=not quiet, log=click.echo, **ranking).run()
    except BudgetExhausted as exc:
        raise click.ClickException(f"the diagnosis ran out of budget: {exc}; the base calibration is in "
                                   f"{out / 'base_calibration.json'}") from None
    write_diagnosis(diag, meas, out, base_calibration=base_info, total_budget=budget)
    click.echo("\n".join(diag.explanation))
    click.echo(f"verdict: {diag.verdict}{'' if diag.complete else ' (incomplete)'}; "
               f"missing effect: {diag.missing_effect}; wrote {out / 'diagnosis.json'} and {out / 'report.html'}")
    if diag.interrupted:
        _stop_interrupted(ctx, out, diag.stopped)
    if not diag.complete:
        raise click.ClickException(f"the diagnosis stopped early ({diag.stopped}); not done: "
                                   f"{', '.join(diag.left_undone) or '-'}; what was computed is in "
                                   f"{out / 'diagnosis.json'}, marked incomplete")
