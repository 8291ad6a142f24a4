"""Range analysis of the L25(5^6) granite experiment (paper 001, Tables 6, 12, 13)."""
import json

import pytest

from _reference import L25
from yadecal.stats.range_analysis import range_analysis

FACTORS = ["contact_modulus_GPa", "stiffness_ratio", "friction_coefficient", "bond_tensile_strength_MPa",
           "bond_cohesion_MPa", "bond_friction_angle_deg"]
RESPONSES = ["ucs_MPa", "youngs_modulus_GPa", "poissons_ratio", "tensile_strength_MPa", "cohesion_MPa",
             "friction_angle_deg"]


@pytest.fixture(scope="module")
def ra():
    return range_analysis(L25, FACTORS, RESPONSES)


def test_design_is_orthogonal(ra):
    assert ra.orthogonal


def test_cohesion_row_reproduces_table6(ra):
    assert list(ra.ranges.loc["cohesion_MPa"]) == pytest.approx([4.346, 8.518, 7.84, 3.818, 9.14, 2.514], abs=5e-4)
    assert ra.ranking["cohesion_MPa"] == ["bond_cohesion_MPa", "stiffness_ratio", "friction_coefficient",
                                          "contact_modulus_GPa", "bond_tensile_strength_MPa",
                                          "bond_friction_angle_deg"]


def test_rows_with_printed_errors_are_asserted_at_the_correct_values(ra):
    # UCS printed 15.882 18.656 21.266 23.886 107.58 13.212: E_c agrees; 18.656 is K1 - K4 (not max - min),
    # 21.266 / 23.886 / 13.212 differ from the true R by exactly -30 / +13 / -10 (mistyped leading digits)
    assert list(ra.ranges.loc["ucs_MPa"]) == pytest.approx([15.882, 21.864, 51.266, 10.886, 58.386, 23.212], abs=5e-4)
    km = ra.level_means["ucs_MPa"]["stiffness_ratio"]
    assert km["K1"] - km["K4"] == pytest.approx(18.656, abs=5e-4)
    # Poisson's ratio: the printed mu and c_b values are swapped
    nu = ra.ranges.loc["poissons_ratio"]
    assert nu["friction_coefficient"] == pytest.approx(0.14612, abs=5e-6)
    assert nu["bond_cohesion_MPa"] == pytest.approx(0.10572, abs=5e-6)
    # E: sigma_b printed 8.638, true 13.638; TS: Phi_b printed 0.464 = K3 - K4, true R 1.13
    assert ra.ranges.loc["youngs_modulus_GPa", "bond_tensile_strength_MPa"] == pytest.approx(13.638, abs=5e-4)
    assert ra.ranges.loc["tensile_strength_MPa", "bond_friction_angle_deg"] == pytest.approx(1.13, abs=5e-4)


def test_level_means_and_json(ra):
    k = ra.level_means["ucs_MPa"]["bond_cohesion_MPa"]
    assert list(k) == pytest.approx([94.786, 111.292, 125.616, 137.378, 153.172], abs=5e-4)
    d = ra.to_dict()
    json.dumps(d)
    assert d["responses"]["ucs_MPa"]["ranking"][0] == "bond_cohesion_MPa"
    assert d["levels"]["contact_modulus_GPa"] == [20, 40, 60, 80, 110]


def test_missing_column_is_named():
    with pytest.raises(KeyError, match="nope"):
        range_analysis(L25, ["nope"], ["ucs_MPa"])
