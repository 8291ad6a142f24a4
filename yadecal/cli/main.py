"""The ``yadecal`` command line.  Each sub-command lives next to the code it drives;
this module only gathers them into one group."""
from __future__ import annotations

import click

from yadecal import __version__


class _Main(click.Group):
    """Errors of the run store, a missing engine and interrupted batches end in one sentence,
    not a traceback."""

    def invoke(self, ctx):
        from yadecal.lab.cluster import BatchInterrupted
        from yadecal.lab.engines.yade import EngineMissing
        from yadecal.lab.store import StoreError
        try:
            return super().invoke(ctx)
        except (StoreError, EngineMissing) as exc:
            raise click.ClickException(str(exc)) from None
        except BatchInterrupted as exc:
            click.echo(str(exc), err=True)
            ctx.exit(130)


@click.group(cls=_Main, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="yadecal")
def main():
    """Calibrate bonded-particle DEM models of rock against laboratory tests.

    Virtual lab tests (UCS, triaxial, tension, Brazilian, uniaxial strain, direct shear)
    run on YADE as subprocesses; designed experiments, quadratic response surfaces with
    ANOVA and desirability optimisation find the micro-parameters; compare/diagnose tell
    where a calibrated model fails and which physical effect is missing.

    SI units throughout (Pa, m, s) unless a column or option says otherwise.
    """


def _register():
    from yadecal.cli.calibrate import calibrate_cmd
    from yadecal.cli.diagnose import compare_cmd, diagnose_cmd, effects_cmd
    from yadecal.cli.lab import params_cmd, run_cmd, store_cmd
    from yadecal.cli.stats import optimize_cmd, range_cmd, rsm_cmd
    from yadecal.cli.dfn import dfn_cmd
    for cmd in (run_cmd, params_cmd, store_cmd, calibrate_cmd, compare_cmd, diagnose_cmd, effects_cmd, rsm_cmd, optimize_cmd, range_cmd, dfn_cmd):
        main.add_command(cmd)


_register()

if __name__ == "__main__":  # pragma: no cover
    main()
