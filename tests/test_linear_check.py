"""The linear screen's check from a point one scale away from its optimum, on the analytic
stand-in of ``test_effects_verdicts`` (no engine): the closed-form scale step and the Jacobian
carried to where it puts the point (``linear_screen.scale_step``, ``rescaled_jacobian``).

The case is the one the 500-sphere range twin met: an effect (bonds across gaps) switched on at
the bond strengths the effect-free base needed, so that its first run is 2-3x too strong; a
bounded linear step from there went back to the effect switched off."""
from dataclasses import replace

import numpy as np
import pytest

import test_effects_verdicts as standin
from yadecal.diagnosis import effects, linear_screen
from yadecal.diagnosis.effects import apply_effects, get
from yadecal.diagnosis.linear_screen import rescaled_jacobian, scale_step
from yadecal.diagnosis.results import Candidate
from yadecal.diagnosis.scaled_refit import relative_residuals, rms
from yadecal.diagnosis.screen import LEVELS

TRUTH = {"bond_tensile_strength": 14e6, "contact_modulus": 16e9, "bond_detection_factor": 1.4}


def _setup(tmp_path):
    meas = standin.twin(tmp_path, TRUTH, ("interaction_range",))
    d = standin.StandIn(None, meas, standin.base_project(150), standin.BASE, effects=["interaction_range"],
                        budget=2000, log=lambda s: None)
    d._state = {}
    return meas, d


def test_the_scale_step_puts_a_point_that_is_one_scale_off_at_its_scales(tmp_path):
    meas, d = _setup(tmp_path)
    proj = apply_effects(d.project, ("interaction_range",))
    start = {"bond_tensile_strength": 35e6, "contact_modulus": 30e9, "bond_detection_factor": 1.4}
    runs = d._runs(proj, [start], "start")[0]
    point, predicted, (fs, fm) = scale_step(meas, d.project, start, runs)
    assert fs == pytest.approx(14 / 35, rel=0.03) and fm == pytest.approx(16 / 30, rel=0.03)
    assert rms(predicted) < 0.03 < rms(relative_residuals(meas, runs))
    assert point["bond_detection_factor"] == 1.4                 # the effect is not a scale
    ran = d._rel(proj, [point], "scaled")[0]
    assert np.allclose(ran, predicted, atol=1e-9)                 # the stand-in is a scale model
    # inside the box only: scales that lie beyond it stop at its end (bond strength >= 10 MPa)
    strong = {**start, "bond_detection_factor": 1.6}
    step = scale_step(meas, d.project, strong, d._runs(proj, [strong], "strong")[0])
    assert step is not None and step[0]["bond_tensile_strength"] >= 10e6 * (1 - 1e-9)


def test_the_carried_jacobian_is_exact_for_a_power_law():
    # y_i = m_i (1 + r_i) = a_i p^e_i: the relative residual's slope per unit of range is e y / p / m
    e = np.array([1.0, 0.5])
    m = np.array([2.0, 4.0])
    rng = 30.0

    def r(p):
        return np.array([p ** e[0], 2 * p ** e[1]]) / m - 1

    def J(p):
        return (e * (1 + r(p)) / p * rng)[:, None]

    carried = rescaled_jacobian(J(5.0), ["bond_tensile_strength"], r(5.0), {"bond_tensile_strength": 5.0},
                                r(20.0), {"bond_tensile_strength": 20.0})
    assert np.allclose(carried, J(20.0))


def test_a_check_one_scale_off_reaches_the_fit_that_bounded_linear_steps_miss(tmp_path, monkeypatch):
    meas, d = _setup(tmp_path)
    effect = get("interaction_range")

    def checked(with_scales: bool) -> tuple[float, float]:
        if not with_scales:
            monkeypatch.setattr(linear_screen, "scale_step", lambda *a: None)
        start = {**standin.BASE, "bond_tensile_strength": 38e6, "contact_modulus": 36e9,
                 **effect.value_at(LEVELS[0])}
        c = Candidate(("interaction_range",), ["bond_detection_factor"], screened_error=0.1,
                      screened_point=start, thetas=[LEVELS[0]])
        d.screener.check(c, start, None, None, steps=2)      # its own Jacobian, not the base's
        monkeypatch.undo()
        return c.checked_error, c.screened_point["bond_detection_factor"]

    without, _ = checked(False)               # bounded Gauss-Newton tries from there: 53 %
    with_scales, range_with = checked(True)    # the scale step first: 1.8 %
    assert with_scales < 0.05 < 0.5 * without
    assert range_with > 1.1                    # the effect stays on


def test_the_scales_may_leave_the_box_drawn_for_the_base(tmp_path):
    """The box of a calibrated base excludes what an effect needs: the 500-sphere range twin's
    truth (40 MPa) lay below its box (74-297 MPa), so a check bounded to it reached 35.7 %."""
    from yadecal.diagnosis.linear_screen import boxed_around
    meas = standin.twin(tmp_path, TRUTH, ("interaction_range",))           # 14 MPa
    project = standin.base_project(150, free={"bond_tensile_strength": (20e6, 40e6),
                                              "contact_modulus": (10e9, 40e9)})
    d = standin.StandIn(None, meas, project, standin.BASE, effects=["interaction_range"], budget=2000,
                        log=lambda s: None)
    d._state = {}
    start = {"bond_tensile_strength": 30e6, "contact_modulus": 16e9, "bond_detection_factor": 1.4}
    c = Candidate(("interaction_range",), ["bond_detection_factor"], screened_error=0.1,
                  screened_point=start, curves=None, thetas=[2 / 3])
    d.screener.check(c, start, None, None, steps=2)
    assert c.checked_error < 0.02, c.evidence
    assert c.screened_point["bond_tensile_strength"] == pytest.approx(14e6, rel=0.05)
    # the box moves only where the points leave it
    boxed = boxed_around(project, [start, {**start, "bond_tensile_strength": 14e6}])
    assert boxed.free["bond_tensile_strength"] == (7e6, 40e6)
    assert boxed.free["contact_modulus"] == project.free["contact_modulus"]
    assert boxed_around(project, [{"bond_tensile_strength": 5e6}]).free["bond_tensile_strength"] == (2.5e6, 10e6)



class OddFirstPacking(standin.StandIn):
    """The stand-in whose screen packing (seed 1) reads the UCS 25 % high, as one 300-sphere
    packing read grain shape's truth at 18.7 % where three read 7.8 % (session 9)."""

    def _runs(self, project, points, desc, seed=None):
        out = super()._runs(project, points, desc, seed)
        if (self.seed if seed is None else seed) == 1:
            for runs in out:
                runs[("ucs", 0.0, None)].properties["peak_stress"] *= 1.25
        return out

    def model_comparison(self, project, factors, desc, seeds=None):
        """The validation packings (or ``seeds``), read through ``_runs`` (the odd packing included)."""
        seeds = seeds or [self.seed + j for j in range(project.validation_seeds)]
        per_packing = [self._runs(project, [factors], desc, seed=s)[0] for s in seeds]
        values = [{m.key: (1 + r) * abs(m.value) for m, r in zip(self.measurements, relative_residuals(self.measurements, runs))}
                  for runs in per_packing]
        return standin.compare(self.measurements, {k: float(np.mean([v[k] for v in values])) for k in self.keys},
                               {k: float(np.std([v[k] for v in values], ddof=1)) for k in self.keys})


def test_the_check_ranks_on_two_packings_what_one_odd_packing_misleads(tmp_path):
    """Checked on the odd screen packing alone, the checked error (what the ranking uses) is that
    packing's, not what the validation packings then give; checked on the two validation
    packings (their runs averaged) it is the very error their comparison gives."""
    meas = standin.twin(tmp_path, TRUTH, ("interaction_range",))
    project = standin.base_project(150, validation_seeds=2)
    proj = apply_effects(project, ("interaction_range",))
    start = {**standin.BASE, "bond_tensile_strength": 16e6, "contact_modulus": 18e9, "bond_detection_factor": 1.3}
    gap = {}
    for packings in (1, 2):
        d = OddFirstPacking(None, meas, project, standin.BASE, effects=["interaction_range"], budget=4000,
                            log=lambda s: None, rank_packings=packings)
        d._state = {}
        assert d.rank_seeds == [1, 2][:packings]
        assert d.checked_on == {1: "one packing", 2: "packings 1–2"}[packings]
        c = Candidate(("interaction_range",), ["bond_detection_factor"], screened_error=0.1,
                      screened_point=dict(start), thetas=[0.5])
        d.screener.check(c, start, None, None, steps=2)
        on_rank = [d._runs(proj, [c.screened_point], "again", seed=s)[0] for s in d.rank_seeds]
        assert c.checked_error == pytest.approx(rms(relative_residuals(meas, linear_screen.mean_runs(on_rank))))
        assert d.checked_on in c.evidence[-1]
        gap[packings] = abs(c.checked_error - d.model_comparison(proj, c.screened_point, "validation").error)
    assert gap[2] < 1e-9 < 0.005 < gap[1], gap


def test_rank_packings_is_a_whole_number_and_never_beyond_the_validation_packings(tmp_path):
    meas = standin.twin(tmp_path, TRUTH, ("interaction_range",))
    with pytest.raises(ValueError, match="rank_packings"):
        standin.StandIn(None, meas, standin.base_project(150), standin.BASE, rank_packings=0)
    d = standin.StandIn(None, meas, standin.base_project(150, validation_seeds=2), standin.BASE, rank_packings=5)
    assert d.rank_seeds == [1, 2]


def test_the_plan_prices_the_check_on_each_of_its_packings_and_the_check_keeps_to_it(tmp_path):
    """Start, tries and Jacobian run on every check packing."""
    meas = standin.twin(tmp_path, TRUTH, ("interaction_range",))
    tests = len(meas.conditions())
    checks = {}
    for packings in (1, 2):
        d = standin.StandIn(None, meas, standin.base_project(150, validation_seeds=3), standin.BASE,
                            effects=["interaction_range"], budget=4000, log=lambda s: None, rank_packings=packings)
        d._state = {"baseline": None}
        checks[packings] = d.plan()["check"]
        start = {**standin.BASE, "bond_tensile_strength": 38e6, "contact_modulus": 36e9, "bond_detection_factor": 1.3}
        c = Candidate(("interaction_range",), ["bond_detection_factor"], screened_error=0.1,
                      screened_point=start, thetas=[0.5])
        before = d.dem_runs
        d.screener.check(c, start, None, None, steps=d.check_steps)
        # one single of one parameter on a base of two: start + tries + 3 Jacobian points per packing
        # (the stand-in counts 4 runs per point)
        assert (d.dem_runs - before) / 4 <= packings * (1 + d.check_steps + 3)
    assert checks[2] - checks[1] == tests * (1 + 2 + 3) * 1     # one single checked, two tries, no pair


def test_a_try_that_helps_is_the_next_one_s_start(tmp_path, monkeypatch):
    """Without the scale step a bounded try from far away helps but does not arrive; the tries
    left then go on from it (until session 9 the check stopped at the first try that helped)."""
    meas, d = _setup(tmp_path)
    monkeypatch.setattr(linear_screen, "scale_step", lambda *a: None)
    errors = {}
    for steps in (1, 3):
        start = {**standin.BASE, "bond_tensile_strength": 38e6, "contact_modulus": 36e9,
                 **get("interaction_range").value_at(LEVELS[0])}
        c = Candidate(("interaction_range",), ["bond_detection_factor"], screened_error=0.1,
                      screened_point=start, thetas=[LEVELS[0]])
        d.screener.check(c, start, None, None, steps=steps)
        errors[steps] = c.checked_error
    assert errors[3] < 0.7 * errors[1], errors


def test_when_no_step_helps_the_last_try_is_the_best_screen_level_at_its_scales(tmp_path, monkeypatch):
    """A rough response (a clump packing changes with the clump aspect) can defeat both steps;
    the last try then runs the screen level whose runs, scaled in closed form, predict best."""
    meas, d = _setup(tmp_path)
    d.screener.prepare(dict(standin.BASE))              # the screen's base: where its levels ran
    monkeypatch.setattr(linear_screen, "scale_step", lambda *a: None)
    monkeypatch.setattr(linear_screen, "bounded_step", lambda r, J, u, trust, held=(): np.full(len(u), trust))  # always away
    start = {"bond_tensile_strength": 38e6, "contact_modulus": 36e9, "bond_detection_factor": 1.05}
    c = Candidate(("interaction_range",), ["bond_detection_factor"], screened_error=0.1, screened_point=dict(start),
                  thetas=[0.1], curves=[((0.0, *LEVELS), None)])
    proj = apply_effects(d.project, ("interaction_range",))
    first = rms(d._rel(proj, [start], "start")[0])
    d.screener.check(c, start, None, None, steps=2)
    assert "best screen level" in c.evidence[-1]
    assert c.checked_error < 0.5 * first
    assert c.screened_point["bond_detection_factor"] in [get("interaction_range").value_at(t)["bond_detection_factor"]
                                                          for t in LEVELS]


def rough_grains(p: dict, effects, seed: int, nu_extra: float = 0.0) -> dict:
    """The stand-in rock with grains: clumps raise UCS/T and nu, and every clump aspect builds
    another packing, so the response ripples about its trend (UCS by 6 %, nu by 3 %)."""
    out = standin.rock(p, effects, seed, nu_extra)
    if "grain_shape" in effects:
        g = p.get("clump_aspect", 1.0) - 1.0
        out["ucs_p0_peak_stress"] *= 1 + 1.2 * g + 0.06 * np.sin(80 * g)
        out["ucs_p0_poissons_ratio"] *= 1 + 0.4 * g + 0.03 * np.sin(80 * g + 1)
    return out


class RoughGrains(standin.StandIn):
    """The stand-in on that rock, with a run store: a point run before on a packing is not new."""
    rock = staticmethod(rough_grains)

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._stored = set()

    def _runs(self, project, points, desc, seed=None):
        key = self.seed if seed is None else seed
        new = [p for p in points if (tuple(sorted(p.items())), key) not in self._stored]
        self._stored.update((tuple(sorted(p.items())), key) for p in new)
        self.dem_runs -= 4 * (len(points) - len(new))           # the stand-in counts every point
        return super()._runs(project, points, desc, seed)


def test_a_sampled_effect_is_checked_from_its_levels_with_a_secant_column(tmp_path, monkeypatch):
    """Grain shape's parameter builds another packing (``Effect.sampled``): its check runs every
    screen level on the check's packings, starts from the one that predicts best at its scales,
    takes the clump aspect's Jacobian column as the least-squares slope through the levels (no
    finite difference in it), ends no worse than that start predicted, and costs what the plan
    priced (the levels' screen-packing runs are in the store)."""
    truth = {**standin.BASE, "bond_tensile_strength": 14e6, "clump_aspect": 1.5}    # between levels 1.3 and 1.6
    meas = standin.twin(tmp_path, truth, ("grain_shape",), rock=rough_grains)
    e = get("grain_shape")
    levels = [e.value_at(t) for t in LEVELS]
    spent, priced, differenced = {}, {}, {}
    for sampled in (False, True):
        monkeypatch.setitem(effects.EFFECTS, "grain_shape", replace(e, sampled=sampled))
        d = RoughGrains(None, meas, standin.base_project(150, validation_seeds=2), standin.BASE,
                        effects=["grain_shape"], budget=4000, log=lambda s: None)
        d._state = {"baseline": None}
        priced[sampled] = d.plan()["check"] // len(meas.conditions())
        d.screener.prepare(dict(standin.BASE))          # where the screen's levels ran
        proj = apply_effects(d.project, ("grain_shape",))
        d._runs(proj, [{**standin.BASE, **lv} for lv in levels], "screen: grain_shape")   # the store holds them
        jacobian = d._jacobian
        monkeypatch.setattr(d, "_jacobian", lambda p, pt, names, r0, desc, seed=None: (
            differenced.__setitem__(sampled, list(names)) or jacobian(p, pt, names, r0, desc, seed=seed)))
        start = {**standin.BASE, "clump_aspect": 1.15}
        c = Candidate(("grain_shape",), ["clump_aspect"], screened_error=0.1, screened_point=dict(start),
                      thetas=[0.15 / 0.9], curves=[((0.0, *LEVELS), None)])
        before = d.dem_runs
        d.screener.check(c, start, None, None, steps=2)
        spent[sampled] = (d.dem_runs - before) // 4
    assert "clump_aspect" in differenced[False] and "clump_aspect" not in differenced[True]
    words = c.evidence[-1]
    assert "clump_aspect sampled at its screen levels" in words and "slope through the levels" in words
    # the start predicted best among the levels, at its scales
    predictions = {}
    for point in [{**standin.BASE, **lv} for lv in levels]:
        runs = linear_screen.mean_runs(d._runs_on_packings(proj, point, "again", d.rank_seeds))
        step = scale_step(meas, d.project, point, runs)
        predictions[point["clump_aspect"]] = rms(step[1] if step else relative_residuals(meas, runs))
    assert c.checked_error <= min(predictions.values()) + 1e-9, (c.checked_error, predictions)
    # the column: the slope of the levels' averaged residuals over the range coordinate
    u = np.array([(lv["clump_aspect"] - 1.0) / 0.9 for lv in levels])
    R = np.array([relative_residuals(meas, linear_screen.mean_runs(
        d._runs_on_packings(proj, {**standin.BASE, **lv}, "again", d.rank_seeds))) for lv in levels])
    slope = np.polyfit(u, R, 1)[0]
    got = d.screener.sampled_start(c, proj)[3]
    assert np.allclose(got, slope)
    # the levels' second-packing runs and the screen's optimum on both packings replace the start and
    # the clump aspect's finite differences on both packings: one point more than the plain check,
    # and priced so
    assert spent[True] <= priced[True] == priced[False] + 1, (spent, priced)
    assert "the screen's optimum (" in words


def test_a_sampled_check_starts_from_the_screens_optimum_when_it_predicts_best(tmp_path):
    """The screen's optimum (its clump aspect between two levels, with the base it re-tuned) is a
    start beside the levels: on the 500-sphere grain-shape twin the levels alone, at the screen's
    base, started at 12.9 % where the projection had put 4.8 % (session 14).  Here the optimum sits
    at the twin's own clump aspect, which no level reaches, and the check starts there."""
    truth = {**standin.BASE, "bond_tensile_strength": 14e6, "clump_aspect": 1.5}
    meas = standin.twin(tmp_path, truth, ("grain_shape",), rock=rough_grains)
    d = RoughGrains(None, meas, standin.base_project(150, validation_seeds=2), standin.BASE,
                    effects=["grain_shape"], budget=4000, log=lambda s: None)
    d._state = {"baseline": None}
    d.screener.prepare(dict(standin.BASE))
    proj = apply_effects(d.project, ("grain_shape",))
    optimum = {**standin.BASE, "clump_aspect": 1.5}
    c = Candidate(("grain_shape",), ["clump_aspect"], screened_error=0.05, screened_point=dict(optimum),
                  thetas=[0.5 / 0.9], curves=[((0.0, *LEVELS), None)])
    level_best = min(
        rms(scale_step(meas, d.project, p, runs)[1]) for p in
        [{**standin.BASE, **get("grain_shape").value_at(t)} for t in LEVELS]
        for runs in [linear_screen.mean_runs(d._runs_on_packings(proj, p, "level", d.rank_seeds))])
    d.screener.check(c, optimum, None, None, steps=2)
    assert "started at the screen's optimum" in c.evidence[-1], c.evidence[-1]
    assert c.checked_error < 0.5 * level_best, (c.checked_error, level_best)
    assert c.screened_point != optimum                        # the check moved it to its best run


def test_a_nil_step_from_the_scaled_point_runs_it_and_the_next_try_steps_from_its_runs(tmp_path, monkeypatch):
    """When the first step from the scaled (not yet run) point is nil, that try runs the scaled
    point, and the next try is a step from its runs, not the same point again (unbonded contacts
    on the 500-sphere grain-shape twin ran one point for both tries, session 15)."""
    meas, d = _setup(tmp_path)
    real, calls = linear_screen.bounded_step, []

    def nil_first(r, J, u, trust, held=()):
        calls.append(trust)
        return np.zeros(len(u)) if len(calls) == 1 else real(r, J, u, trust, held)
    monkeypatch.setattr(linear_screen, "bounded_step", nil_first)
    scaled = linear_screen.scale_step           # the scales predict better than the point then runs

    def optimistic(*args):
        point, predicted, scales = scaled(*args)
        return point, 0.5 * predicted, scales
    monkeypatch.setattr(linear_screen, "scale_step", optimistic)
    ran = []
    ranked = d.screener._ranked
    monkeypatch.setattr(d.screener, "_ranked", lambda p, pt, desc: (ran.append(dict(pt)) or ranked(p, pt, desc)))
    start = {"bond_tensile_strength": 35e6, "contact_modulus": 30e9, "bond_detection_factor": 1.2}
    c = Candidate(("interaction_range",), ["bond_detection_factor"], screened_error=0.1, screened_point=dict(start),
                  thetas=[0.33], curves=[((0.0, *LEVELS), None)])
    d.screener.check(c, start, None, None, steps=3)
    tries = ran[1:]                                   # the start, then the tries
    assert calls[1] == calls[0]                       # the nil step did not halve the trust region
    assert len(tries) == 3 and all(tries[i] != tries[j] for i in range(3) for j in range(i)), tries
    assert "its tries ran" in c.evidence[-1]


def test_a_parameter_two_packings_step_opposite_ways_is_held_and_the_rest_averaged():
    """``gauss_newton.agreed_jacobian``: the mean of the packings' Jacobians; a column that two
    packings' Jacobians step opposite ways, or that is nil on one of them, is held; columns that
    look unalike but step the same way are not (session 18: friction columns of cosine +0.34
    both stepped it -0.35); one packing holds nothing."""
    from yadecal.diagnosis.gauss_newton import agreed_jacobian, bounded_step
    a = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]])
    b = np.array([[1.1, 0.0, 0.0, 0.3], [0.0, -1.0, 0.0, 0.0], [0.0, 0.0, 0.9, 0.0]])
    r0, u0 = np.array([0.1, 0.1, -0.1]), np.full(4, 0.5)
    mean, held, least = agreed_jacobian([a, b], r0, u0)
    assert np.allclose(mean, (a + b) / 2)
    assert held == [1, 3]                          # opposite steps; nil on the first packing
    assert least[0] == pytest.approx(1.0) and least[1] == pytest.approx(-1.0)
    assert agreed_jacobian([a], r0, u0)[1] == []
    # unalike columns (cosine 0.38) that both ask for a lower value: stepped
    unalike = agreed_jacobian([np.array([[1.0], [0.2]]), np.array([[0.2], [1.0]])], np.array([0.1, 0.1]),
                              np.full(1, 0.5))
    assert unalike[2][0] < 0.5 and unalike[1] == []
    # a held coordinate does not move, however much the residual asks for it
    du = bounded_step(r0, mean, u0, trust=0.35, held=held)
    assert du[1] == 0.0 and du[3] == 0.0 and abs(du[0]) > 0.05


def packing_friction(p: dict, effects, seed: int, nu_extra: float = 0.0) -> dict:
    """The stand-in rock whose UCS responds to the friction angle one way on odd packings and the
    other way on even ones (session 16: friction + 4 deg lowered the 500-sphere UCS by 11 % on
    packing 1 and left it on packing 2)."""
    out = standin.rock(p, effects, seed, nu_extra)
    out["ucs_p0_peak_stress"] *= 1 + 0.03 * (p.get("friction_angle", 30.0) - 30.0) * (1 if seed % 2 else -1)
    return out


class PackingFriction(standin.StandIn):
    rock = staticmethod(packing_friction)


def test_the_check_holds_a_parameter_whose_packings_disagree_and_steps_the_others(tmp_path):
    meas = standin.twin(tmp_path, TRUTH, ("interaction_range",))
    project = standin.base_project(150, validation_seeds=2, fixed={"stiffness_ratio": 2.0},
                                   free={"bond_tensile_strength": (10e6, 40e6), "contact_modulus": (10e9, 40e9),
                                         "friction_angle": (20.0, 40.0)})
    start = {**standin.BASE, "friction_angle": 34.0, "bond_tensile_strength": 25e6, "contact_modulus": 22e9,
             "bond_detection_factor": 1.4}
    checked = {}
    for packings in (1, 2):
        d = PackingFriction(None, meas, project, standin.BASE, effects=["interaction_range"], budget=4000,
                            log=lambda s: None, rank_packings=packings)
        d._state = {}
        c = Candidate(("interaction_range",), ["bond_detection_factor"], screened_error=0.1,
                      screened_point=dict(start), thetas=[0.5])
        d.screener.check(c, start, None, None, steps=2)
        checked[packings] = c
    two = checked[2]
    assert "friction_angle held" in two.evidence[-1] and "cosines" in two.evidence[-1]
    assert two.screened_point["friction_angle"] == start["friction_angle"]
    assert two.screened_point["bond_tensile_strength"] != start["bond_tensile_strength"]
    assert two.checked_error < 0.05, two.evidence[-1]
    assert "held" not in checked[1].evidence[-1]          # one packing: nothing to compare


def test_the_base_s_jacobian_holds_a_parameter_whose_packings_disagree_in_its_re_fit_and_the_screen(tmp_path):
    """The base's re-fit differences on the check's packings too (session 18): a parameter whose
    packings' columns disagree is held in its step and in the screen's projections, which until
    then stepped the friction on one packing's column (the 500-sphere grain-shape twin: every
    projection moved it from 36 to about 26 deg, the twin has 35)."""
    meas = standin.twin(tmp_path, TRUTH, ("interaction_range",))
    project = standin.base_project(150, validation_seeds=2, fixed={"stiffness_ratio": 2.0},
                                   free={"bond_tensile_strength": (10e6, 40e6), "contact_modulus": (10e9, 40e9),
                                         "friction_angle": (20.0, 40.0)})
    base = {**standin.BASE, "friction_angle": 34.0}
    names = list(project.free)
    held, steps, said = {}, {}, []
    for packings in (1, 2):
        d = PackingFriction(None, meas, project, base, effects=["interaction_range"], budget=4000,
                            log=said.append, rank_packings=packings)
        d._state = {}
        r0 = d._rel(project, [base], "the base")[0]
        J = d.base_jacobian(base, names, r0)
        held[packings] = list(d.base_held)
        steps[packings] = d.gauss_newton(project, base, names, r0, J, "re-fit the base", held=d.base_held)[0]
        # a screen level that asks for a lower UCS: the projection may move every base parameter but the held
        level = np.array([-0.3 if m.property == "peak_stress" else 0.0 for m in meas])
        response = {"levels": [0.0] + list(LEVELS), "shift": np.array([t * level for t in [0.0] + list(LEVELS)])}
        best = d.screener.projection(base, r0, J, [response], [get("interaction_range")])
        steps[f"projection {packings}"] = best["point"]
    assert held == {1: [], 2: ["friction_angle"]}
    assert any("the base's Jacobian on packings 1–2" in s and "friction_angle held" in s for s in said)
    assert steps[2]["friction_angle"] == base["friction_angle"]
    assert steps["projection 2"]["friction_angle"] == base["friction_angle"]
    assert steps[1]["friction_angle"] != base["friction_angle"] or \
        steps["projection 1"]["friction_angle"] != base["friction_angle"]     # one packing: friction moves
