"""The YADE runner's watchdog: a hung process (no CPU used) is killed long before the
timeout and reported as stalled; a busy one runs on until its timeout.  A stand-in
executable plays YADE, so this needs no engine."""
import stat
import sys

from yadecal.lab.engines.yade import YadeEngine


def fake_engine(tmp_path, body: str, **kw) -> YadeEngine:
    exe = tmp_path / "fake-yade"
    exe.write_text(f"#!{sys.executable}\n{body}\n")
    exe.chmod(exe.stat().st_mode | stat.S_IEXEC)
    return YadeEngine(executable=str(exe), **kw)


def test_a_hung_run_is_killed_as_stalled(tmp_path):
    eng = fake_engine(tmp_path, "import time; time.sleep(120)", stall_s=6.0, timeout=100.0)
    out = eng.run_script(tmp_path / "scene.py", tmp_path / "run.json", tmp_path)
    assert out.stalled and not out.timed_out and out.returncode is None
    assert out.wall_time_s < 30


def test_a_busy_run_is_not_stalled_but_times_out(tmp_path):
    eng = fake_engine(tmp_path, "while True: pass", stall_s=6.0, timeout=12.0)
    out = eng.run_script(tmp_path / "scene.py", tmp_path / "run.json", tmp_path)
    assert out.timed_out and not out.stalled
