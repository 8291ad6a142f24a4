"""The ``yadecal`` command line: one module per group of sub-commands, gathered in
:mod:`yadecal.cli.main`."""
