"""Command-line front of the virtual laboratory: ``yadecal run``, ``yadecal params``, ``yadecal store``."""
from __future__ import annotations

import json
import sys

import click

from yadecal.cli.options import check_out_file, particles_option, setting_option
from yadecal.lab.parameters import (CONDITIONS, MATERIAL, MODELS, NUMERICS, TESTS, ParameterError, describe,
                                    without_effect)

def open_store(ctx, param, value):
    """Refuse a store that cannot be opened (read-only, no parent folder, corrupt) with one
    sentence, before anything runs; the value stays the folder's path."""
    from yadecal.lab.store import RunStore, StoreError
    try:
        RunStore(value)
    except StoreError as exc:
        raise click.BadParameter(str(exc), ctx=ctx, param=param) from None
    return value


store_option = click.option(
    "--store", "store", default=None, envvar="YADECAL_STORE", type=click.Path(file_okay=False),
    callback=open_store,
    help="Run store directory (default: the user's cache directory; env YADECAL_STORE).")


def parse_assignments(items) -> tuple[dict, dict, dict]:
    """``name=value`` pairs -> (material, conditions, numerics), by the name's catalogue."""
    material, conditions, numerics = {}, {}, {}
    for item in items:
        if "=" not in item:
            raise click.BadParameter(f"{item!r} is not name=value", param_hint="--set")
        name, value = (s.strip() for s in item.split("=", 1))
        try:
            v = float(value)
        except ValueError:
            raise click.BadParameter(f"{name}: {value!r} is not a number", param_hint="--set") from None
        if name in MATERIAL:
            material[name] = v
        elif name in CONDITIONS:
            conditions[name] = v
        elif name in NUMERICS:
            numerics[name] = v
        else:
            raise click.BadParameter(
                f"unknown parameter {name!r} (see `yadecal params` for the names)", param_hint="--set")
    return material, conditions, numerics


@click.command("run")
@click.argument("test", type=click.Choice(TESTS))
@click.option("--model", type=click.Choice(MODELS), default="cohfrict", show_default=True,
              help="Contact model: cohfrict (CohFrictMat bonds, optional moments) or jcfpm (JCFpm, joints).")
@click.option("--set", "assignments", multiple=True, metavar="NAME=VALUE",
              help="A micro-parameter, test condition or numerical setting in SI units, "
                   "e.g. --set bond_tensile_strength=30e6 --set confining_pressure=5e6. Repeatable.")
@particles_option(default=1000, show_default=True, help="Target sphere count of the specimen.")
@click.option("--shape", type=click.Choice(["prism", "cylinder"]), default="prism", show_default=True,
              help="Specimen shape (the Brazilian test always uses a disc of the same particle size).")
@click.option("--width", type=float, default=0.05, show_default=True, help="Prism side or cylinder diameter, m.")
@click.option("--height", type=float, default=0.10, show_default=True, help="Specimen length along the load, m.")
@click.option("--size-ratio", type=float, default=1.66, show_default=True, help="Rmax/Rmin of the uniform size distribution.")
@click.option("--seed", type=int, default=1, show_default=True, help="Packing seed (also seeds unbonded-contact choice).")
@click.option("--engine", type=click.Choice(["yade", "liggghts"]), default="yade", show_default=True,
              help="DEM engine: yade (bonded rock models) or liggghts (granular, non-bonded: "
                   "triaxial_compression, uniaxial_strain = oedometer; see docs/liggghts.md).")
@setting_option("timeout", type=float, default=3600, show_default=True, help="Kill the engine after this many seconds.")
@store_option
@click.option("--json", "json_out", type=click.Path(dir_okay=False), default=None, callback=check_out_file,
              help="Write {properties, curve, run_id, wall_time_s, dem_time_s, cached} here.")
@click.option("--vtk", "vtk_dir", type=click.Path(file_okay=False), default=None,
              help="Write the specimen at start, peak and end for ParaView into this folder "
                   "(spheres, bonds, cracks by mode; one extra YADE run, see yadecal/lab/snapshots.py).")
def run_cmd(test, model, assignments, particles, shape, width, height, size_ratio, seed, engine,
            timeout, store, json_out, vtk_dir):
    """Run one virtual lab TEST and print its properties.

    Tests: ucs (uniaxial compression between platens), triaxial_compression (servo-held
    confining_pressure), triaxial_extension (sigma1 = sigma2 > sigma3 = confining_pressure),
    direct_tension (glued end layers pulled apart), brazilian (disc between platens),
    uniaxial_strain (lateral walls fixed: E, nu from lambda and G), direct_shear (jcfpm joint
    at a normal stress given by confining_pressure).  Properties are in SI units:
    peak_stress (axial sigma1 at peak, Pa), youngs_modulus (Pa), poissons_ratio,
    strain_at_peak, tensile_strength (Pa), porosity, broken_bonds_tensile/_shear.
    A repeated run is served from the run store.
    """
    if engine == "liggghts" and vtk_dir:
        raise click.UsageError("--vtk writes YADE snapshots: it needs --engine yade")
    if engine == "liggghts":     # the granular laboratory (yadecal.lab.granular, docs/liggghts.md)
        from yadecal.lab.engines.liggghts import LiggghtsEngine
        from yadecal.lab.granular import CHOICES_LG, CONDITIONS_LG, MATERIAL_LG, NUMERICS_LG, GranularLab, GranularSpecimen
        material, conditions, numerics = {}, {}, {}
        for item in assignments:
            if "=" not in item:
                raise click.BadParameter(f"{item!r} is not name=value", param_hint="--set")
            name, value = (s.strip() for s in item.split("=", 1))
            if name in CHOICES_LG:
                material[name] = value
                continue
            try:
                v = float(value)
            except ValueError:
                raise click.BadParameter(f"{name}: {value!r} is not a number", param_hint="--set") from None
            if name in MATERIAL_LG or name in MATERIAL:
                material[name] = v
            elif name in CONDITIONS_LG or name in CONDITIONS:
                conditions[name] = v
            elif name in NUMERICS_LG:
                numerics[name] = v
            else:
                raise click.BadParameter(f"unknown parameter {name!r} for --engine liggghts "
                                         "(see docs/liggghts.md for the names)", param_hint="--set")
        try:
            spec = GranularSpecimen(width=width, height=height, n_particles=particles,
                                    size_ratio=size_ratio, seed=seed)
            lab = GranularLab(store, LiggghtsEngine(timeout=timeout))
            req = lab.request(test, material=material, conditions=conditions, specimen=spec, numerics=numerics)
        except ParameterError as exc:
            raise click.UsageError(str(exc)) from None
        refuse_without_effect("liggghts", material, req.material)
        report_run(lab.run(req), f"{test} (liggghts granular, {spec.n_particles} grains, seed {seed})", json_out)
    from yadecal.lab.laboratory import Laboratory
    from yadecal.lab.engines.yade import YadeEngine
    from yadecal.lab.specimen import Specimen
    material, conditions, numerics = parse_assignments(assignments)
    try:
        spec = Specimen(shape=shape, width=width, height=height, n_particles=particles,
                        size_ratio=size_ratio, seed=seed)
        lab = Laboratory(store, YadeEngine(timeout=timeout))
        req = lab.request(test, model=model, material=material, conditions=conditions,
                          specimen=spec, numerics=numerics)
    except ParameterError as exc:
        raise click.UsageError(str(exc)) from None
    refuse_without_effect("yade", material, req.material)
    res = lab.run(req)
    if vtk_dir:
        report_snapshots({test: _snapshots(lab, req, vtk_dir)})
    report_run(res, f"{test} ({model}, {req.specimen.shape}, {req.specimen.n_particles} spheres, "
                    f"seed {seed})", json_out)


def _snapshots(lab, req, vtk_dir):
    from yadecal.lab.snapshots import record_snapshots
    return record_snapshots(lab, req, vtk_dir)


def report_snapshots(snaps: dict) -> None:
    """One line per run whose VTK snapshots were written (or why not)."""
    for label, s in snaps.items():
        if not s.stages:
            click.echo(f"VTK {label}: {s.message}", err=True)
            continue
        stages = ", ".join(f"{k} (iteration {v['iteration']}, {v.get('cracks', 0)} cracks)" for k, v in s.stages.items())
        click.echo(f"VTK {label}: {s.directory} — {stages}; open specimen-spheres-*.vtk, specimen-intrs-*.vtk, "
                   f"cracks-*.vtu in ParaView" + ("" if s.reproduced else f" ({s.message})"))


def refuse_without_effect(engine: str, given, material) -> None:
    """A ``--set`` value that would change nothing in this run is refused with the reason."""
    for name, reason in without_effect(engine, given, material).items():
        raise click.BadParameter(f"{name}={given[name]:g}: {reason}", param_hint="--set")


def report_run(res, header: str, json_out) -> None:
    """Print a run's properties (field units), write --json, exit 1 on a failed run."""
    click.echo(f"{header}: {res.status}{' (from the store)' if res.cached else ''}, run {res.key}, "
               f"{res.wall_time_s:.1f} s")
    if not res.ok:
        click.echo(f"failure: {res.message}", err=True)
    for k, v in res.properties.items():
        click.echo(f"  {k:24s} {format_quantity(k, v)}")
    if res.curve:
        click.echo(f"  curve: {res.curve}")
    if json_out:
        with open(json_out, "w") as f:
            json.dump(res.to_json(), f, indent=1)
    sys.exit(0 if res.ok else 1)


def format_quantity(name: str, v) -> str:
    if v is None:
        return "-"
    if name in ("peak_stress", "deviatoric_peak", "tensile_strength", "confining_pressure",
                "youngs_modulus_tension", "peak_shear_stress", "residual_shear_stress", "normal_stress"):
        return f"{v / 1e6:.3f} MPa"
    if name.startswith("youngs_modulus") or name in ("constrained_modulus", "shear_modulus", "lame_lambda"):
        return f"{v / 1e9:.3f} GPa"
    return f"{v:.6g}" if isinstance(v, float) else str(v)


@click.command("params")
@click.option("--model", type=click.Choice(MODELS), default=None, help="Only this model's parameters.")
def params_cmd(model):
    """List every micro-parameter, test condition and numerical setting: name, SI unit,
    default, valid range and meaning."""
    click.echo(describe(model))


def _selected_failures(s, runs, reason, kind, all_):
    """The failed runs named by --run (key or prefix), --reason, --kind or --all."""
    from yadecal.lab.store import KINDS, REASONS
    if reason and reason not in REASONS:
        raise click.BadParameter(f"{reason!r} is not a failure reason; known: {', '.join(REASONS)}",
                                 param_hint="--reason")
    if kind and kind not in KINDS:
        raise click.BadParameter(f"{kind!r} is not a failure kind; known: {', '.join(KINDS)}",
                                 param_hint="--kind")
    if not (runs or reason or kind or all_):
        raise click.UsageError("say which failures: --run KEY (repeatable), --reason REASON, "
                               "--kind KIND or --all")
    if runs:
        found = []
        for key in runs:
            hits = s.failures(None, key=key, reason=reason, kind=kind)
            if not hits:
                raise click.UsageError(f"no failed run {key!r} in {s.root}"
                                       + (" with that reason/kind" if reason or kind else ""))
            if len(hits) > 1 and not any(h["key"] == key for h in hits):
                raise click.UsageError(f"run {key!r} is ambiguous: {len(hits)} failed runs start with it")
            found += [h for h in hits if h["key"] == key] or hits
        return found
    return s.failures(None, reason=reason, kind=kind)


def _failure_line(f) -> str:
    return f"  {f['key']} {f['test'] or '-'} [{f['failure_kind'] or 'error'}: {f['reason'] or 'error'}] {f['message']}"


_which = [click.option("--run", "runs", multiple=True, metavar="KEY", help="A failed run (its key or a unique prefix). Repeatable."),
          click.option("--reason", default=None, help="Every failed run with this reason (e.g. timed_out, interrupted, nan)."),
          click.option("--kind", default=None, help="Every failed run of this kind: environment, physics or error."),
          click.option("--all", "all_", is_flag=True, help="Every failed run.")]


def _with_selection(f):
    for opt in reversed(_which):
        f = opt(f)
    return f


@click.group("store", invoke_without_command=True)
@store_option
@click.pass_context
def store_cmd(ctx, store):
    """Summarise the run store: where it is, runs by status, latest failures with reasons.

    Failures are of three kinds: environment (killed, interrupted, timed out, stalled, disk
    full, engine missing: computed again by the next command that needs them), physics
    (nan, fell apart, not quasi-static, not consolidated) and error (a crash or an exception
    the same input repeats); the last two stay recorded until retried or forgotten.
    """
    ctx.obj = store
    if ctx.invoked_subcommand is not None:
        return
    from yadecal.lab.store import RunStore
    s = RunStore(store)
    click.echo(f"run store: {s.db_path}")
    for status, n in s.summary().items():
        click.echo(f"  {status}: {n}")
    for f in s.failures(10):
        click.echo(_failure_line(f))


@store_cmd.command("failures")
@_with_selection
@click.option("--limit", type=click.IntRange(min=1), default=None, help="At most this many, newest first.")
@click.pass_obj
def store_failures_cmd(store, runs, reason, kind, all_, limit):
    """List failed runs (all of them unless --run, --reason or --kind says which)."""
    from yadecal.lab.store import RunStore
    s = RunStore(store)
    found = _selected_failures(s, runs, reason, kind, True) if (runs or reason or kind) else s.failures(limit)
    for f in found[:limit] if limit else found:
        click.echo(_failure_line(f))
    click.echo(f"{len(found)} failed run(s) in {s.root}")


@store_cmd.command("forget")
@_with_selection
@click.pass_obj
def store_forget_cmd(store, runs, reason, kind, all_):
    """Delete failed runs from the store: the next command that needs them computes them."""
    from yadecal.lab.store import RunStore
    s = RunStore(store)
    found = _selected_failures(s, runs, reason, kind, all_)
    n = s.forget([f["key"] for f in found])
    click.echo(f"forgot {n} failed run(s) in {s.root}")


@store_cmd.command("retry")
@_with_selection
@click.option("--timeout", type=click.FloatRange(min=0, min_open=True), default=3600, show_default=True,
              help="Kill an engine after this many seconds.")
@click.option("--workers", type=click.IntRange(min=1), default=1, show_default=True,
              help="Engine processes side by side.")
@click.pass_obj
def store_retry_cmd(store, runs, reason, kind, all_, timeout, workers):
    """Compute failed runs again now, from the requests they were stored with."""
    from yadecal.lab.store import RunStore
    s = RunStore(store)
    found = _selected_failures(s, runs, reason, kind, all_)
    if not found:
        click.echo(f"no failed run to retry in {s.root}")
        return
    labs, batches = {}, {}
    for f in found:
        engine = (f["engine"] or "yade").split()[0]
        if engine not in labs:
            labs[engine] = _lab_for_engine(engine, s, timeout)
        rec = s.get(f["key"])
        try:
            req = labs[engine].request_from_record(rec["request"])
        except (KeyError, TypeError, ValueError) as exc:
            click.echo(f"  {f['key']}: cannot rebuild its request ({type(exc).__name__}: {exc}); skipped", err=True)
            continue
        new_key = labs[engine].key(req)
        if new_key != f["key"]:
            click.echo(f"  {f['key']}: the scene, decks or engine changed since; it runs as {new_key}")
        batches.setdefault(engine, []).append((f["key"], req))
    s.forget([k for b in batches.values() for k, _ in b])
    bad = 0
    for engine, batch in batches.items():
        results = labs[engine].run_many([q for _, q in batch], workers=workers, timeout=timeout,
                                        desc=f"retry ({engine})")
        for res in results:
            bad += not res.ok
            click.echo(f"  {res.key} {res.request.test}: {res.status}"
                       + ("" if res.ok else f" [{res.failure_kind}: {res.reason}] {res.message}"))
    click.echo(f"retried {sum(map(len, batches.values()))} run(s): {bad} failed again")
    sys.exit(1 if bad else 0)


def _lab_for_engine(engine: str, store, timeout: float):
    if engine == "liggghts":
        from yadecal.lab.engines.liggghts import LiggghtsEngine
        from yadecal.lab.granular import GranularLab
        return GranularLab(store, LiggghtsEngine(timeout=timeout))
    from yadecal.lab.engines.yade import YadeEngine
    from yadecal.lab.laboratory import Laboratory
    return Laboratory(store, YadeEngine(timeout=timeout))
