"""Shared fixtures.  Engine tests run the real YADE (installed by setup.sh); they are never
skipped: a missing engine is a failure, because a skipped engine test proves nothing."""
import shutil

import pytest

from yadecal.calibration.measurements import load_measurements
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


@pytest.fixture
def granite(tmp_path):
    """The Shuichang granite's measured quantities (E, nu, UCS, c and phi over 10-25 MPa, T) as
    the scaled re-fit's tests use them (tests/test_scaled_refit.py, tests/test_not_physical_runs.py)."""
    rows = ["rock,source,test,confining_pressure_MPa,property,value,unit",
            "g,x,ucs,0,youngs_modulus,55.23,GPa", "g,x,ucs,0,poissons_ratio,0.183,-",
            "g,x,ucs,0,peak_stress,125.71,MPa", "g,x,triaxial_compression,10-25,cohesion,12.35,MPa",
            "g,x,triaxial_compression,10-25,friction_angle,41.51,deg", "g,x,brazilian,0,tensile_strength,6.65,MPa"]
    path = tmp_path / "m.csv"
    path.write_text("\n".join(rows) + "\n")
    return load_measurements(path)
