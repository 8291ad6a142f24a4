"""How a YADE process is started: no listening socket and no secret during a run, and an
engine that never outlives a killed orchestrator.  Real YADE (its Python and library), with
short stand-in scenes where the point is the process, not the physics."""
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from yadecal.lab import resources
from yadecal.lab.engines.yade import YadeEngine
from yadecal.lab.laboratory import LAB_SCENE
from yadecal.lab.specimen import prepare

SCENES = resources.scene("lab.py").parent


def listening_ports(pid: int) -> list[int]:
    """TCP ports in LISTEN state held by the process's sockets (Linux /proc)."""
    inodes = set()
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        try:
            target = os.readlink(fd)
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[8:-1])
    ports = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        for line in Path(table).read_text().splitlines()[1:]:
            w = line.split()
            if w[3] == "0A" and w[9] in inodes:          # 0A = LISTEN
                ports.append(int(w[1].rsplit(":", 1)[1], 16))
    return ports


def wait_for(path: Path, timeout=60.0):
    t0 = time.time()
    while not path.exists():
        assert time.time() - t0 < timeout, f"{path} never appeared"
        time.sleep(0.1)


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    stat = Path(f"/proc/{pid}/stat")
    return stat.exists() and stat.read_text().rsplit(")", 1)[1].split()[0] != "Z"


@pytest.mark.parametrize("launcher", [False, True])
def test_a_run_opens_no_port_and_writes_no_cookie(tmp_path, yade_available, launcher):
    """The scene's way (YADE as a library) listens on nothing; the yade launcher, the
    positive control, opens its console and XML-RPC ports and logs the cookie."""
    scene = tmp_path / "scene.py"
    scene.write_text("import sys, time\nfrom yade.wrapper import O\n"
                     "open(sys.argv[1] + '.up', 'w').close()\ntime.sleep(30)\n")
    cmd, env = YadeEngine(launcher=launcher).command(scene, tmp_path / "marker")
    with open(tmp_path / "yade.log", "w") as log:
        proc = subprocess.Popen(cmd, env=env, cwd=tmp_path, stdout=log, stderr=subprocess.STDOUT)
    try:
        wait_for(tmp_path / "marker.up")
        ports = listening_ports(proc.pid)
    finally:
        proc.kill()
        proc.wait()
    text = (tmp_path / "yade.log").read_text()
    if launcher:
        assert ports and "auth cookie" in text
    else:
        assert ports == [] and "cookie" not in text and "localhost:" not in text


def children(pid: int) -> list[int]:
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                if int((d / "stat").read_text().rsplit(")", 1)[1].split()[1]) == pid:
                    out.append(int(d.name))
            except (OSError, IndexError, ValueError):
                pass
    return out


def test_the_lab_scene_listens_on_nothing_and_logs_no_secret(lab, tiny, yade_available):
    """A real laboratory run, watched from a thread while it runs: its engine process holds
    no listening port; nothing secret in its log or its store record."""
    prepare(tiny, lab.store.root, lab.engine)
    # a slow rate, so that the run lasts long enough to be watched (about 1 s at the default)
    req = lab.request("direct_tension", specimen=tiny, material={"bond_tensile_strength": 11.1e6},
                      conditions={"strain_rate": 0.1})
    samples, done = [], threading.Event()

    def watch():
        while not done.is_set():
            for pid in children(os.getpid()):
                try:
                    samples.append(listening_ports(pid))
                except OSError:
                    pass
            time.sleep(0.1)
    t = threading.Thread(target=watch)
    t.start()
    try:
        res = lab.run(req)
    finally:
        done.set()
        t.join()
    assert res.ok and not res.cached, res.message
    assert len(samples) >= 2 and all(ports == [] for ports in samples)
    rec = lab.store.get(res.key)
    blob = json.dumps(rec, default=str) + (lab.store.run_dir(res.key) / "yade.log").read_text()
    assert "cookie" not in blob and "XMLRPC" not in blob and "localhost:9" not in blob


ORCHESTRATOR = """
import sys
from pathlib import Path
from yadecal.lab.engines.yade import YadeEngine
work = Path(sys.argv[1])
YadeEngine(timeout=120, stall_s=0, launcher=sys.argv[2] == "True").run_script(work / "scene.py", work / "pid", work)
"""


@pytest.mark.parametrize("guarded", [True, False])
def test_an_engine_dies_with_its_killed_orchestrator(tmp_path, yade_available, guarded):
    """SIGKILL the orchestrator: the scene, started as every yadecal scene is (boot.py arms the
    parent-death signal), dies within seconds.  Control: the same scene through the yade
    launcher, without that start-up, survives - so it is the guard that does it."""
    (tmp_path / "scene.py").write_text("import os, sys, time\nopen(sys.argv[1], 'w').write(str(os.getpid()))\n"
                                       "time.sleep(60)\n")
    orch = subprocess.Popen([sys.executable, "-c", ORCHESTRATOR, str(tmp_path), str(not guarded)])
    scene_pid = None
    try:
        wait_for(tmp_path / "pid")
        time.sleep(0.3)
        scene_pid = int((tmp_path / "pid").read_text())
        assert alive(scene_pid)
        orch.send_signal(signal.SIGKILL)
        orch.wait()
        t0 = time.time()
        while alive(scene_pid) and time.time() - t0 < 10:
            time.sleep(0.1)
        assert alive(scene_pid) is (not guarded)
    finally:
        if scene_pid and alive(scene_pid):
            os.kill(scene_pid, signal.SIGKILL)


def test_every_scene_starts_through_the_guard(tmp_path):
    """The runner starts scenes through boot.py, whose first import is guard.py."""
    cmd, env = YadeEngine().command(LAB_SCENE, tmp_path / "run.json")
    assert Path(cmd[1]).name == "boot.py" and cmd[2:] == [str(LAB_SCENE), str(tmp_path / "run.json")]
    assert env["YADECAL_PARENT_PID"] == str(os.getpid()) and env["OMP_NUM_THREADS"] == "1"
    boot = Path(cmd[1]).read_text()
    assert boot.index("import guard") < boot.index("exec(_code)")
