"""`yadecal diagnose` stopped by Ctrl-C, SIGTERM or its budget writes diagnosis.json marked
incomplete, names the phases left undone and exits non-zero with one sentence, never a
traceback.  No engine: the analytic stand-in rock of test_effects_verdicts.py replaces the
DEM; an interrupt is raised from inside its "runs" as the lab raises it
(``lab.cluster.BatchInterrupted`` after a batch it stopped, or a real SIGTERM to this
process between batches).  That a stopped batch keeps its finished runs in the store is
tested on the lab itself (tests/test_reliability.py, interrupts)."""
import json
import os
import signal

import pytest
from click.testing import CliRunner

from test_effects_verdicts import BASE, StandIn, twin
from yadecal.cli.main import main
from yadecal.diagnosis import diagnose as diagnose_module
from yadecal.diagnosis.diagnose import left_undone
from yadecal.diagnosis.report import write_diagnosis
from yadecal.diagnosis.twin import base_project
from yadecal.lab.cluster import BatchInterrupted

EFFECTS = ["interaction_range", "rolling_resistance", "strength_heterogeneity"]


class StoppedAt(StandIn):
    """The stand-in, stopped by ``how`` at the first batch whose name starts with ``at``."""
    at, how = "screen: rolling", "batch"

    def _rel(self, project, points, desc, seed=None):
        self.doing = desc
        if desc.startswith(self.at):
            if self.how == "sigterm":                       # between batches: the CLI's handler
                os.kill(os.getpid(), signal.SIGTERM)
            raise BatchInterrupted("interrupted: 1 of 4 runs finished and are in the store, 1 running "
                                   "engine(s) stopped and recorded as interrupted, 2 queued run(s) cancelled",
                                   done=1, stopped=1, cancelled=2)
        return super()._rel(project, points, desc, seed)


def hidden_range(tmp_path):
    return twin(tmp_path, {**BASE, "bond_detection_factor": 1.3}, ("interaction_range",))


def test_an_interrupted_diagnosis_is_written_incomplete_with_what_was_left(tmp_path):
    meas = hidden_range(tmp_path)
    diag = StoppedAt(None, meas, base_project(150), BASE, effects=EFFECTS, budget=2000, log=lambda s: None).run()
    assert not diag.complete and diag.interrupted and diag.verdict == "undecided"
    assert diag.stopped.startswith("interrupted during 'screen: rolling_resistance'") and "run store" in diag.stopped
    assert diag.left_undone[0] == "screen" and diag.left_undone[-2:] == ["confirmations", "unseen packings"]
    assert "baseline" not in diag.left_undone                   # done before the interrupt
    assert diag.baseline is not None and diag.dem_runs > 0      # what ran before is kept
    write_diagnosis(diag, meas, tmp_path / "d")
    data = json.loads((tmp_path / "d" / "diagnosis.json").read_text())
    assert data["complete"] is False and data["interrupted"] is True and data["left_undone"] == diag.left_undone
    assert data["baseline_error"] == pytest.approx(diag.baseline.error) and data["plan"]["screen"] > 0
    report = (tmp_path / "d" / "report.md").read_text()
    assert "**Incomplete:** interrupted during" in report and "Not done: screen" in report


def test_left_undone_follows_the_plan():
    plan = {"baseline": 21, "base re-fit (Jacobian, step)": 56, "screen": 126, "check": 0,
            "re-tuned base on the validation packings": 42, "confirmations": 112, "unseen packings": 42}
    assert left_undone(plan, "check grain_shape: step") == ["check", "re-tuned base on the validation packings",
                                                            "confirmations", "unseen packings"]
    assert left_undone(plan, "re-fit the base") == ["base re-fit (Jacobian, step)", "screen",
                                                    "re-tuned base on the validation packings", "confirmations",
                                                    "unseen packings"]
    assert left_undone(plan, "control: grain_shape switched off") == ["confirmations", "unseen packings"]
    assert left_undone(plan, "unseen packings: interaction_range") == ["unseen packings"]
    assert left_undone(plan, None) == [p for p, r in plan.items() if r]


@pytest.fixture
def stand_in_cli(tmp_path, monkeypatch):
    """`yadecal diagnose --calibration C` with the stand-in for the Diagnoser and a base
    calibration that is the stand-in's own base (no file is read, no run)."""
    meas_path = tmp_path / "m.csv"
    hidden_range(tmp_path)
    cal = tmp_path / "calibration.json"
    cal.write_text("{}")
    monkeypatch.setattr("yadecal.cli.diagnose._load_calibration",
                        lambda path: {"project": base_project(150), "factors": dict(BASE)})

    def invoke(cls, *extra):
        monkeypatch.setattr(diagnose_module, "Diagnoser", cls)
        return CliRunner().invoke(main, ["diagnose", "--measurements", str(meas_path), "--calibration", str(cal),
                                         "--effects", ",".join(EFFECTS), "--store", str(tmp_path / "store"),
                                         "--out", str(tmp_path / "d"), "--quiet", *extra])
    return invoke, tmp_path / "d"


def test_the_hold_out_comes_after_every_packing_the_given_calibration_used(stand_in_cli, monkeypatch):
    invoke, out = stand_in_cli
    monkeypatch.setattr("yadecal.cli.diagnose._load_calibration",
                        lambda path: {"project": base_project(150), "factors": dict(BASE),
                                      "packings_used": [1, 2, 3, 4, 5, 9]})
    seen = {}

    class Recorded(StandIn):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            seen["unseen"] = list(self.unseen_seeds)
    r = invoke(Recorded, "--budget", "40")
    assert "Traceback" not in r.output, r.output
    assert seen["unseen"] == [10, 11]            # not 4-5, the seeds after the validation packings
    monkeypatch.setattr("yadecal.cli.diagnose._load_calibration",
                        lambda path: {"project": base_project(150), "factors": dict(BASE), "packings_used": "9"})
    seen.clear()
    r = invoke(Recorded)
    assert r.exit_code == 2 and "packings_used must be a list of packing numbers" in r.output, r.output
    assert not seen                              # refused before the diagnosis began


@pytest.mark.parametrize("how", ["batch", "sigterm"])
def test_the_command_writes_and_exits_130_on_an_interrupt(stand_in_cli, how):
    invoke, out = stand_in_cli
    cls = type("Stopped", (StoppedAt,), {"how": how, "at": "check"})
    r = invoke(cls)
    assert r.exit_code == 130 and "Traceback" not in r.output, r.output
    assert "interrupted during 'check" in r.output and "marked incomplete" in r.output
    data = json.loads((out / "diagnosis.json").read_text())
    assert data["complete"] is False and data["interrupted"] is True
    assert data["left_undone"][0] == "check" and data["ranking"]          # the screen's results are kept
    if how == "sigterm":
        assert "SIGTERM" in data["stopped"]
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL              # the command's handler is gone


def test_the_command_exits_1_when_the_budget_stops_it(stand_in_cli):
    invoke, out = stand_in_cli
    r = invoke(StandIn, "--budget", "40")
    assert r.exit_code == 1 and "Traceback" not in r.output, r.output
    assert "the diagnosis stopped early (stopped by the budget of 40 new DEM runs" in r.output
    data = json.loads((out / "diagnosis.json").read_text())
    assert data["complete"] is False and data["interrupted"] is False and data["left_undone"]


def test_an_interrupt_during_the_base_calibration_is_written(tmp_path, monkeypatch):
    hidden_range(tmp_path)

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt
    monkeypatch.setattr("yadecal.cli.calibrate.plan_and_build", interrupted)
    r = CliRunner().invoke(main, ["diagnose", "--measurements", str(tmp_path / "m.csv"), "--store",
                                  str(tmp_path / "store"), "--out", str(tmp_path / "d"), "--quiet"])
    assert r.exit_code == 130 and "Traceback" not in r.output, r.output
    data = json.loads((tmp_path / "d" / "diagnosis.json").read_text())
    assert data["interrupted"] is True and data["verdict"] == "undecided"
    assert data["left_undone"][0].startswith("base calibration") and data["base_calibration"]["interrupted"]
