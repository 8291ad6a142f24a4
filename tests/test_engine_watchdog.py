"""The YADE runner's watchdog: a hung process (no CPU used) is killed long before the
timeout and reported as stalled; a busy one runs on until its timeout.  A stand-in scene,
run by this Python through the runner's own start-up (scenes/boot.py), plays YADE, so this
needs no engine."""
import sys

import pytest

from yadecal.lab.engines import yade
from yadecal.lab.engines.yade import YadeEngine


@pytest.fixture(autouse=True)
def quick_polls(monkeypatch):
    """Poll every second instead of every 5 s: the same rule, judged sooner (the windows below
    still span several polls)."""
    monkeypatch.setattr(yade, "POLL_S", 1.0)


def fake_scene(tmp_path, body: str):
    (tmp_path / "scene.py").write_text(body + "\n")
    return tmp_path / "scene.py"


def test_a_hung_run_is_killed_as_stalled(tmp_path):
    eng = YadeEngine(python=sys.executable, stall_s=3.0, timeout=100.0)
    out = eng.run_script(fake_scene(tmp_path, "import time; time.sleep(120)"), tmp_path / "run.json", tmp_path)
    assert out.stalled and not out.timed_out and out.returncode is None
    assert out.wall_time_s < 15


def test_a_busy_run_is_not_stalled_but_times_out(tmp_path):
    eng = YadeEngine(python=sys.executable, stall_s=3.0, timeout=8.0)     # > 2 stall windows busy
    out = eng.run_script(fake_scene(tmp_path, "while True: pass"), tmp_path / "run.json", tmp_path)
    assert out.timed_out and not out.stalled
