# Starts every YADE scene yadecal runs:   python3 boot.py SCENE.py ARGS...
# Arms the parent-death guard (guard.py) first, then runs SCENE.py in this __main__ module
# with its own arguments in sys.argv, as `python3 SCENE.py ARGS...` (or the yade launcher's
# execfile) would: YADE looks PyRunner commands and engine labels up in the real __main__,
# whose __builtins__ must be the builtins module (runpy's stand-in module would not do).
# YADE itself is imported by the scene, as a library (no launcher servers).
import os
import sys

import guard  # noqa: F401  (this folder is sys.path[0]: boot.py's own)

_script = os.path.abspath(sys.argv[1])
sys.argv = [_script] + sys.argv[2:]
sys.path.insert(0, os.path.dirname(_script))
with open(_script) as _f:
    _code = compile(_f.read(), _script, "exec")
del os, sys, guard, _f
__file__ = _script
exec(_code)
