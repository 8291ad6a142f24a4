"""Shared fixtures.  Engine tests run the real YADE (installed by setup.sh); they are never
skipped: a missing engine is a failure, because a skipped engine test proves nothing."""
import shutil

import pytest

from yadecal.lab.laboratory import Laboratory
from yadecal.lab.specimen import Specimen

TINY = Specimen(n_particles=300)     # a few hundred spheres: seconds per run


@pytest.fixture(scope="session")
def yade_available():
    assert shutil.which("yade"), "YADE is not installed: run `bash setup.sh test`, which installs it"
    return True


@pytest.fixture(scope="session")
def lab(tmp_path_factory, yade_available):
    """A laboratory with a fresh run store for the whole test session."""
    return Laboratory(tmp_path_factory.mktemp("store"))


@pytest.fixture(scope="session")
def tiny():
    return TINY
