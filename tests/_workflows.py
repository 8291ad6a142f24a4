"""The user-facing scripts under ``workflows/`` loaded as modules, so that their pure parts and
their refusals before any DEM run can be tested (they are scripts, not a package)."""
import importlib.util
from pathlib import Path

WORKFLOWS = Path(__file__).resolve().parent.parent / "workflows"


def load_workflow(name: str):
    """``workflows/<name>.py`` as a module (its ``main`` not run)."""
    spec = importlib.util.spec_from_file_location(name, WORKFLOWS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module
