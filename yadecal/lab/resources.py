"""Files shipped inside the package: the YADE scene scripts (``scenes/``) and the LIGGGHTS
decks (``liggghts_inputs/``), found through :mod:`importlib.resources` so that a wheel
install runs the same files as a source checkout (where the top-level ``scenes/`` and
``liggghts_inputs/`` folders are links to these)."""
from __future__ import annotations

from importlib import resources
from pathlib import Path


def _folder(name: str) -> Path:
    # The package is installed as plain files (never zipped), so the traversable is a path.
    return Path(str(resources.files("yadecal.lab") / name))


def scene(name: str) -> Path:
    """The YADE scene script ``name`` (e.g. ``"lab.py"``)."""
    return _folder("scenes") / name


def deck_dir() -> Path:
    """The folder of LIGGGHTS input decks."""
    return _folder("liggghts_inputs")
