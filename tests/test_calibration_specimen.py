"""The calibration's default specimen (the ISRM cylinder D x 2D, a prism where LIGGGHTS runs a
test) and the twins' specimen (H/D 2.5, the same sphere size).  No DEM run."""
import math

import pytest

from yadecal.calibration.project import project_from_mapping
from yadecal.calibration.settings import DEFAULT_PARTICLES, default_specimen
from yadecal.calibration.twin_data import TWIN_HEIGHT_RATIO, twin_specimen

FREE = {"free": {"bond_tensile_strength": [1e7, 5e7], "contact_modulus": [1e10, 5e10]}}


def test_a_calibration_defaults_to_the_isrm_cylinder():
    s = default_specimen()
    assert (s.shape, s.height / s.width, s.n_particles) == ("cylinder", 2.0, DEFAULT_PARTICLES)
    assert project_from_mapping(FREE).specimen.shape == "cylinder"
    assert project_from_mapping({**FREE, "specimen": {"n_particles": 300}}).specimen == default_specimen(300)
    assert project_from_mapping({**FREE, "specimen": {"shape": "prism"}}).specimen.shape == "prism"


def test_liggghts_projects_keep_the_prism_their_decks_need():
    granular = {"free": {"friction_angle": [20.0, 40.0]}, "engines": {"triaxial_compression": "liggghts"},
                "specimen": {"n_particles": 500}}
    assert project_from_mapping(granular).specimen.shape == "prism"
    assert project_from_mapping({k: v for k, v in granular.items() if k != "specimen"}).specimen.shape == "prism"


def test_the_twin_differs_in_slenderness_not_in_sphere_size():
    cal, twin = default_specimen(1000), twin_specimen(1000, seed=101)
    assert twin.shape == "cylinder" and twin.height / twin.width == pytest.approx(TWIN_HEIGHT_RATIO) and twin.seed == 101
    volume = lambda s: math.pi * s.width ** 2 / 4 * s.height / s.n_particles      # noqa: E731
    assert volume(twin) == pytest.approx(volume(cal))
    grains = twin_specimen(1000, seed=101, packing={"clump_aspect": 1.6})      # a grain_shape twin
    assert grains.clump_aspect == 1.6 and volume(grains) == pytest.approx(volume(twin))
