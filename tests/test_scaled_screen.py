"""The scaled screen of the diagnosis (confirm_by 'scaled'), without DEM: each screened level's
runs are rescaled in closed form before the projection, and a pair is projected from its two
single screens with the changes added in log space.

The stand-in rock obeys the scaling law exactly (stresses = bond strength x a function of the
confinement over the bond strength; moduli = contact modulus x a function of the
dimensionless factors) and carries two effects that multiply its strengths and moduli, as
bonds across gaps and clumped grains do in YADE: interaction_range raises UCS/T and E (E x2.2
at a factor 1.4), grain_shape raises the friction and the UCS and softens the packing.  The
'granite' hides both; the base starts with its bond strength ~5x too high and its UCS ~10x
too low, as the real granite's base does (docs/diagnosis.md)."""
import math
from types import SimpleNamespace

import numpy as np
import pytest

from yadecal.calibration.calibrate import BudgetExhausted, simulated_value
from yadecal.calibration.measurements import load_measurements
from yadecal.calibration.project import load_project
from yadecal.diagnosis.compare import compare
from yadecal.diagnosis.diagnose import Diagnoser
from yadecal.diagnosis.scaled_refit import LevelResponse, combined_runs, relative_residuals
from pathlib import Path

PROJECT = Path(__file__).resolve().parent.parent / "workflows" / "granite" / "project_500.yaml"
CONDITIONS = [("ucs", 0.0, None), ("triaxial_compression", 10e6, None), ("triaxial_compression", 17.5e6, None),
              ("triaxial_compression", 25e6, None), ("brazilian", 0.0, None)]
BASE = {"bond_tensile_strength": 24e6, "bond_shear_strength": 240e6, "contact_modulus": 290e9, "friction_angle": 30.0}
TRUTH = {"bond_tensile_strength": 5e6, "bond_shear_strength": 50e6, "contact_modulus": 80e9, "friction_angle": 30.0,
         "bond_detection_factor": 1.4, "clump_aspect": 1.8}


def rock(p: dict, effects, seed: int = 1) -> dict:
    """{condition: run} of the stand-in at parameters p with the effects of ``effects`` on."""
    s, M = p["bond_tensile_strength"], p["contact_modulus"]
    ratio, phi, kr = p["bond_shear_strength"] / s, p["friction_angle"], p.get("stiffness_ratio", 2.0)
    f = p.get("bond_detection_factor", 1.0) if "interaction_range" in effects else 1.0
    a = p.get("clump_aspect", 1.0) if "grain_shape" in effects else 1.0
    noise = 1 + 0.01 * math.sin(7.3 * seed)
    ucs = (1.0 + 0.05 * ratio) * math.exp(4.0 * (f - 1)) * (1 + 1.0 * (a - 1))       # UCS / s
    slope = (1.5 + 0.03 * phi) * (1 + 1.2 * (a - 1)) * (1 + 1.0 * (f - 1))
    out = {}
    for c in CONDITIONS:
        x = c[1] / s
        props = {"confining_pressure": c[1]} if c[0] == "triaxial_compression" else {}
        if c[0] == "brazilian":
            props["tensile_strength"] = s * (1 + 0.01 * phi) * (1 + 0.5 * (f - 1)) * noise
        else:
            props["peak_stress"] = s * (ucs + slope * x - 0.02 * x ** 2) * noise
            props["youngs_modulus"] = M * (0.3 + 0.05 * kr) * math.exp(2.0 * (f - 1)) * (1 - 0.2 * (a - 1)) / noise
            props["poissons_ratio"] = (0.05 + 0.07 * kr) * (1 - 0.3 * (f - 1)) * (1 + 0.2 * (a - 1)) * noise
        out[c] = SimpleNamespace(ok=True, properties=props)
    return out


class StandIn(Diagnoser):
    """The Diagnoser with its DEM entry points replaced by the stand-in rock (5 runs a point)."""
    rock = staticmethod(rock)

    def _count(self, n, desc):
        if n > self.budget - self.dem_runs:
            raise BudgetExhausted(f"{desc} needs {n} new DEM runs, {self.budget - self.dem_runs} left in the budget")
        self.dem_runs += n

    def _runs(self, project, points, desc, seed=None):
        self._count(len(CONDITIONS) * len(points), desc)
        return [self.rock(p, project.effects, self.seed if seed is None else seed) for p in points]

    def _rel(self, project, points, desc, seed=None):
        return [relative_residuals(self.measurements, runs) for runs in self._runs(project, points, desc, seed)]

    def model_comparison(self, project, factors, desc, seeds=None):
        seeds = seeds or [self.seed + j for j in range(project.validation_seeds)]
        self._count(len(CONDITIONS) * len(seeds), desc)
        vals = [{m.key: simulated_value(m, self.rock(factors, project.effects, s)) for m in self.measurements}
                for s in seeds]
        keys = [m.key for m in self.measurements]
        return compare(self.measurements, {k: float(np.mean([v[k] for v in vals])) for k in keys},
                       {k: float(np.std([v[k] for v in vals], ddof=1)) for k in keys})


@pytest.fixture
def stand_in_granite(tmp_path):
    return granite_data(tmp_path)


def granite_data(tmp_path):
    """The stand-in's own 'granite': both effects hidden, seeds 101-103, 3 % std."""
    keys = {"youngs_modulus": ("ucs", "0", "GPa", 1e9), "poissons_ratio": ("ucs", "0", "-", 1.0),
            "peak_stress": ("ucs", "0", "MPa", 1e6), "cohesion": ("triaxial_compression", "10-25", "MPa", 1e6),
            "friction_angle": ("triaxial_compression", "10-25", "deg", 1.0),
            "tensile_strength": ("brazilian", "0", "MPa", 1e6)}
    rows = ["rock,source,test,confining_pressure_MPa,property,value,unit,std"]
    for prop, (test, p, unit, f) in keys.items():
        rows.append(f"g,x,{test},{p},{prop},0.2,{unit},0.01")     # placeholders
    path = tmp_path / "shape.csv"
    path.write_text("\n".join(rows) + "\n")
    shape = load_measurements(path)
    values = {m.property: np.mean([simulated_value(m, rock(TRUTH, ("interaction_range", "grain_shape"), s))
                                   for s in (101, 102, 103)]) for m in shape}
    rows = rows[:1] + [f"g,x,{test},{p},{prop},{values[prop] / f:.6g},{unit},{0.03 * abs(values[prop]) / f:.3g}"
                       for prop, (test, p, unit, f) in keys.items()]
    path.write_text("\n".join(rows) + "\n")
    return load_measurements(path)


def diagnoser(meas, confirm_by, budget=3000):
    return StandIn(None, meas, load_project(PROJECT), BASE, effects=["interaction_range", "grain_shape"],
                   budget=budget, confirm=1, confirm_by=confirm_by, progress=False, log=lambda s: None)


def test_pair_changes_add_in_log_space_and_reproduce_a_multiplicative_model():
    """Two effects that multiply a property: the pair from the two single screens is the model
    with both on (the E of the stand-in is a product of the two effects' factors)."""
    base = dict(BASE)
    lv = [0.0, 1 / 3, 2 / 3, 1.0]
    range_ = LevelResponse(lv, [rock({**base, "bond_detection_factor": 1 + 0.6 * t}, ("interaction_range",)) for t in lv])
    shape = LevelResponse(lv, [rock({**base, "clump_aspect": 1 + 0.9 * t}, ("grain_shape",)) for t in lv])
    got = combined_runs([range_, shape], [2 / 3, 1.0])
    want = rock({**base, "bond_detection_factor": 1.4, "clump_aspect": 1.9}, ("interaction_range", "grain_shape"))
    ucs = ("ucs", 0.0, None)
    assert got[ucs].properties["youngs_modulus"] == pytest.approx(want[ucs].properties["youngs_modulus"], rel=1e-6)
    assert got[ucs].properties["poissons_ratio"] == pytest.approx(want[ucs].properties["poissons_ratio"], rel=1e-6)
    assert got[ucs].properties["peak_stress"] == pytest.approx(want[ucs].properties["peak_stress"], rel=0.05)
    mid = combined_runs([range_], [0.5])            # between levels: the monotone cubic through them
    e = [r[ucs].properties["youngs_modulus"] for r in (range_.base, rock({**base, "bond_detection_factor": 1.4},
                                                                           ("interaction_range",)))]
    assert e[0] < mid[ucs].properties["youngs_modulus"] < e[1]
    assert got[("triaxial_compression", 10e6, None)].properties["confining_pressure"] == 10e6


def test_the_scaled_screen_projects_the_pair_on_where_the_linear_one_leaves_it_off(stand_in_granite):
    """The screen around the same base: the linear projection r + J du + g(theta) cannot lower the
    strengths 5x and switches interaction range off in the pair; the scaled screen keeps both
    on, with the bond strength scaled down in closed form, and projects the pair the best."""
    found = {}
    for how in ("refit", "scaled"):
        d = diagnoser(stand_in_granite, how)
        d._state = {"baseline": None, "reference": None, "reference_name": "base as given", "cands": [],
                    "base_refit": None}
        names = list(d.project.free)
        r = d._rel(d.project, [BASE], "base")[0]
        J = d._jacobian(d.project, BASE, names, r, "J")
        singles = d.screen(BASE, r, J, set())
        pair = d.pair_candidates(singles, BASE, r, J)[0]
        found[how] = (singles, pair)
    lin_singles, lin_pair = found["refit"]
    singles, pair = found["scaled"]
    assert not Diagnoser._on(lin_pair), lin_pair.evidence     # the linear projection: one effect off
    assert Diagnoser._on(pair), pair.evidence                  # the scaled one: both on
    assert pair.screened_error < min(c.screened_error for c in singles) < 0.5
    assert pair.screened_error < 0.5 * lin_pair.screened_error
    # the closed-form scales took the bond strength below the project's box (10-150 MPa)
    assert pair.screened_point["bond_tensile_strength"] < 10e6
    # (the effects' levels are not recovered: the projection trades them against the base's
    # freed factors - friction, sigma_s/sigma_t, kn/ks - within the trust region; the check and
    # the scaled re-fit run from there)
    assert "closed form" in " ".join(singles[0].evidence)


def test_the_scaled_diagnosis_names_the_pair_by_its_own_path(stand_in_granite):
    """No start given: screen, scaled check, the pair confirmed first because its checked score
    beats the singles', re-fitted by the scaled method; the verdict names the pair."""
    d = diagnoser(stand_in_granite, "scaled")
    diag = d.run()
    assert diag.verdict == "effect_missing" and diag.missing_effect == "interaction_range + grain_shape", \
        diag.explanation
    pair = next(c for c in diag.ranking if c.is_pair)
    assert pair.checked_error is not None and pair.confirmed_error <= 0.5 * diag.reference_error
    assert "scales in closed form" in " ".join(pair.evidence)
    assert diag.dem_runs <= d.budget


def test_a_pair_run_together_corrects_the_added_singles_by_its_interaction():
    """Two effects that do more together than the product of what each does alone (here the
    modulus gains exp(3 (f - 1)(a - 1)) more): the added singles miss it; with the pair run
    together along the diagonal of the single screens, the interaction is exact on the diagonal
    and the cross term x_a x_b carries it off the diagonal."""
    def both(p, effects):
        runs = rock(p, effects)
        f, a = p.get("bond_detection_factor", 1.0), p.get("clump_aspect", 1.0)
        for r in runs.values():
            if "youngs_modulus" in r.properties:
                r.properties["youngs_modulus"] *= math.exp(3.0 * (f - 1) * (a - 1))
        return runs

    lv = [0.0, 1 / 3, 2 / 3, 1.0]
    pair = ("interaction_range", "grain_shape")
    range_ = LevelResponse(lv, [both({**BASE, "bond_detection_factor": 1 + 0.6 * t}, pair) for t in lv])
    shape = LevelResponse(lv, [both({**BASE, "clump_aspect": 1 + 0.9 * t}, pair) for t in lv])
    together = LevelResponse(lv, [both({**BASE, "bond_detection_factor": 1 + 0.6 * t, "clump_aspect": 1 + 0.9 * t},
                                       pair) for t in lv])
    ucs = ("ucs", 0.0, None)
    for x_range, x_shape in ((2 / 3, 2 / 3), (1.0, 1.0), (1.0, 0.5), (0.5, 1.0)):
        want = both({**BASE, "bond_detection_factor": 1 + 0.6 * x_range, "clump_aspect": 1 + 0.9 * x_shape}, pair)
        added = combined_runs([range_, shape], [x_range, x_shape])[ucs].properties["youngs_modulus"]
        got = combined_runs([range_, shape], [x_range, x_shape], together)[ucs].properties["youngs_modulus"]
        e = want[ucs].properties["youngs_modulus"]
        assert abs(added / e - 1) > 0.1                   # the added singles miss the interaction
        assert got == pytest.approx(e, rel=0.02 if x_range == x_shape else 0.06), (x_range, x_shape)
    off = combined_runs([range_, shape], [1.0, 0.0], together)[ucs].properties["youngs_modulus"]
    alone = both({**BASE, "bond_detection_factor": 1.6}, pair)[ucs].properties["youngs_modulus"]
    assert off == pytest.approx(alone, rel=1e-9)          # one effect off: no interaction


# ------------------------------------------------------------------------------------------
# The base's dimensionless factors freed in the scaled screen
# ------------------------------------------------------------------------------------------
def frictional_rock(p: dict, effects, seed: int = 1) -> dict:
    """A stand-in whose measured friction angle comes from the inter-particle friction and the
    clumps only: interaction_range raises UCS/T alone (exp(3 (f - 1))), grain_shape raises the
    UCS, the slope of the peaks and - its side effect - the Poisson's ratio.  Its 'granite' hides
    interaction range at 1.3 with a friction of 22 deg, the base sits at 10 deg."""
    s, M, phi = p["bond_tensile_strength"], p["contact_modulus"], p["friction_angle"]
    f = p.get("bond_detection_factor", 1.0) if "interaction_range" in effects else 1.0
    a = p.get("clump_aspect", 1.0) if "grain_shape" in effects else 1.0
    noise = 1 + 0.01 * math.sin(7.3 * seed)
    ucs = 2.0 * math.exp(3.0 * (f - 1)) * (1 + 1.5 * (a - 1))          # UCS / s
    slope = (1.5 + 0.05 * phi) * (1 + 0.5 * (a - 1))
    out = {}
    for c in CONDITIONS:
        props = {"confining_pressure": c[1]} if c[0] == "triaxial_compression" else {}
        if c[0] == "brazilian":
            props["tensile_strength"] = s * noise
        else:
            props["peak_stress"] = s * (ucs + slope * c[1] / s) * noise
            props["youngs_modulus"] = M * 0.4 / noise
            props["poissons_ratio"] = 0.2 * (1 + 0.25 * (a - 1)) * noise
        out[c] = SimpleNamespace(ok=True, properties=props)
    return out


class FrictionalStandIn(StandIn):
    """The Diagnoser on the frictional stand-in (screen packing and validation packings)."""
    rock = staticmethod(frictional_rock)


def frictional_granite(tmp_path):
    """The frictional stand-in's 'granite' (seeds 101-102, 3 % std), through the CSV loader."""
    truth = {"bond_tensile_strength": 8e6, "bond_shear_strength": 80e6, "contact_modulus": 100e9,
             "friction_angle": 22.0, "bond_detection_factor": 1.3}
    keys = {"youngs_modulus": ("ucs", "0", "GPa", 1e9), "poissons_ratio": ("ucs", "0", "-", 1.0),
            "peak_stress": ("ucs", "0", "MPa", 1e6), "cohesion": ("triaxial_compression", "10-25", "MPa", 1e6),
            "friction_angle": ("triaxial_compression", "10-25", "deg", 1.0),
            "tensile_strength": ("brazilian", "0", "MPa", 1e6)}
    rows = ["rock,source,test,confining_pressure_MPa,property,value,unit,std"]
    path = tmp_path / "frictional.csv"
    path.write_text("\n".join(rows + [f"g,x,{t},{p},{prop},0.2,{u},0.01" for prop, (t, p, u, f) in keys.items()]) + "\n")
    shape = load_measurements(path)
    values = {m.property: np.mean([simulated_value(m, frictional_rock(truth, ("interaction_range",), s))
                                   for s in (101, 102)]) for m in shape}
    path.write_text("\n".join(rows + [f"g,x,{t},{p},{prop},{values[prop] / f:.6g},{u},{0.03 * abs(values[prop]) / f:.3g}"
                                      for prop, (t, p, u, f) in keys.items()]) + "\n")
    return load_measurements(path)


def frictional_screen(meas, hold=()):
    base = {"bond_tensile_strength": 24e6, "bond_shear_strength": 240e6, "contact_modulus": 290e9,
            "friction_angle": 10.0}
    d = FrictionalStandIn(None, meas, load_project(PROJECT), base, effects=["interaction_range", "grain_shape"],
                          budget=3000, confirm=1, confirm_by="scaled", progress=False, log=lambda s: None,
                          hold_factors=hold)
    d._state = {"baseline": None, "reference": None, "reference_name": "base as given", "cands": [],
                "base_refit": None}
    r = d._rel(d.project, [base], "base")[0]
    J = d._jacobian(d.project, base, list(d.project.free), r, "J")
    singles = sorted(d.screen(base, r, J, set()), key=lambda c: c.screened_error)
    return d, singles


def test_an_effect_that_needs_the_friction_moved_ranks_first_only_with_the_factor_free(tmp_path):
    """interaction_range explains the frictional granite only with the friction raised from 10
    to ~22 deg; with the friction held at the base's the screen prefers grain_shape, which
    steepens the envelope itself (at the price of its Poisson's ratio)."""
    meas = frictional_granite(tmp_path)
    d, free = frictional_screen(meas)
    held_d, held = frictional_screen(meas, hold=("friction_angle",))
    assert [c.effect for c in free][0] == "interaction_range", [(c.effect, c.screened_error) for c in free]
    assert [c.effect for c in held][0] == "grain_shape", [(c.effect, c.screened_error) for c in held]
    best = free[0]
    assert best.screened_error < 0.05 < held[1].screened_error
    # the factors the projection chose, in field units, and the point to check carries them
    assert set(best.projected_factors) == {"friction_angle", "bond_strength_ratio", "stiffness_ratio"}
    assert 14.0 < best.projected_factors["friction_angle"] <= 24.0 + 1e-9      # within the trust region
    assert best.screened_point["friction_angle"] == pytest.approx(best.projected_factors["friction_angle"])
    assert "friction_angle" not in held[0].projected_factors
    assert held[0].screened_point["friction_angle"] == 10.0
    assert "friction" in " ".join(best.evidence) and "°" in " ".join(best.evidence)
    # the base's finite differences: one point per factor, said in the plan's screen phase
    assert d.screener.factor_points() == 3 and held_d.screener.factor_points() == 2
    # run at that point and re-tuned by its closed-form scales, the stand-in agrees with the projection
    point, r = d.screener.check(best, d._state["screen_base"], np.zeros(len(meas)))
    assert point["friction_angle"] == pytest.approx(best.projected_factors["friction_angle"])
    assert best.checked_error < 0.1
    assert best.to_json()["projected_factors"]["friction_angle"] == pytest.approx(point["friction_angle"])


def test_factor_steps_point_inside_and_the_trust_region_stays_in_the_range():
    from yadecal.diagnosis.scaled_refit import Factors
    assert Factors.centre_signs([0.0, 0.49, 0.5, 0.95]) == [1.0, 1.0, -1.0, -1.0]
    lb, ub = Factors.trust_bounds(np.array([0.0, 0.5, 0.9]), 0.35, held=[False, False, True])
    assert lb.tolist() == [0.0, -0.35, 0.0] and ub[:2].tolist() == [0.35, 0.35] and ub[2] == 0.0


def test_the_report_shows_the_factors_each_projection_chose(tmp_path):
    """The whole scaled diagnosis on the frictional granite, written: the ranking table has the
    base factors each candidate's projection chose (° and ratios) and diagnosis.json holds them,
    with the base's own projection."""
    import json
    from yadecal.diagnosis.report import write_diagnosis
    meas = frictional_granite(tmp_path)
    base = {"bond_tensile_strength": 24e6, "bond_shear_strength": 240e6, "contact_modulus": 290e9,
            "friction_angle": 10.0}
    d = FrictionalStandIn(None, meas, load_project(PROJECT), base, effects=["interaction_range", "grain_shape"],
                          budget=3000, confirm=1, confirm_by="scaled", progress=False, log=lambda s: None)
    diag = d.run()
    write_diagnosis(diag, meas, tmp_path / "out")
    data = json.loads((tmp_path / "out" / "diagnosis.json").read_text())
    rng = next(c for c in data["ranking"] if c["effect"] == "interaction_range")
    assert rng["projected_factors"]["friction_angle"] > 14.0
    assert set(data["base_projection"]["factors"]) == {"friction_angle", "bond_strength_ratio", "stiffness_ratio"}
    md = (tmp_path / "out" / "report.md").read_text()
    row = next(line for line in md.splitlines() if line.startswith("| interaction_range |"))
    assert "friction" in row and "°" in row and "σs/σt" in row and "kn/ks" in row
    assert "| base re-tuned alone (screen) |" in md
    assert diag.missing_effect == "interaction_range", diag.explanation
