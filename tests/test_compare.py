"""Findings in plain words and the diagnosis arithmetic, on synthetic numbers (no DEM)."""
import numpy as np
import pytest

from yadecal.diagnosis.compare import compare
from yadecal.diagnosis.diagnose import Diagnoser, penalised, required_error
from yadecal.calibration.measurements import load_measurements
from yadecal.stats.strength import hoek_brown, mogi, mohr_coulomb_shear, mohr_coulomb_triaxial


def meas(tmp_path, rows):
    p = tmp_path / "m.csv"
    p.write_text("test,confining_pressure_MPa,property,value,unit,std,joint_dip_deg\n" + "\n".join(rows) + "\n")
    return load_measurements(p)


def test_triaxial_peaks_too_low_growing_with_confinement(tmp_path):
    m = meas(tmp_path, [f"triaxial_compression,{p},peak_stress,{100 + 5 * p},MPa,1," for p in (0, 5, 10, 20, 30)]
             + ["direct_tension,0,tensile_strength,5,MPa,0.1,"])
    sim = {r.key: r.value for r in m}
    for r in m:
        if r.test == "triaxial_compression":
            sim[r.key] = r.value * (1 - 0.012 * r.confining_pressure / 1e6)
    sim["direct_tension_p0_tensile_strength"] = 14e6
    comp = compare(m, sim, {})
    text = " | ".join(comp.findings)
    assert "triaxial peak stress too low at σ3 ≥ 5 MPa, growing with σ3" in text
    assert "direct tension tensile strength 2.8× too high" in text
    names = {d["name"]: d for d in comp.derived}
    assert names["UCS / tensile strength"]["measured"] == pytest.approx(20)
    assert names["Mohr–Coulomb friction angle, deg"]["model"] < names["Mohr–Coulomb friction angle, deg"]["measured"]


def test_dip_independence_against_a_u_shape(tmp_path):
    dips = [0, 30, 60, 90]
    measured = [120, 80, 45, 100]
    m = meas(tmp_path, [f"ucs,0,peak_stress,{v},MPa,2,{d}" for d, v in zip(dips, measured)])
    sim = {r.key: 90e6 for r in m}
    text = " | ".join(compare(m, sim, {}).findings)
    assert "independent of joint dip, measured U-shape with minimum at 60°" in text


def test_a_model_within_uncertainty_has_no_failure(tmp_path):
    m = meas(tmp_path, ["ucs,0,peak_stress,100,MPa,3,", "ucs,0,youngs_modulus,20,GPa,0.5,"])
    comp = compare(m, {r.key: r.value * 1.01 for r in m}, {})
    assert not comp.failing and "within its uncertainty" in comp.findings[0]


def test_screen_projection_and_the_one_measure():
    # two quantities; the base can only move both together, the effect moves them apart
    rel0 = np.array([0.10, -0.10])
    J = np.array([[1.0], [1.0]])
    u0 = np.array([0.5])
    base = Diagnoser.project_residual(rel0, J, u0, [])
    g = np.array([[0.0, 0.0], [-0.05, 0.05], [-0.10, 0.10]])
    eff = Diagnoser.project_residual(rel0, J, u0, [([0.0, 0.5, 1.0], g)])
    assert base["error"] == pytest.approx(0.10, abs=1e-6)
    assert eff["error"] < 1e-6 and eff["theta"][0] == pytest.approx(1.0)
    # the top level's runs failed: only the middle one is used, linearly, and theta stops there
    half = Diagnoser.project_residual(rel0, J, u0, [([0.0, 0.5], g[:2])])
    assert half["theta"][0] == pytest.approx(0.5) and half["error"] == pytest.approx(0.05, abs=1e-6)
    # a pair: each effect cures one quantity, only the two together cure both
    ga = np.array([[0.0, 0.0], [-0.05, 0.0], [-0.10, 0.0]])
    gb = np.array([[0.0, 0.0], [0.0, 0.05], [0.0, 0.10]])
    J0 = np.zeros((2, 1))
    one = Diagnoser.project_residual(rel0, J0, u0, [([0.0, 0.5, 1.0], ga)])
    two = Diagnoser.project_residual(rel0, J0, u0, [([0.0, 0.5, 1.0], ga), ([0.0, 0.5, 1.0], gb)])
    assert one["error"] == pytest.approx(0.10 / np.sqrt(2), abs=1e-6) and two["error"] < 1e-6
    # a quantity the base could not simulate is left out, not propagated as NaN
    gap = Diagnoser.project_residual(np.array([0.10, np.nan]), J, u0, [])
    assert gap["error"] == pytest.approx(0.0, abs=1e-6) and np.isnan(gap["residual"][1])
    # one measure: an extra parameter earns its penalty exactly when the error falls below
    # required_error, and the penalised score says the same
    n, e = 6, 0.40
    need = required_error(e, 1, n)
    assert penalised(need * 0.999, 3, n) < penalised(e, 2, n) < penalised(need * 1.001, 3, n)
    assert required_error(e, 2, n) < need < e


def test_strength_envelopes():
    s3 = np.array([0, 10, 20, 30]) * 1e6
    phi, c = np.radians(40), 20e6
    q = (1 + np.sin(phi)) / (1 - np.sin(phi))
    s1 = 2 * c * np.sqrt(q) + q * s3
    fit = mohr_coulomb_triaxial(s3, s1)
    assert fit["friction_angle"] == pytest.approx(40) and fit["cohesion"] == pytest.approx(20e6)
    sh = mohr_coulomb_shear([1e5, 3e5, 5e5], [30e3 + np.tan(np.radians(20)) * s for s in (1e5, 3e5, 5e5)])
    assert sh["friction_angle"] == pytest.approx(20) and sh["cohesion"] == pytest.approx(30e3)
    sc, mi = 100e6, 15.0
    hb = hoek_brown(s3, s3 + sc * np.sqrt(mi * s3 / sc + 1))
    assert hb["m_i"] == pytest.approx(15.0) and hb["sigma_c"] == pytest.approx(100e6)
    # Mogi: data made with beta = 0.2 and a parabolic f
    rng = np.random.default_rng(0)
    s3m = rng.uniform(0, 50e6, 12)
    s2m = s3m + rng.uniform(0, 60e6, 12)
    x = None
    tau_of = lambda xx: -1e-9 * xx ** 2 + 0.6 * xx + 20e6
    s1m = []
    for a, b in zip(s2m, s3m):   # solve (s1 - s3)/2 = f((s1 + 0.2 s2 + s3)/2) for s1 by fixed point
        s1v = b + 100e6
        for _ in range(200):
            s1v = b + 2 * tau_of(0.5 * (s1v + 0.2 * a + b))
        s1m.append(s1v)
    assert mogi(s1m, s2m, s3m)["beta"] == pytest.approx(0.2, abs=0.02)


def test_a_ucs_above_its_own_triaxial_envelope_is_said_before_any_run(granite):
    """The granite: c 12.35 MPa and phi 41.5 deg over 10-25 MPa give sigma1 = 104.2 MPa at 10 MPa,
    below its UCS of 125.7 MPa.  The closest (UCS, c, phi) that a strength rising with confinement
    allows satisfies UCS = sigma1(10 MPa) and is nearer than any other consistent triple tried."""
    from yadecal.stats.strength import closest_monotone, confinement_gain, mohr_coulomb_sigma1
    gain = confinement_gain(125.71e6, 12.35e6, 41.51, 10e6)
    assert gain * 125.71e6 == pytest.approx(mohr_coulomb_sigma1(12.35e6, 41.51, 10e6)) and gain < 0.85
    best = closest_monotone(125.71e6, 12.35e6, 41.51, 10e6)
    assert best["ucs"] == pytest.approx(mohr_coulomb_sigma1(best["cohesion"], best["friction_angle"], 10e6), rel=1e-5)
    rng = np.random.default_rng(1)
    for _ in range(2000):                                  # random consistent triples are all farther
        x = rng.uniform(-0.4, 0.4, 3)
        u, c, phi = 125.71e6 * (1 + x[0]), 12.35e6 * (1 + x[1]), 41.51 * (1 + x[2])
        if u <= mohr_coulomb_sigma1(c, phi, 10e6):
            assert np.dot(x, x) >= 3 * best["rms"] ** 2 - 1e-9
    sim = {m.key: m.value for m in granite}                # even a model that matched every row
    comp = compare(granite, sim, {})
    text = " | ".join(comp.findings)
    assert ("the UCS (125.7 MPa) lies above the triaxial envelope's strength at σ3 = 10 MPa "
            f"({gain * 125.71:.1f} MPa)") in text
    assert f"rms {100 * best['rms']:.1f} % over the three" in text
    row = {d["name"]: d for d in comp.derived}["σ1 at σ3 = 10 MPa on the envelope / UCS"]
    assert row["measured"] == pytest.approx(gain) and row["model"] == pytest.approx(gain)


def test_consistent_measurements_get_no_such_finding(tmp_path):
    from yadecal.diagnosis.compare import consistency_findings
    from yadecal.stats.strength import closest_monotone
    m = meas(tmp_path, ["ucs,0,peak_stress,95,MPa,2,",          # below sigma1(10 MPa) = 104.1 MPa
                        "triaxial_compression,10-25,cohesion,12.35,MPa,0.5,",
                        "triaxial_compression,10-25,friction_angle,41.51,deg,1,"])
    assert not any("disagree" in f for f in consistency_findings(m))
    assert closest_monotone(95e6, 12.35e6, 41.51, 10e6)["rms"] == 0.0
    on_line = meas(tmp_path, ["ucs,0,peak_stress,54.84,MPa,2,",  # 2 c sqrt(q): on its own line
                              "triaxial_compression,10-25,cohesion,12.35,MPa,0.5,",
                              "triaxial_compression,10-25,friction_angle,41.51,deg,1,"])
    assert consistency_findings(on_line) == []


def test_what_a_straight_envelope_can_match_of_the_granite_is_said_before_any_run(granite):
    """The granite's UCS is 2.29x the intercept of its triaxial line: a model whose envelope is
    straight from sigma3 = 0 cannot come nearer than rms 26.0 % over UCS, c and phi (18.4 % over
    its six quantities with E, nu and T exact), and no straight triple tried is nearer."""
    from yadecal.diagnosis.compare import consistency_findings
    from yadecal.stats.strength import closest_straight, mohr_coulomb_sigma1
    line = closest_straight(125.71e6, 12.35e6, 41.51)
    assert line["ucs"] == pytest.approx(mohr_coulomb_sigma1(line["cohesion"], line["friction_angle"], 0.0), rel=1e-6)
    rng = np.random.default_rng(2)
    for _ in range(2000):                                  # random straight triples are all farther
        dc, dphi = rng.uniform(-0.5, 0.8, 2)
        c, phi = 12.35e6 * (1 + dc), 41.51 * (1 + dphi)
        x = np.array([mohr_coulomb_sigma1(c, phi, 0.0) / 125.71e6 - 1, dc, dphi])
        assert np.dot(x, x) >= line["sum_of_squares"] - 1e-9
    text = " | ".join(consistency_findings(granite))
    assert "is 2.29x the intercept of the triaxial line (54.8 MPa)" in text
    assert f"rms {100 * line['rms']:.1f} % over the three" in text and line["rms"] == pytest.approx(0.260, abs=0.001)
    assert "18.4 % over all 6 quantities" in text


def test_what_a_verdict_cannot_rule_out():
    """The default path at 500 spheres (docs/diagnosis.md, session 8): the pair rolling +
    heterogeneity checked 4.8 % on one packing and confirmed 13.8 % on three, so a single
    checked at 7.6 % is within what one packing resolves, one at 32.3 % is not; the hidden
    interaction range, pointed at by compare but never checked, is not ruled out either."""
    from yadecal.diagnosis.results import Candidate, not_ruled_out
    pair = Candidate(("rolling_resistance", "strength_heterogeneity"), ["a", "b", "c"], checked_error=0.048,
                     confirmed_error=0.138)
    rolling = Candidate(("rolling_resistance",), ["a", "b"], checked_error=0.076, pointed_at=True)
    shape = Candidate(("grain_shape",), ["d"], checked_error=0.323, pointed_at=True)
    hidden = Candidate(("interaction_range",), ["e"], screened_error=0.187, pointed_at=True)
    porosity = Candidate(("porosity",), ["f"], screened_error=0.187)                  # compare did not point at it
    joint = Candidate(("joint_set",), ["g"], pointed_at=True, applicable=False)
    close, unchecked, spread = not_ruled_out(pair, [pair, rolling, shape, hidden, porosity, joint])
    assert close == [rolling] and unchecked == [hidden] and spread == pytest.approx(0.09)
    sharp = Candidate(pair.effects, pair.parameters, checked_error=0.048, confirmed_error=0.05)
    assert not_ruled_out(sharp, [sharp, rolling, shape])[0] == []
    assert not_ruled_out(Candidate(("x",), [], confirmed_error=0.1), [rolling]) == ([], [], None)


def test_an_effect_compare_points_at_is_checked_even_when_its_projection_leaves_it_off():
    """The two twins of session 8 (docs/diagnosis.md): the linear projection left the hidden
    effect off, so the best-projected singles alone were checked and it never was.  Now the
    best projected comes first, then what compare points at (those left off first, from their
    first screen level), then the rest."""
    from yadecal.diagnosis.results import Candidate
    base = {"bond_tensile_strength": 1e8}

    def cand(effect, score, on, pointed):
        values = {"interaction_range": {"bond_detection_factor": 1.4 if on else 1.0},
                  "grain_shape": {"clump_aspect": 1.5 if on else 1.0},
                  "rolling_resistance": {"rolling_stiffness": 0.6 if on else 0.2, "rolling_strength": 0.1},
                  "strength_heterogeneity": {"strength_cv": 0.3 if on else 0.0},
                  "porosity": {"compaction_friction_deg": 6.7 if on else 0.0}}[effect]
        return Candidate((effect,), list(values), score=score, pointed_at=pointed, response={},
                         screened_point={**base, **values}, screened_error=0.3)
    rolling = cand("rolling_resistance", 1.0, True, True)
    porosity = cand("porosity", 2.0, True, False)
    heterogeneity = cand("strength_heterogeneity", 3.0, True, False)
    rng = cand("interaction_range", 9.0, False, True)
    shape = cand("grain_shape", 9.0, False, True)
    from types import SimpleNamespace
    d = Diagnoser.__new__(Diagnoser)
    d.measurements, d.project = [None] * 7, SimpleNamespace(free=dict.fromkeys("abcde"))
    d.screener = SimpleNamespace(level_start=lambda c: None)     # no level runs to scale: first level
    d.checked, d._state = 3, {}
    assert d.to_check([porosity, heterogeneity, rng, shape, rolling]) == [rolling, rng, shape]
    assert rng.screened_point["bond_detection_factor"] == pytest.approx(1.2) and rng.thetas == [1 / 3]
    assert shape.screened_point["clump_aspect"] == pytest.approx(1.3)
    assert d._state["projected_off"]["interaction_range"]["bond_detection_factor"] == 1.0
    assert "its projection left it off but compare points at it" in rng.evidence[-1]
    d.checked, d._state = 2, {}                      # nothing off, nothing pointed at: by score
    assert d.to_check([heterogeneity, porosity]) == [porosity, heterogeneity]
    # with level runs to scale, those left off are ordered by the error their best level predicts
    # at its closed-form scales, and start there
    rng, shape = cand("interaction_range", 9.0, False, True), cand("grain_shape", 9.0, False, True)
    starts = {"interaction_range": ({**base, "bond_detection_factor": 1.4}, 0.20, 2 / 3),
              "grain_shape": ({"bond_tensile_strength": 5e7, "clump_aspect": 1.3}, 0.05, 1 / 3)}
    d.screener = SimpleNamespace(level_start=lambda c: starts[c.effect])
    d.checked, d._state = 2, {}
    assert d.to_check([rng, shape, rolling]) == [rolling, shape]
    assert shape.screened_point == {"bond_tensile_strength": 5e7, "clump_aspect": 1.3} and shape.thetas == [1 / 3]
    assert "5.0 % predicted" in shape.evidence[-1]
    # the 300-sphere grain-shape twin: grain shape projected on (5.3 %) took turns with the two
    # left off (range, unbonded contacts) instead of waiting behind both
    rng = cand("interaction_range", 9.0, False, True)
    unbonded = Candidate(("unbonded_contacts",), ["unbonded_fraction"], score=9.0, pointed_at=True, response={},
                         screened_point={**base, "unbonded_fraction": 0.0}, screened_error=0.18)
    shape_on = cand("grain_shape", 2.0, True, True)
    starts = {"interaction_range": ({**base, "bond_detection_factor": 1.2}, 0.30, 1 / 3),
              "unbonded_contacts": ({**base, "unbonded_fraction": 0.13}, 0.35, 1 / 3)}
    d.screener = SimpleNamespace(level_start=lambda c: starts[c.effect])
    d.checked, d._state = 3, {}
    assert d.to_check([unbonded, rng, shape_on, rolling]) == [rolling, rng, shape_on]


def test_each_packing_s_own_error_and_when_the_packings_disagree(tmp_path):
    """With the runs of every packing, compare gives each packing's rms error alone and says
    when they differ by more than 5 points; a packing that misses a quantity is left out."""
    m = meas(tmp_path, ["ucs,0,peak_stress,100,MPa,,", "ucs,0,youngs_modulus,50,GPa,,"])
    ucs, e = "ucs_p0_peak_stress", "ucs_p0_youngs_modulus"
    by_packing = {1: {ucs: 80e6, e: 50e9}, 2: {ucs: 130e6, e: 50e9}, 3: {ucs: 100e6, e: float("nan")}}
    comp = compare(m, {ucs: 105e6, e: 50e9}, {}, by_packing=by_packing)
    assert comp.per_packing == pytest.approx({1: np.sqrt(0.2 ** 2 / 2), 2: np.sqrt(0.3 ** 2 / 2)})
    text = " | ".join(comp.findings)
    assert "the packings disagree: rms error 14.1 % on packing 1, 21.2 % on packing 2" in text
    assert "rms error of each packing alone: packing 1 14.1 %, packing 2 21.2 %" in comp.markdown()
    close = compare(m, {ucs: 105e6, e: 50e9}, {}, by_packing={1: {ucs: 100e6, e: 50e9}, 2: {ucs: 106e6, e: 50e9}})
    assert not any("packings disagree" in f for f in close.findings)
    assert compare(m, {ucs: 105e6, e: 50e9}, {}).per_packing == {}


def test_the_rms_error_s_standard_error_from_the_packings_scatter(tmp_path):
    """Two packings give the UCS 110 and 130 MPa against 100 (r 0.2, its standard error 0.1) and
    E exactly: e = 0.2 / sqrt(2), and by the delta method se(e) = 0.2 * 0.1 / (2 e).  Checked
    against the scatter of e over many simulated pairs of packings of that spread."""
    from yadecal.diagnosis.compare import rms_error_se
    m = meas(tmp_path, ["ucs,0,peak_stress,100,MPa,,", "ucs,0,youngs_modulus,50,GPa,,"])
    ucs, e = "ucs_p0_peak_stress", "ucs_p0_youngs_modulus"
    by_packing = {1: {ucs: 110e6, e: 50e9}, 2: {ucs: 130e6, e: 50e9}}
    err = np.sqrt(0.2 ** 2 / 2)
    assert rms_error_se(m, by_packing) == pytest.approx(0.2 * 0.1 / (2 * err))
    assert compare(m, {ucs: 120e6, e: 50e9}, {}, by_packing=by_packing).error_se == pytest.approx(0.0707, abs=1e-4)
    assert rms_error_se(m, {1: by_packing[1]}) is None                       # one packing: no scatter
    # the delta method against simulation: packings of sd 14.1 MPa about a mean 20 % high
    rng = np.random.default_rng(3)
    pairs = rng.normal(120e6, 10e6 * np.sqrt(2), size=(20000, 2))
    errors = np.abs(pairs.mean(axis=1) / 100e6 - 1) / np.sqrt(2)
    assert errors.std() == pytest.approx(rms_error_se(m, by_packing), rel=0.05)


def test_an_explanation_holds_on_unseen_packings_only_by_more_than_their_scatter():
    """The hold-out's rule: below the limit (the penalty's, or half the reference's error while
    quantities still fail) by more than one standard error of the difference.  Session 13's
    150-sphere grain-shape twin: rolling resistance read 15.85 % against a limit of 15.86 %."""
    from yadecal.diagnosis.compare import Comparison
    from yadecal.diagnosis.diagnose import holds_on_unseen
    failing = [{"fails": True}, {"fails": False}]

    def comp(error, se, rows=failing):
        return Comparison(rows, [], [], error, 0.0, error_se=se)
    ref = comp(0.3172, 0.02)
    ok, words = holds_on_unseen(comp(0.1585, 0.028), ref, need=0.240)
    assert not ok and "passes by 0.0 points, within the packings' scatter (3.0 points" in words
    assert holds_on_unseen(comp(0.10, 0.028), ref, need=0.240) == (True, "the explanation holds")
    assert not holds_on_unseen(comp(0.17, 0.0), ref, need=0.240)[0]              # failing: must halve 31.7 %
    assert holds_on_unseen(comp(0.17, 0.01, rows=[{"fails": False}]), ref, need=0.240)[0]   # fits: the penalty's
    assert holds_on_unseen(comp(0.1585, None), comp(0.3172, None), need=0.240)[0]   # no scatter known
