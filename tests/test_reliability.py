"""Fault injection: failures that heal, interrupts that stop, claims on runs in flight, stores
that refuse with one sentence (README, "Reliability").

Where the point is the orchestration a stand-in executable plays YADE (``stub-yade`` below,
as in test_engine_watchdog.py): it writes a packing for the packing scene and, for a lab run,
does what the run's seed asks (``STUB_MODES``: ok, sleep, nan, disk full, crash, killed).
Every call is logged (pid, start, end) so that a test can count how often a run was computed
and check that no engine process outlived an interrupt.  The last tests interrupt and kill
real YADE runs.
"""
from __future__ import annotations

import json
import os
import signal
import sqlite3
import stat
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from click.testing import CliRunner

from yadecal.cli.main import main
from yadecal.lab.cluster import BatchInterrupted
from yadecal.lab.engines.yade import YadeEngine
from yadecal.lab.laboratory import Laboratory
from yadecal.lab.specimen import Specimen
from yadecal.lab.store import RunStore, StoreError, classify

ROOT = Path(__file__).resolve().parents[1]
SPEC = Specimen(n_particles=20)

STUB = r'''
import json, os, signal, subprocess, sys, time
if "--version" in sys.argv:
    print("Yade version: stub-1"); sys.exit(0)
script, params = sys.argv[-2], sys.argv[-1]
p = json.load(open(params))
log = os.environ["STUB_LOG"]
if "out" in p and "box" in p:                     # the packing scene: a few spheres in the box
    with open(log, "a") as f:
        f.write(json.dumps({"event": "pack", "pid": os.getpid(), "t": time.time()}) + "\n")
    time.sleep(float(os.environ.get("STUB_PACK_SLEEP", "0")))
    lo, hi = [0.0, 0.0, 0.0], p["box"]
    spheres = [[hi[0] * (i + 0.5) / 4, hi[1] * 0.5, hi[2] * 0.5, 0.001] for i in range(4)]
    json.dump({"box_min": lo, "box_max": list(hi), "spheres": spheres, "porosity": 0.4,
               "compaction_friction_deg": 0.0, "compaction_converged": True}, open(p["out"], "w"))
    sys.exit(0)
seed = str(p["numerics"]["seed"])
mode = json.loads(os.environ.get("STUB_MODES", "{}")).get(seed, "ok")
child = subprocess.Popen(["sleep", "300"])        # a grandchild: an interrupt must stop it too
with open(log, "a") as f:
    f.write(json.dumps({"event": "start", "seed": seed, "mode": mode, "pid": os.getpid(),
                        "child": child.pid, "t": time.time()}) + "\n")
out = p["out_dir"]
def result(status, props, message=""):
    json.dump({"status": status, "message": message, "properties": props, "n_particles": 4,
               "n_bonds": 3, "mean_radius": 0.001, "timestep": 1e-7, "steps": 10,
               "dem_time_s": 0.1}, open(os.path.join(out, "result.json"), "w"))
kind, _, arg = mode.partition(":")
if kind == "sleep":
    time.sleep(float(arg))
if kind == "nan":
    result("failed", {}, "FloatingPointError: non-finite value in the recorded curve")
elif kind == "diskfull":
    with open("/dev/full", "w") as f:             # a real ENOSPC
        f.write("x" * 100000); f.flush()
elif kind == "crash":
    os.abort()
elif kind == "killed":
    os.kill(os.getpid(), signal.SIGKILL)
else:
    result("ok", {"peak_stress": 1e7 + float(seed)})
child.kill()
with open(log, "a") as f:
    f.write(json.dumps({"event": "end", "seed": seed, "pid": os.getpid(), "t": time.time()}) + "\n")
'''


@pytest.fixture
def stub(tmp_path, monkeypatch):
    """A stand-in YADE: returns a helper with the executable, its call log and the modes."""
    exe = tmp_path / "stub-yade"
    exe.write_text(f"#!{sys.executable}\n{STUB}")
    exe.chmod(exe.stat().st_mode | stat.S_IEXEC)
    log = tmp_path / "calls.log"
    log.touch()
    monkeypatch.setenv("STUB_LOG", str(log))
    monkeypatch.setenv("YADECAL_YADE", str(exe))
    monkeypatch.setenv("YADECAL_YADE_LAUNCHER", "1")     # started like the yade launcher

    class Stub:
        path, calls_log, store = exe, log, tmp_path / "store"

        def modes(self, **by_seed):
            monkeypatch.setenv("STUB_MODES", json.dumps({k.lstrip("s"): v for k, v in by_seed.items()}))

        def calls(self, event="start"):
            return [e for e in map(json.loads, log.read_text().splitlines()) if e["event"] == event]

        def lab(self, **engine):
            return Laboratory(self.store, YadeEngine(executable=str(exe), **engine))

        def request(self, lab, seed):
            return lab.request("ucs", specimen=SPEC, seed=seed)

    return Stub()


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:                        # a zombie is dead
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def wait_until(cond, timeout=30.0, proc=None):
    """Poll ``cond``; on a timeout (or if ``proc`` ended first) kill ``proc`` and fail."""
    t0 = time.monotonic()
    while not cond():
        if proc is not None and proc.poll() is not None:
            raise AssertionError(f"the command ended early: {proc.communicate()}")
        if time.monotonic() - t0 > timeout:
            if proc is not None:
                proc.kill()
            raise AssertionError("condition not reached in time")
        time.sleep(0.05)


# --- failures classified: the environment's retried, the physics' kept ------------------------
def test_classification_of_failure_messages():
    cases = {"timed out after 5 s (killed)": ("environment", "timed_out"),
             "YADE stalled twice (hung: almost no CPU used over the watchdog window; killed after 600 s)": ("environment", "stalled"),
             "YADE exited with code -9 without writing result.json (crash or abort; see log tail)": ("environment", "killed"),
             "YADE exited with code -6 without writing result.json (crash or abort; see log tail)": ("error", "crashed"),
             "LIGGGHTS crashed: killed by a signal (SIGKILL, exit code -9)": ("environment", "killed"),
             "LIGGGHTS crashed: segmentation fault (SIGSEGV, exit code -11)": ("error", "crashed"),
             "OSError: [Errno 28] No space left on device": ("environment", "disk_full"),
             "non-finite properties: peak_stress": ("physics", "nan"),
             "FloatingPointError: non-finite value in the recorded curve": ("physics", "nan"),
             "atom loss: 10 of 500 particles left (2 %); the run was unstable": ("physics", "fell_apart"),
             "packing failed: timed out after 3 s (killed)": ("environment", "timed_out"),
             "RuntimeError: direct shear: too few curve points": ("error", "error")}
    for message, expected in cases.items():
        assert classify(message) == expected, message
    # a full disk shows in the engine's log even when the message only says "exit code 1"
    assert classify("YADE exited with code 1 without writing result.json",
                    "OSError: [Errno 28] No space left on device") == ("environment", "disk_full")


def test_timed_out_run_is_retried_and_physics_failure_is_kept(stub):
    stub.modes(s1="sleep:20", s2="nan")
    quick = stub.lab(timeout=1.0)
    first = quick.run_many([stub.request(quick, 1), stub.request(quick, 2)], progress=False)
    assert [r.reason for r in first] == ["timed_out", "nan"]
    assert [r.failure_kind for r in first] == ["environment", "physics"]
    stub.modes(s1="ok", s2="ok")
    patient = stub.lab(timeout=600.0)
    again = patient.run_many([stub.request(patient, 1), stub.request(patient, 2)], progress=False)
    assert again[0].ok and not again[0].cached          # the timeout did not stick to the run
    assert again[1].cached and again[1].reason == "nan" and not again[1].ok   # the physics did
    assert [c["seed"] for c in stub.calls()] == ["1", "2", "1"]


@pytest.mark.parametrize("mode,reason,kind", [("diskfull", "disk_full", "environment"),
                                              ("killed", "killed", "environment"),
                                              ("crash", "crashed", "error")])
def test_engine_deaths_are_classified(stub, mode, reason, kind):
    stub.modes(s3=mode)
    lab = stub.lab()
    res = lab.run(stub.request(lab, 3))
    assert (res.status, res.reason, res.failure_kind) == ("failed", reason, kind), res.message
    rec = lab.store.get(res.key)
    assert (rec["reason"], rec["failure_kind"]) == (reason, kind)
    stub.modes(s3="ok")
    again = lab.run(stub.request(lab, 3))
    assert again.ok != (kind == "error")               # environment: computed again; error: kept


def test_store_command_lists_retries_and_forgets_failures(stub):
    stub.modes(s1="nan", s2="nan", s3="crash", s4="ok")
    lab = stub.lab()
    res = lab.run_many([stub.request(lab, s) for s in (1, 2, 3, 4)], progress=False)
    keys = [r.key for r in res]
    cli = CliRunner()
    env = {"YADECAL_STORE": str(stub.store)}
    out = cli.invoke(main, ["store"], env=env)
    assert out.exit_code == 0 and "failed (physics): 2" in out.output and "failed (error): 1" in out.output
    out = cli.invoke(main, ["store", "failures", "--reason", "nan"], env=env)
    assert out.exit_code == 0 and "2 failed run(s)" in out.output and keys[2] not in out.output
    out = cli.invoke(main, ["store", "retry"], env=env)
    assert out.exit_code != 0 and "--run KEY" in out.output             # says which to choose
    out = cli.invoke(main, ["store", "failures", "--reason", "nan_typo"], env=env)
    assert out.exit_code != 0 and "not a failure reason" in out.output

    stub.modes(s1="ok", s2="nan", s3="crash")           # the cause of run 1 was fixed
    out = cli.invoke(main, ["store", "retry", "--run", keys[0][:10]], env=env)
    assert out.exit_code == 0, out.output
    assert lab.store.get(keys[0])["status"] == "ok" and lab.store.get(keys[1])["status"] == "failed"
    out = cli.invoke(main, ["store", "forget", "--reason", "nan"], env=env)
    assert "forgot 1" in out.output and lab.store.get(keys[1]) is None
    out = cli.invoke(main, ["store", "forget", "--all"], env=env)
    assert "forgot 1" in out.output and lab.store.get(keys[2]) is None
    assert lab.store.get(keys[3])["status"] == "ok"     # forget never touches a good run
    assert lab.store.failures() == []


def test_an_old_store_is_migrated_and_its_failures_classified(tmp_path):
    old = tmp_path / "old"
    old.mkdir()
    db = sqlite3.connect(old / "runs.sqlite")
    db.execute("""CREATE TABLE runs (key TEXT PRIMARY KEY, status TEXT NOT NULL, test TEXT, model TEXT,
                  engine TEXT, request TEXT NOT NULL, properties TEXT, curve TEXT, message TEXT,
                  log_tail TEXT, wall_time_s REAL, dem_time_s REAL, created REAL)""")
    rows = [("a", "failed", "timed out after 5 s (killed)"), ("b", "failed", "non-finite properties: x"),
            ("c", "ok", "")]
    for key, status, message in rows:
        db.execute("INSERT INTO runs VALUES (?,?,?,?,?,?,?,?,?,?,?,?,?)",
                   (key, status, "ucs", "cohfrict", "yade 2023.02a", "{}", '{"peak_stress": 1.0}', None,
                    message, "", 1.0, 1.0, 0.0))
    db.commit()
    db.close()
    store = RunStore(old)
    assert store.get("c")["properties"] == {"peak_stress": 1.0}
    assert store.reusable("a") is None                  # a timeout of the old days is computed again
    assert store.reusable("b")["reason"] == "nan"
    assert {f["key"]: f["failure_kind"] for f in store.failures()} == {"a": "environment", "b": "physics"}
    # an older yadecal can still write the store (its INSERT names no columns) ...
    with sqlite3.connect(old / "runs.sqlite") as db:
        db.execute("INSERT OR REPLACE INTO runs VALUES (?,?,?,?,?,?,?,?,?,?,?,?,?)",
                   ("d", "failed", "ucs", "cohfrict", "yade 2023.02a", "{}", "{}", None,
                    "YADE stalled twice (hung)", "", 1.0, 1.0, 5.0))
        db.execute("INSERT OR REPLACE INTO runs VALUES (?,?,?,?,?,?,?,?,?,?,?,?,?)",
                   ("b", "ok", "ucs", "cohfrict", "yade 2023.02a", "{}", "{}", None, "", "", 1.0, 1.0, 6.0))
    # ... and what it wrote is read with its kind: a stall is retried, a run now ok is ok
    assert store.get("d")["reason"] == "stalled" and store.reusable("d") is None
    assert store.reusable("b")["status"] == "ok" and store.get("b")["reason"] is None
    assert {f["key"] for f in RunStore(old).failures()} == {"a", "d"}


# --- stores that cannot be used: one sentence, before anything runs ---------------------------
def _read_only(path: Path):
    """Make ``path`` read-only even for root (a read-only bind mount); returns an undo."""
    if os.geteuid() != 0:
        path.chmod(0o500)
        return lambda: path.chmod(0o700)
    subprocess.run(["mount", "--bind", str(path), str(path)], check=True)
    subprocess.run(["mount", "-o", "remount,ro,bind", str(path)], check=True)
    return lambda: subprocess.run(["umount", str(path)], check=False)


def test_unusable_stores_give_one_sentence(tmp_path):
    cli = CliRunner()
    missing = tmp_path / "no" / "such" / "store"
    corrupt = tmp_path / "corrupt"
    corrupt.mkdir()
    (corrupt / "runs.sqlite").write_bytes(b"this is not a database" * 100)
    readonly = tmp_path / "readonly"
    readonly.mkdir()
    undo = _read_only(readonly)
    try:
        for path, phrase in [(missing, "parent folder"), (corrupt, "not a readable SQLite database"),
                             (readonly, "read-only")]:
            with pytest.raises(StoreError, match=phrase):
                RunStore(path)
            for args in (["store", "--store", str(path)],
                         ["run", "ucs", "--particles", "20", "--store", str(path)]):
                out = cli.invoke(main, args)
                assert out.exit_code == 2 and phrase in out.output, out.output
                assert not isinstance(out.exception, Exception) or isinstance(out.exception, SystemExit)
    finally:
        undo()
    assert not missing.parent.exists()


def test_a_full_disk_under_the_store_is_one_sentence(tmp_path, stub):
    """A 300 kB tmpfs holds the store: filling it makes the next record fail with a sentence."""
    if os.geteuid() != 0:
        pytest.fail("mounting a small tmpfs needs root (the test machine runs tests as root)")
    mnt = tmp_path / "small"
    mnt.mkdir()
    subprocess.run(["mount", "-t", "tmpfs", "-o", "size=300k", "tmpfs", str(mnt)], check=True)
    try:
        lab = Laboratory(mnt / "store", YadeEngine(executable=str(stub.path)))
        stub.modes(s1="ok")
        assert lab.run(stub.request(lab, 1)).ok
        filler = mnt / "filler"
        with pytest.raises(OSError):
            with open(filler, "wb") as f:
                while True:
                    f.write(b"\0" * 65536)
        res = None
        try:
            res = lab.run(stub.request(lab, 2))
        except StoreError as exc:
            assert "disk is full" in str(exc)
        else:                                   # the record fitted: the run failed for lack of space
            assert res.reason == "disk_full", res.message
        out = CliRunner().invoke(main, ["store", "--store", str(mnt / "store"), "forget", "--all"])
        assert "Traceback" not in out.output
    finally:
        subprocess.run(["umount", str(mnt)], check=False)


# --- interrupts ---------------------------------------------------------------------------------
BATCH = """
import sys
from yadecal.lab.engines.yade import YadeEngine
from yadecal.lab.laboratory import Laboratory
from yadecal.lab.specimen import Specimen
from yadecal.lab.cluster import BatchInterrupted
lab = Laboratory(sys.argv[1], YadeEngine(executable=sys.argv[2]))
reqs = [lab.request("ucs", specimen=Specimen(n_particles=20), seed=s) for s in (1, 2, 3, 4)]
try:
    res = lab.run_many(reqs, workers=2, progress=False)
    print("finished", [r.status for r in res])
except BatchInterrupted as exc:
    print("BATCH", exc.done, exc.stopped, exc.cancelled)
    sys.exit(130)
"""


def test_first_ctrl_c_stops_a_local_batch_within_seconds(stub):
    stub.modes(s1="sleep:120", s2="sleep:120", s3="sleep:120", s4="sleep:120")
    proc = subprocess.Popen([sys.executable, "-c", BATCH, str(stub.store), str(stub.path)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    wait_until(lambda: len(stub.calls()) == 2, proc=proc)     # two engines running, two queued
    t0 = time.monotonic()
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=30)
    took = time.monotonic() - t0
    assert proc.returncode == 130 and "BATCH 0 2 2" in out, (out, err)
    assert took < 10, took
    for call in stub.calls():                            # engines and their children are gone
        assert not alive(call["pid"]) and not alive(call["child"]), call
    store = RunStore(stub.store)
    assert sorted(f["reason"] for f in store.failures()) == ["interrupted", "interrupted"]
    # the next call computes them: interrupted is a failure of the environment
    stub.modes()
    res = stub.lab().run_many([stub.request(stub.lab(), s) for s in (1, 2, 3, 4)], progress=False)
    assert all(r.ok and not r.cached for r in res)


def test_sigterm_of_the_orchestrator_stops_its_engines(stub):
    stub.modes(s1="sleep:120", s2="sleep:120", s3="sleep:120", s4="sleep:120")
    proc = subprocess.Popen([sys.executable, "-c", BATCH, str(stub.store), str(stub.path)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    wait_until(lambda: len(stub.calls()) == 2, proc=proc)
    proc.terminate()
    out, _ = proc.communicate(timeout=30)
    assert proc.returncode == 130 and "BATCH 0 2 2" in out
    assert not any(alive(c["pid"]) or alive(c["child"]) for c in stub.calls())


def _interrupt_when(cond):
    """SIGINT to this process (the handler runs in the main thread, inside run_many) once
    ``cond()`` holds."""
    def go():
        wait_until(cond, 60)
        os.kill(os.getpid(), signal.SIGINT)
    t = threading.Thread(target=go, daemon=True)
    t.start()
    return t


def test_first_ctrl_c_stops_a_dask_batch(stub):
    from dask import distributed
    stub.modes(s1="sleep:120", s2="sleep:120", s3="sleep:120")
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                       dashboard_address=None)
    try:
        client = distributed.Client(cluster)
        lab = stub.lab()
        reqs = [stub.request(lab, s) for s in (1, 2, 3)]
        _interrupt_when(lambda: len(stub.calls()) == 2)
        t0 = time.monotonic()
        with pytest.raises(BatchInterrupted) as info:
            lab.run_many(reqs, client=client, progress=False)
        assert info.value.stopped == 2 and info.value.done == 0, str(info.value)
        assert time.monotonic() - t0 < 90
        wait_until(lambda: not any(alive(c["pid"]) or alive(c["child"]) for c in stub.calls()), 10)
        assert sorted(f["reason"] for f in lab.store.failures()) == ["interrupted", "interrupted"]
        client.close()
    finally:
        cluster.close()


def test_an_interrupt_during_specimen_generation_is_recorded(stub, monkeypatch):
    monkeypatch.setenv("STUB_PACK_SLEEP", "120")
    lab = stub.lab()
    _interrupt_when(lambda: len(stub.calls("pack")) == 1)
    with pytest.raises(BatchInterrupted) as info:
        lab.run_many([stub.request(lab, 8)], progress=False)
    assert info.value.stopped == 1
    assert not any(alive(c["pid"]) for c in stub.calls("pack"))
    assert [f["reason"] for f in lab.store.failures()] == ["interrupted"]
    monkeypatch.setenv("STUB_PACK_SLEEP", "0")
    assert lab.run(stub.request(lab, 8)).ok           # the packing is made, the run computed


# --- claims on runs in flight -------------------------------------------------------------------
ONE = """
import sys, json
from yadecal.lab.engines.yade import YadeEngine
from yadecal.lab.laboratory import Laboratory
from yadecal.lab.specimen import Specimen
lab = Laboratory(sys.argv[1], YadeEngine(executable=sys.argv[2]))
r = lab.run(lab.request("ucs", specimen=Specimen(n_particles=20), seed=5))
print(json.dumps({"ok": r.ok, "cached": r.cached, "peak": r.properties.get("peak_stress")}))
"""


def test_two_commands_on_one_store_compute_a_run_once(stub):
    stub.modes(s5="sleep:4")
    lab = stub.lab()
    lab.run(Laboratory(stub.store, lab.engine).request("ucs", specimen=SPEC, seed=99))  # the packing, once
    first = subprocess.Popen([sys.executable, "-c", ONE, str(stub.store), str(stub.path)],
                             stdout=subprocess.PIPE, text=True, cwd=ROOT)
    wait_until(lambda: any(c["seed"] == "5" for c in stub.calls()), proc=first)
    second = subprocess.Popen([sys.executable, "-c", ONE, str(stub.store), str(stub.path)],
                              stdout=subprocess.PIPE, text=True, cwd=ROOT)
    a, b = (json.loads(p.communicate(timeout=60)[0]) for p in (first, second))
    assert a["ok"] and b["ok"] and a["peak"] == b["peak"]
    assert not a["cached"] and b["cached"]              # the second waited and reused the run
    assert [c["seed"] for c in stub.calls()].count("5") == 1


def test_two_threads_asking_for_one_run_compute_it_once(stub):
    stub.modes(s6="sleep:2")
    lab = stub.lab()
    req = stub.request(lab, 6)
    res = lab.run_many([req, req, req], workers=3, progress=False)
    assert all(r.ok for r in res) and sum(not r.cached for r in res) == 1
    assert [c["seed"] for c in stub.calls()].count("6") == 1


def test_a_stale_claim_is_taken_over(stub):
    stub.modes(s7="ok")
    lab = stub.lab()
    req = stub.request(lab, 7)
    key = lab.key(req)
    dead = subprocess.Popen(["true"])
    dead.wait()
    with sqlite3.connect(lab.store.db_path) as db:     # left by a process that is gone
        db.execute("INSERT INTO claims VALUES (?,?,?,?,?)", (key, lab.store.host, dead.pid, None, time.time()))
    t0 = time.monotonic()
    assert lab.run(req).ok and time.monotonic() - t0 < 10
    assert lab.store.claim_holder(key) is None
    # another host's claim: live while its heartbeat is fresh, stale after STALE_HEARTBEAT_S
    with sqlite3.connect(lab.store.db_path) as db:
        db.execute("INSERT INTO claims VALUES (?,?,?,?,?)", ("k2", "elsewhere", 1, None, time.time()))
        db.execute("INSERT INTO claims VALUES (?,?,?,?,?)", ("k3", "elsewhere", 1, None, time.time() - 3600))
    assert not lab.store.claim("k2") and lab.store.claim("k3")
    lab.store.release("k3")


# --- real YADE: an interrupted and a killed run -------------------------------------------------
def _alive_in_group(pgid: int) -> list[int]:
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                if os.getpgid(int(d.name)) == pgid and alive(int(d.name)):
                    out.append(int(d.name))
            except (ProcessLookupError, PermissionError):
                pass
    return out


def _engine_groups(store: Path) -> set[int]:
    """Process groups of the YADE processes running in this store's run folders."""
    groups = set()
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            cwd = os.readlink(d / "cwd")
            if cwd.startswith(str(store)) and alive(int(d.name)):
                groups.add(os.getpgid(int(d.name)))
        except (OSError, ProcessLookupError):
            pass
    return groups


@pytest.mark.parametrize("how", ["sigint", "sigterm"])
def test_real_yade_run_is_stopped_by_an_interrupt_and_retried(tmp_path, yade_available, monkeypatch, how):
    monkeypatch.delenv("YADECAL_YADE", raising=False)
    store = tmp_path / "store"
    args = [sys.executable, "-m", "yadecal.cli.main", "run", "ucs", "--particles", "150",
            "--set", "strain_rate=0.0005", "--store", str(store)]
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    wait_until(lambda: any((p / "yade.log").exists() for p in store.glob("runs/*/*")), 180, proc)
    wait_until(lambda: _engine_groups(store), 30, proc)
    groups = _engine_groups(store)
    time.sleep(1.0)
    t0 = time.monotonic()
    proc.send_signal(signal.SIGINT if how == "sigint" else signal.SIGTERM)
    out, err = proc.communicate(timeout=60)
    took = time.monotonic() - t0
    assert proc.returncode == 130, (out, err)
    assert "interrupted:" in err and "Traceback" not in err, err
    assert took < 10, took
    assert not any(_alive_in_group(g) for g in groups)        # no YADE left behind
    fails = RunStore(store).failures()
    assert [f["reason"] for f in fails] == ["interrupted"], fails
    out = CliRunner().invoke(main, ["store", "--store", str(store)])
    assert "failed (environment): 1" in out.output and "interrupted" in out.output


def test_real_yade_killed_from_outside_is_computed_again(tmp_path, yade_available, monkeypatch):
    """Someone (the OOM killer, a user) SIGKILLs the engine: an environment failure, not served."""
    monkeypatch.delenv("YADECAL_YADE", raising=False)
    store = tmp_path / "store"
    lab = Laboratory(store, YadeEngine())
    req = lab.request("ucs", specimen=Specimen(n_particles=150), conditions={"strain_rate": 0.0005})
    box = {}
    worker = threading.Thread(target=lambda: box.setdefault("res", lab.compute(req)))
    worker.start()
    def scene_running(g):       # a fresh process runs lab.py; the persistent worker, worker.py
        cmdline = Path(f"/proc/{g}/cmdline")
        return cmdline.exists() and any(s in cmdline.read_bytes() for s in (b"lab.py", b"worker.py"))
    wait_until(lambda: any(scene_running(g) for g in _engine_groups(store)), 180)
    for g in _engine_groups(store):
        os.killpg(g, signal.SIGKILL)
    worker.join(60)
    res = box["res"]
    assert (res.status, res.reason, res.failure_kind) == ("failed", "killed", "environment"), res.message
    assert lab.store.reusable(res.key) is None             # the next call computes it again
    assert lab.store.claim_holder(res.key) is None         # and nobody holds it


def test_real_calibrate_stops_at_the_first_ctrl_c(tmp_path, yade_available, monkeypatch):
    """``yadecal calibrate`` used to ignore Ctrl-C until its batch ended: now the batch stops."""
    monkeypatch.delenv("YADECAL_YADE", raising=False)
    store, out = tmp_path / "store", tmp_path / "out"
    (tmp_path / "m.csv").write_text("test,confining_pressure_MPa,property,value,unit\n"
                                    "ucs,0,peak_stress,20,MPa\nucs,0,youngs_modulus,10,GPa\n")
    (tmp_path / "p.yaml").write_text(
        "free: {bond_tensile_strength: [10.0e+6, 40.0e+6], contact_modulus: [10.0e+9, 40.0e+9]}\n"
        "fixed: {stiffness_ratio: 2.0, friction_angle: 30.0}\n"
        "specimen: {n_particles: 150}\ndesign: {kind: central_composite, centre_points: 3}\n"
        "budget: 40\n")
    args = [sys.executable, "-m", "yadecal.cli.main", "calibrate", "--measurements", str(tmp_path / "m.csv"),
            "--project", str(tmp_path / "p.yaml"), "--workers", "1", "--store", str(store), "--out", str(out),
            "--quiet"]
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    wait_until(lambda: _engine_groups(store) and any(store.glob("runs/*/*/yade.log")), 240, proc)
    groups = _engine_groups(store)
    t0 = time.monotonic()
    proc.send_signal(signal.SIGINT)
    stdout, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and "interrupted:" in err and "Traceback" not in err, (stdout, err)
    assert time.monotonic() - t0 < 10
    assert not any(_alive_in_group(g) for g in groups)
    assert not (out / "calibration.json").exists()
    reasons = [f["reason"] for f in RunStore(store).failures()]
    assert reasons and set(reasons) == {"interrupted"}, reasons
