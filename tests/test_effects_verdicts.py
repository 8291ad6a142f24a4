"""The diagnosis logic on an analytic stand-in for the DEM (no engine, a second): the three
verdicts, pairs ranked when no single effect explains the data, the budget stopping the
diagnosis gracefully, and compare's symptoms pointing at candidates before any run.

The stand-in "rock": UCS, E, nu and direct tension as smooth functions of the bond strength,
the contact modulus and two effects (interaction_range raises UCS/T and E and lowers nu;
rolling_resistance raises UCS only), with seed scatter.  Twins of it hide one effect, two,
or something the catalogue cannot supply."""
import json
import math
from types import SimpleNamespace

import numpy as np

from yadecal.calibration.calibrate import BudgetExhausted
from yadecal.calibration.measurements import load_measurements
from yadecal.diagnosis.compare import compare
from yadecal.diagnosis.diagnose import Diagnoser, penalised
from yadecal.diagnosis.report import write_diagnosis
from yadecal.diagnosis.screen import physical
from yadecal.diagnosis.twin import base_project

BASE = {"bond_tensile_strength": 20e6, "contact_modulus": 20e9}


def rock(p: dict, effects, seed: int, nu_extra: float = 0.0) -> dict:
    s, ec = p["bond_tensile_strength"], p.get("contact_modulus", BASE["contact_modulus"])
    f = p.get("bond_detection_factor", 1.0) if "interaction_range" in effects else 1.0
    eta = p.get("rolling_strength", 0.0) if "rolling_resistance" in effects else 0.0
    noise = 1 + 0.01 * math.sin(7.3 * seed)
    return {"ucs_p0_peak_stress": 3 * s * (1 + 3 * (f - 1)) * (1 + 0.8 * eta) * noise,
            "ucs_p0_youngs_modulus": 0.6 * ec * (1 + 0.8 * (f - 1)) / noise,
            "ucs_p0_poissons_ratio": (0.25 - 0.15 * (f - 1)) * (1 + nu_extra) * noise,
            "direct_tension_p0_tensile_strength": 0.5 * s * noise}


class StandIn(Diagnoser):
    """The Diagnoser with its two DEM entry points replaced by the analytic rock."""

    rock = staticmethod(rock)       # a subclass may read another analytic rock

    def _count(self, n, desc):
        if n > self.budget - self.dem_runs:
            raise BudgetExhausted(f"{desc} needs {n} new DEM runs, {self.budget - self.dem_runs} left in the budget")
        self.dem_runs += n

    def _rel(self, project, points, desc, seed=None):
        self._count(4 * len(points), desc)
        seed = self.seed if seed is None else seed
        return [(np.array([self.rock(p, project.effects, seed)[k] for k in self.keys]) - self.meas) / np.abs(self.meas)
                for p in points]

    def _runs(self, project, points, desc, seed=None):
        """The same rock as run-like objects per test, for the check's closed-form scale step."""
        self._count(4 * len(points), desc)
        out = []
        for p in points:
            values, runs = self.rock(p, project.effects, self.seed if seed is None else seed), {}
            for m in self.measurements:
                runs.setdefault(m.condition, SimpleNamespace(ok=True, properties={})).properties[m.property] = values[m.key]
            out.append(runs)
        return out

    def _runs_on_packings(self, project, point, desc, seeds):
        return [self._runs(project, [point], desc, seed=s)[0] for s in seeds]

    def model_comparison(self, project, factors, desc, seeds=None):
        seeds = seeds or [self.seed + j for j in range(project.validation_seeds)]
        self._count(4 * len(seeds), desc)
        vals = [self.rock(factors, project.effects, s) for s in seeds]
        return compare(self.measurements, {k: float(np.mean([v[k] for v in vals])) for k in self.keys},
                       {k: float(np.std([v[k] for v in vals], ddof=1)) for k in self.keys},
                       by_packing=dict(zip(seeds, vals)))


def twin(tmp_path, truth: dict, effects, nu_extra=0.0, rock=rock):
    vals = [rock(truth, effects, s, nu_extra) for s in (101, 102, 103)]
    rows = []
    units = {"ucs_p0_peak_stress": ("ucs", "peak_stress", "MPa", 1e6),
             "ucs_p0_youngs_modulus": ("ucs", "youngs_modulus", "GPa", 1e9),
             "ucs_p0_poissons_ratio": ("ucs", "poissons_ratio", "-", 1.0),
             "direct_tension_p0_tensile_strength": ("direct_tension", "tensile_strength", "MPa", 1e6)}
    for k, (test, prop, unit, f) in units.items():
        m = np.mean([v[k] for v in vals])
        rows.append(f"{test},0,{prop},{m / f:.6g},{unit},{0.02 * m / f:.3g}")
    p = tmp_path / "m.csv"
    p.write_text("test,confining_pressure_MPa,property,value,unit,std\n" + "\n".join(rows) + "\n")
    return load_measurements(p)


# four quantities carry at most four parameters: a pair (three) is ranked only on a base with one
# (the contact modulus known; Diagnoser.identifiable)
ONE_FREE = dict(free={"bond_tensile_strength": (10e6, 40e6)},
                fixed={"stiffness_ratio": 2.0, "friction_angle": 30.0, "contact_modulus": BASE["contact_modulus"]})


def diagnose(meas, budget=2000, confirm=2, effects=("interaction_range", "rolling_resistance",
                                                     "strength_heterogeneity"), **project):
    return StandIn(None, meas, base_project(150, **project), BASE, effects=list(effects), budget=budget,
                   confirm=confirm, log=lambda s: None).run()


def test_hidden_interaction_range_is_missing_with_proof(tmp_path):
    diag = diagnose(twin(tmp_path, {**BASE, "bond_detection_factor": 1.3}, ("interaction_range",)))
    assert diag.verdict == "effect_missing" and diag.missing_effect == "interaction_range", diag.explanation
    top = diag.ranking[0]
    assert top.earns_penalty and top.explains and top.confirmed_error < 0.5 * diag.reference_error
    # one measure: the sentence that names it quotes the errors it was judged by
    assert f"{100 * top.confirmed_error:.1f} %" in diag.explanation[0]
    # compare pointed at it before any run (UCS/T too low)
    assert "interaction_range" in {c["effect"] for c in diag.baseline.candidates}
    # diagnosis.json keeps where the screen projected it, apart from where the check moved it
    assert top.to_json()["projected_point"]["bond_detection_factor"] > 1.0
    # the confirmation says what each validation packing reads alone
    confirmed = next(e for e in top.evidence if e.startswith("confirmed"))
    assert all(f"% on packing {k}" in confirmed for k in top.comparison.per_packing) and " alone)" in confirmed
    assert len(top.comparison.per_packing) == 3            # the stand-in project's validation packings
    # and it holds on two packings no step ran on, beside the reference run there too
    assert diag.unseen_packings == [4, 5] and set(top.unseen_comparison.per_packing) == {4, 5}
    assert top.holds_unseen and top.unseen_error <= 0.5 * top.unseen_reference_error
    assert "On packings 4–5, which no step before ran on" in diag.explanation[0]


def lucky_rock(p: dict, effects, seed: int, nu_extra: float = 0.0) -> dict:
    """The stand-in rock, but bonds across gaps help only on the first three packings (those the
    diagnosis validates on): a match that is the packings', not the rock's."""
    return rock(p if seed <= 3 else {**p, "bond_detection_factor": 1.0}, effects, seed, nu_extra)


def test_an_explanation_that_does_not_hold_on_unseen_packings_is_not_named(tmp_path):
    meas = twin(tmp_path, {**BASE, "bond_detection_factor": 1.3}, ("interaction_range",))
    said = []

    class Lucky(StandIn):
        rock = staticmethod(lucky_rock)

    diag = Lucky(None, meas, base_project(150), BASE, effects=["interaction_range"], budget=2000,
                 log=said.append).run()
    c = next(c for c in diag.ranking if c.effect == "interaction_range")
    assert c.explains and c.confirmed_error < 0.5 * diag.reference_error          # on packings 1-3
    assert c.holds_unseen is False and c.unseen_error > c.unseen_reference_error  # on 4-5
    assert diag.verdict == "unexplained" and diag.missing_effect is None, diag.explanation
    assert "on packings 4–5 against" in diag.explanation[0] and "(the explanation does not hold)" in diag.explanation[0]
    assert any(line.startswith("interaction_range on packings 4–5") and "does not hold" in line for line in said)
    # the plan priced the hold-out before the first run, and without one the match is named
    assert "unseen packings" in said[0] and diag.plan["unseen packings"] > 0
    write_diagnosis(diag, meas, tmp_path / "out")
    report = (tmp_path / "out" / "report.md").read_text()
    assert ", does not hold |" in report and "| base + interaction_range, unseen packings |" in report
    saved = json.loads((tmp_path / "out" / "diagnosis.json").read_text())
    assert saved["unseen_packings"] == [4, 5] and saved["ranking"][0]["holds_on_unseen_packings"] is False
    blind = Lucky(None, meas, base_project(150), BASE, effects=["interaction_range"], budget=2000,
                  unseen_packings=0, log=lambda s: None).run()
    assert blind.verdict == "effect_missing" and "no hold-out asked" in blind.explanation[0]


def test_base_that_fits_says_so_and_spends_nothing(tmp_path):
    diag = diagnose(twin(tmp_path, BASE, ()))
    assert diag.verdict == "base_fits" and diag.missing_effect is None
    assert diag.dem_runs == 3 * 4          # the baseline only


def test_pair_is_ranked_when_no_single_effect_explains(tmp_path):
    truth = {**BASE, "bond_detection_factor": 1.3, "rolling_strength": 0.4, "rolling_stiffness": 1.0}
    meas = twin(tmp_path, truth, ("interaction_range", "rolling_resistance"))
    diag = diagnose(meas, **ONE_FREE)
    assert diag.verdict == "effect_missing", diag.explanation
    assert set(diag.missing_effect.split(" + ")) == {"interaction_range", "rolling_resistance"}
    # with the modulus free too, 2 + 3 parameters for 4 quantities: that pair is not ranked
    free = diagnose(meas)
    assert not any(c.is_pair and len(c.parameters) > 2 for c in free.ranking), free.explanation
    assert any(c.is_pair for c in free.ranking)         # range + heterogeneity: 2 + 2 parameters


def test_nothing_in_the_catalogue_explains_a_poisson_ratio_far_off(tmp_path):
    diag = diagnose(twin(tmp_path, BASE, (), nu_extra=1.0), effects=("rolling_resistance",))
    assert diag.verdict == "unexplained", diag.explanation
    assert diag.missing_effect is None
    assert "nothing in the catalogue explains it" in diag.explanation[0]


def test_the_budget_stops_gracefully_and_marks_the_diagnosis_incomplete(tmp_path):
    meas = twin(tmp_path, {**BASE, "bond_detection_factor": 1.3}, ("interaction_range",))
    diag = diagnose(meas, budget=60)
    assert not diag.complete and diag.verdict == "undecided" and diag.dem_runs <= 60
    assert "budget" in diag.stopped
    assert any(c.screened_error is not None for c in diag.ranking)    # what was screened is kept
    write_diagnosis(diag, meas, tmp_path / "out")
    data = json.loads((tmp_path / "out" / "diagnosis.json").read_text())
    assert data["complete"] is False and data["verdict"] == "undecided" and data["budget"] == 60
    assert "Incomplete" in (tmp_path / "out" / "report.md").read_text()
    # not even the baseline fits in the budget: still a verdict object, no traceback
    assert diagnose(meas, budget=5).verdict == "undecided"


def test_a_base_the_screen_re_tunes_to_a_fit_says_so(tmp_path):
    # nothing hidden, the base started far off: one trust-region step cannot reach the truth;
    # the screen's projection, with every effect off, can; that base point is confirmed, and
    # the verdict is that the base fits once re-tuned, not that nothing explains the misfit
    meas = twin(tmp_path, {"bond_tensile_strength": 38e6, "contact_modulus": 38e9}, ())
    diag = StandIn(None, meas, base_project(150), BASE, effects=["interaction_range", "rolling_resistance"],
                   budget=2000, confirm=2, confirm_by="screened_optimum", log=lambda s: None).run()
    assert diag.baseline.failing and not diag.reference.failing, diag.explanation
    assert diag.reference_name in ("base re-fitted", "base re-tuned by the screen")
    assert diag.verdict == "base_fits" and diag.missing_effect is None, diag.explanation
    assert "fits once re-tuned" in diag.explanation[0]


def test_a_screened_level_with_a_poisson_ratio_above_one_half_is_not_physical():
    # bonds across gaps at 1.6 gave nu = 1.48 on the granite's UCS prism: that level is dropped
    meas = [SimpleNamespace(key="ucs_p0_poissons_ratio", property="poissons_ratio", value=0.183),
            SimpleNamespace(key="ucs_p0_peak_stress", property="peak_stress", value=125.7e6)]
    assert physical(meas, np.array([(0.40 - 0.183) / 0.183, 0.5]))
    assert not physical(meas, np.array([(1.475 - 0.183) / 0.183, 0.5]))
    assert physical(meas, np.array([np.nan, 0.5]))          # a failed run is judged elsewhere


def test_the_plan_is_said_first_and_shrinks_confirmations_before_the_check(tmp_path):
    meas = twin(tmp_path, {**BASE, "bond_detection_factor": 1.3}, ("interaction_range",))
    said = []
    effects = ["interaction_range", "rolling_resistance", "strength_heterogeneity"]
    full = StandIn(None, meas, base_project(150), BASE, effects=effects, budget=10_000, log=said.append)
    full._state = {"baseline": None}
    need = sum(full.plan().values())
    assert (full.confirm, full.checked, full.check_steps) == (2, 3, 2) and said[0].startswith("diagnosis plan")
    tight = StandIn(None, meas, base_project(150), BASE, effects=effects, budget=need - 1, log=said.append)
    tight._state = {"baseline": None}
    assert sum(tight.plan().values()) <= need - 1
    assert (tight.confirm, tight.checked, tight.check_steps) == (1, 3, 2), said[-1]
    assert "shrunk to fit" in said[-1]


def test_the_plan_prices_a_scaled_confirmation_and_the_base_s_scaled_refit_once(tmp_path):
    """confirm_by 'scaled' runs a re-fit per candidate (start, closed-form scales, one point per
    dimensionless factor and up to three steps) and, once, the base's: the plan must count them."""
    meas = twin(tmp_path, {**BASE, "bond_detection_factor": 1.3}, ("interaction_range",))
    effects = ["interaction_range", "rolling_resistance"]
    kw = dict(effects=effects, budget=10_000, log=lambda s: None)
    plans = {}
    for how in ("screened_optimum", "scaled"):
        d = StandIn(None, meas, base_project(150), BASE, confirm_by=how, **kw)
        d._state = {"baseline": None}
        plans[how] = d.plan()
    tests = len(meas.conditions())
    scaled = StandIn(None, meas, base_project(150), BASE, confirm_by="scaled", **kw)
    scaled._state = {"baseline": None}
    per_candidate = scaled.costs.scaled_points(2) * tests     # rolling resistance: two parameters
    base_refit = scaled.costs.scaled_points(0) * tests + scaled.project.validation_seeds * tests
    extra = plans["scaled"]["confirmations"] - plans["screened_optimum"]["confirmations"]
    assert extra == scaled.confirm * per_candidate + base_refit
    scaled._state["scaled_base_done"] = True             # paid with the first scaled confirmation
    assert scaled._scaled_base_runs() == 0


def test_the_pair_checked_is_made_of_the_two_best_checked_singles(tmp_path):
    truth = {**BASE, "bond_detection_factor": 1.3, "rolling_strength": 0.4, "rolling_stiffness": 1.0}
    meas = twin(tmp_path, truth, ("interaction_range", "rolling_resistance"))
    seen = []

    class Watched(StandIn):
        def pair_to_check(self, singles, pairs):
            seen.append(sum(c.checked_error is not None for c in singles))   # checked before the pair is chosen
            return super().pair_to_check(singles, pairs)

    diag = Watched(None, meas, base_project(150, **ONE_FREE), BASE, effects=["interaction_range",
                   "rolling_resistance", "strength_heterogeneity"], budget=2000, confirm=2, log=lambda s: None).run()
    assert seen and seen[0] >= 2
    singles = sorted([c for c in diag.ranking if not c.is_pair and c.checked_error is not None],
                     key=lambda c: penalised(c.checked_error, 1 + len(c.parameters), 4))
    pairs = [c for c in diag.ranking if c.is_pair and c.checked_error is not None]
    assert len(pairs) == 1 and set(pairs[0].effects) == {c.effects[0] for c in singles[:2]}, diag.explanation


def test_a_short_budget_drops_the_hold_out_before_the_check_s_second_step(tmp_path):
    """A hold-out cannot mend a wrong ranking, the check's tries can: a short budget keeps the
    steps and drops the hold-out first, and the verdict says why it was not run."""
    meas = twin(tmp_path, {**BASE, "bond_detection_factor": 1.3}, ("interaction_range",))
    effects = ["interaction_range", "rolling_resistance"]
    full = StandIn(None, meas, base_project(150), BASE, effects=effects, budget=10_000, confirm=1,
                   log=lambda s: None)
    full._state = {"baseline": None}
    need = sum(full.plan().values())
    said = []
    tight = StandIn(None, meas, base_project(150), BASE, effects=effects, budget=need - 1, confirm=1,
                    log=said.append)
    tight._state = {"baseline": None}
    plan = tight.plan()
    assert tight.check_steps == 2 and not tight.holding_out and plan["unseen packings"] == 0
    assert "no hold-out" in said[0]
    # the verdict then says why the named effect was not run on unseen packings
    # (the stand-in's checks cost more than the plan's points, so it runs with room to spare)
    dropped = StandIn(None, meas, base_project(150), BASE, effects=effects, budget=10_000, confirm=1,
                      log=lambda s: None)
    dropped.holding_out = False
    diag = dropped.run()
    assert diag.verdict == "effect_missing" and "the budget plan dropped it" in diag.explanation[0]
    assert all(c.unseen_comparison is None for c in diag.ranking)


def test_the_hold_out_packings_come_after_every_packing_an_earlier_step_used(tmp_path):
    meas = twin(tmp_path, {**BASE, "bond_detection_factor": 1.3}, ("interaction_range",))
    d = StandIn(None, meas, base_project(150), BASE, effects=["interaction_range"], log=lambda s: None)
    assert d.unseen_seeds == [4, 5]                          # after validation packings 1-3
    later = StandIn(None, meas, base_project(150), BASE, effects=["interaction_range"], unseen_after=7,
                    log=lambda s: None)
    assert later.unseen_seeds == [8, 9]                      # e.g. a base calibration's extra seeds up to 7


DEFAULT_PATH_CSV = """test,confining_pressure_MPa,property,value,unit,std
ucs,0,peak_stress,66.4,MPa,4.8
ucs,0,youngs_modulus,11.6,GPa,0.37
ucs,0,poissons_ratio,0.177,-,0.031
direct_tension,0,tensile_strength,14.7,MPa,0.43
triaxial_compression,5,peak_stress,73.6,MPa,2.0
triaxial_compression,10,peak_stress,92.0,MPa,2.1
triaxial_compression,20,peak_stress,129.3,MPa,2.5
"""


def test_the_default_budget_keeps_the_default_path_s_full_effort_after_a_base_that_stops_early(tmp_path):
    """The default path's shape (UCS, E, nu, direct tension, triaxials at 5/10/20 MPa; five free
    base parameters; the whole catalogue) after a base calibration that stopped out of reach at
    100 runs, as on the 500-sphere twins of sessions 16 and 18: the default budget leaves three
    candidates checked with two tries and the hold-out.  The old default, 540, left two checked
    with one try and no hold-out once the check differenced on both of its packings."""
    from yadecal.cli.diagnose import DEFAULT_BUDGET
    (tmp_path / "m.csv").write_text(DEFAULT_PATH_CSV)
    meas = load_measurements(tmp_path / "m.csv")
    free = {"bond_tensile_strength": (38e6, 151e6), "bond_shear_strength": (38e6, 151e6),
            "contact_modulus": (24e9, 121e9), "stiffness_ratio": (1.0, 6.0), "friction_angle": (10.0, 50.0)}
    project = base_project(500, free=free, fixed={}, tied={}, model="cohfrict", validation_seeds=3)
    point = {k: 0.5 * (lo + hi) for k, (lo, hi) in free.items()}
    effort = {}
    for budget in (540, DEFAULT_BUDGET):
        d = Diagnoser(None, meas, project, point, budget=budget - 100, log=lambda s: None)
        d._state = {"baseline": None}
        d.plan()
        effort[budget] = (d.checked, d.check_steps, d.holding_out)
    assert effort[DEFAULT_BUDGET] == (3, 2, True)
    assert effort[540] == (2, 1, False)
