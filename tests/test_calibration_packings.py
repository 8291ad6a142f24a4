"""Packing offsets (calibration/packings.py): recovered from the points run on several packings,
the reference is the mean packing, and a one-packing run is taken to it.  No DEM run."""
import math

import numpy as np
import pytest

from yadecal.calibration.packings import describe, packing_offsets

OFFSET = {1: 0.14, 2: -0.05, 3: 0.02, 4: -0.08, 5: -0.03}     # packing 1 is 14 % strong


def point(factors, seed, value):
    return {"factors": factors, "seed": seed, "responses": {"ucs": value * (1 + OFFSET[seed])}}


def test_consistent_offsets_are_recovered_relative_to_the_mean_packing():
    a, b = {"kn_ks": 2.0}, {"kn_ks": 3.0}
    pts = [point(a, s, 40e6) for s in (1, 2, 3)] + [point(b, s, 55e6) for s in (1, 2, 3, 4, 5)] + \
          [point({"kn_ks": 2.5}, 1, 47e6)]                    # a one-packing design point: no information
    off = packing_offsets(pts, ["ucs"])["ucs"]
    assert off.points == 2 and sorted(off.log_offset) == [1, 2, 3, 4, 5]
    logs = {s: math.log1p(v) for s, v in OFFSET.items()}
    mean = np.mean(list(logs.values()))
    for s, b_s in off.log_offset.items():
        assert b_s == pytest.approx(logs[s] - mean, abs=1e-9)
    assert off.residual_sd == pytest.approx(0.0, abs=1e-9)
    # the one-packing point at kn/ks 2.5, taken to the mean packing
    corrected = 47e6 * (1 + OFFSET[1]) * off.correction(1)
    assert corrected == pytest.approx(47e6 * math.exp(logs[1] - (logs[1] - mean)), rel=1e-9)
    assert off.correction(99) == 1.0                          # an unseen packing is not corrected
    assert describe({"ucs": off}, 1, {"ucs": "UCS"}).startswith("packing 1: UCS +")


def test_no_replicated_point_gives_no_offsets_and_inconsistent_ones_a_residual():
    pts = [point({"kn_ks": k}, 1, 40e6) for k in (1.0, 2.0, 3.0)]
    assert packing_offsets(pts, ["ucs"])["ucs"].log_offset == {}
    rng = np.random.default_rng(0)
    pts = [{"factors": {"kn_ks": k}, "seed": s, "responses": {"ucs": 40e6 * (1 + 0.1 * rng.standard_normal())}}
           for k in (1.0, 2.0, 3.0) for s in (1, 2, 3)]
    off = packing_offsets(pts, ["ucs"])["ucs"]
    assert off.points == 3 and off.residual_sd > 0.02            # no common offset: the fit says so
