"""Options shared by several commands, each checked when the command line is parsed, before
any file is read or engine started: a bad value is one sentence naming the option.

The valid ranges are not written here: project settings come from
``yadecal.calibration.settings.SETTINGS`` and the particle count from ``Specimen`` (the modules
are imported inside the callbacks, so ``--help`` stays fast)."""
from __future__ import annotations

import tempfile
from pathlib import Path

import click


def _check_setting(name: str):
    def callback(ctx, param, value):
        if value is None:
            return value
        from yadecal.calibration.settings import check_setting
        from yadecal.lab.parameters import ParameterError
        try:
            check_setting(name, value)
        except ParameterError as exc:
            raise click.BadParameter(str(exc), ctx=ctx, param=param) from None
        return value
    return callback


def setting_option(name: str, *decls, **kw):
    """An option for the project setting ``name`` (budget, workers, tolerance, timeout, ...),
    checked against the setting's valid range."""
    return click.option(*(decls or (f"--{name.replace('_', '-')}",)), callback=_check_setting(name), **kw)


def _check_particles(ctx, param, value):
    if value is None:
        return value
    from yadecal.calibration.settings import default_specimen
    from yadecal.lab.parameters import ParameterError
    try:
        default_specimen(value)
    except ParameterError as exc:
        raise click.BadParameter(str(exc), ctx=ctx, param=param) from None
    return value


def particles_option(**kw):
    """``--particles N``: the target sphere count, in the range a specimen accepts."""
    return click.option("--particles", type=int, callback=_check_particles, **kw)


def check_out_dir(ctx, param, value):
    """Create the output folder now and write a probe file into it, so that a folder that
    cannot be written is refused before the work, not after it."""
    if value is None:
        return value
    path = Path(value).expanduser()
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=path):
            pass
    except OSError as exc:
        reason = exc.strerror or str(exc)
        if isinstance(exc, (NotADirectoryError, FileExistsError)):
            blocker = next((p for p in [path, *path.parents] if p.exists() and not p.is_dir()), None)
            reason = f"{blocker} is a file, not a folder" if blocker else reason
        raise click.BadParameter(f"cannot create or write the folder {value}: {reason}",
                                 ctx=ctx, param=param) from None
    return value


def check_out_file(ctx, param, value):
    """A callback for an output file option: its folder can be created and written and the
    path is not a folder, checked before the work that the file would report."""
    if value is None:
        return value
    path = Path(value).expanduser()
    if path.is_dir():
        raise click.BadParameter(f"{value} is a folder; give a file name", ctx=ctx, param=param)
    check_out_dir(ctx, param, str(path.parent))
    return value


def out_dir_option(help: str | None = None, **kw):
    """``--out DIR``: an output folder that can be created and written."""
    return click.option("--out", "out_dir", required=True, type=click.Path(file_okay=False),
                        callback=check_out_dir, help=help, **kw)


class LazyChoice(click.Choice):
    """A ``click.Choice`` whose choices are read from a module when a value is checked, so
    that neither building the command line nor its ``--help`` imports that module (e.g.
    statsmodels for ``rsm``); the help shows ``metavar`` instead of the list."""

    def __init__(self, module: str, name: str, metavar: str, **kw):
        self._source, self._metavar = (module, name), metavar
        super().__init__((), **kw)

    def get_metavar(self, *args, **kwargs) -> str:
        return self._metavar

    @property
    def choices(self):
        import importlib
        module, name = self._source
        return tuple(getattr(importlib.import_module(module), name))

    @choices.setter
    def choices(self, value):      # click.Choice.__init__ assigns; the module is the source
        pass
