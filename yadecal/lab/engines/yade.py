"""Run a YADE scene headless as a subprocess.

A scene runs in YADE's own Python (Debian's ``/usr/bin/python3``) with YADE imported as a
library: ``python3 scenes/boot.py scene.py PARAMS.json`` with YADE's module folder on
``PYTHONPATH``, both read from the ``yade`` launcher script.  Unlike ``yade -n -x scene.py``,
which starts a Python console and an XML-RPC server on TCP ports of all interfaces and prints
the console's cookie into the log, this opens no socket and writes no secret.  ``launcher=True`` runs the launcher
instead (the old way, for comparisons).  OpenMP threads: ``OMP_NUM_THREADS``.  boot.py arms
a parent-death signal (scenes/guard.py, with the pid passed in ``YADECAL_PARENT_PID``) before
the scene starts, so a killed orchestrator never leaves an engine running.

Threads: one per run (``threads=1``), runs in parallel instead (``workers`` of the
laboratory).  Measured with ``workflows/engine_benchmark.py --threads`` on the shared 2-core
machines: ``-j2`` changes the results (another peak and step count for the same seed: a
stored run would no longer be reproducible), and its speed could not be told from the load
(two ``-j1`` runs at once vs one ``-j2`` run after the other: 1.09x the throughput at 300
spheres, 0.51x and 0.61x at 1000, at load averages 4-6; at 4000 spheres two ``-j1`` runs at once
gave 1.46x the throughput of ``-j2`` runs in turn, and one ``-j1`` run alone took 0.60x the wall of
one ``-j2`` run, load 3); so the laboratory never uses ``-j2``.

``persistent=True`` (the default) runs yadecal's scenes that define ``main(params)``
(scenes/lab.py) in long-lived workers (scenes/worker.py): a run leases an idle worker (or
starts one) and gives it back when it ended cleanly, so YADE's start-up is paid once per
worker, not per run or per batch; each run gets a clean ``O.reset()`` scene and gives the same
numbers as a fresh process, and a crash, timeout or stall ends only that worker (the next run
starts a new one).  Workers are started from one long-lived thread, because the parent-death
signal follows the thread that started a process.

Parameters travel as a JSON file; the scene writes its results next to it.  A run that
exceeds its timeout is killed with its whole process group; the tail of YADE's log is kept
for the failure record.

A run can also hang: seen once in ~200 runs here, the simulation thread waiting on a lock
and the main thread asleep in ``O.run(n, True)``, using no CPU until the timeout.  A
watchdog reads the process's CPU time (Linux /proc) and kills a run that used less than
``STALL_CPU_FRACTION`` of one core over ``stall_s`` seconds (``Outcome.stalled``); the
laboratory retries such a run once.
"""
from __future__ import annotations

import atexit
import functools
import hashlib
import json
import os
import re
import select
import shutil
import signal
import subprocess
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

from yadecal.lab import resources
from yadecal.lab.engines import processes, versions


class EngineMissing(RuntimeError):
    pass


@dataclass
class Outcome:
    returncode: int | None      # None when killed at the timeout or for stalling
    log_tail: str
    wall_time_s: float
    timed_out: bool = False
    stalled: bool = False


# persistent=True: idle YADE worker processes, (interpreter, threads, scene code) -> [Popen].
# A run leases one (or starts one) and gives it back when the run ended cleanly, so threads
# of later batches reuse the workers of earlier ones.
_IDLE: dict[tuple, list] = {}
_IDLE_LOCK = threading.Lock()
STALL_CPU_FRACTION = 0.05      # a running YADE uses far more, even on an overloaded machine
POLL_S = 5.0


def cpu_seconds(pid: int) -> float | None:
    """User + system CPU time of a process (all its threads), or None where /proc is absent."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return None


def tail(path: Path, lines: int = 40) -> str:
    try:
        text = Path(path).read_text(errors="replace")
    except OSError:
        return ""
    return "\n".join(text.splitlines()[-lines:])


def scene_code_hash(script: Path) -> str:
    """Hash of a scene script and every Python module beside it (a scene is split into
    modules: a change in any of them is a new scene)."""
    h = hashlib.sha256()
    for f in sorted(Path(script).parent.glob("*.py")):
        h.update(f.name.encode() + b"\0" + f.read_bytes() + b"\0")
    return h.hexdigest()[:16]


def _kill(proc) -> None:
    """End a worker's process group (it runs in its own session)."""
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        proc.wait()


_SPAWNER: list = []          # one long-lived thread that starts the workers


def _spawn(cmd, **popen) -> subprocess.Popen:
    """Start a worker from one thread that lives as long as this process.  The scenes' guard
    (PR_SET_PDEATHSIG) kills a process when the *thread* that started it ends, and batches run
    in thread pools that end with the batch: a worker started there would die with its pool."""
    with _IDLE_LOCK:
        if not _SPAWNER:
            _SPAWNER.append(ThreadPoolExecutor(max_workers=1, thread_name_prefix="yadecal-worker-spawner"))
    return _SPAWNER[0].submit(subprocess.Popen, cmd, **popen).result()


def idle_workers() -> list:
    """The worker processes waiting for a run (for tests and diagnostics)."""
    with _IDLE_LOCK:
        return [p for procs in _IDLE.values() for p in procs]


def end_idle_workers() -> None:
    """End every idle worker (at exit; a leased one ends with its run)."""
    with _IDLE_LOCK:
        procs = [p for ps in _IDLE.values() for p in ps]
        _IDLE.clear()
    for p in procs:
        _kill(p)


atexit.register(end_idle_workers)


@dataclass
class YadeEngine:
    executable: str = field(default_factory=lambda: os.environ.get("YADECAL_YADE", "yade"))
    threads: int = 1
    timeout: float = 3600.0
    stall_s: float = 300.0         # watchdog window (s); 0 switches the watchdog off
    # True: through the yade launcher (opens its servers); for an executable that is not
    # Debian's launcher script, e.g. a stand-in engine in tests: YADECAL_YADE_LAUNCHER=1
    launcher: bool = field(default_factory=lambda: os.environ.get("YADECAL_YADE_LAUNCHER") == "1")
    python: str | None = None      # YADE's interpreter (default: the launcher's #! line)
    persistent: bool = True        # run scenes with a main() in a long-lived worker (scenes/worker.py)

    def __post_init__(self):
        if int(self.threads) < 1:
            raise ValueError(f"threads must be >= 1, got {self.threads}")

    @property
    def path(self) -> str:
        found = shutil.which(self.executable)
        if not found:
            raise EngineMissing(
                f"YADE executable {self.executable!r} not found: run `bash setup.sh install` "
                "(installs Debian's yade package) or set YADECAL_YADE")
        return found

    @functools.cached_property
    def library(self) -> tuple[str, str | None]:
        """(interpreter, YADE's Python module folder) read from the launcher script."""
        if self.python:
            return self.python, None
        try:
            text = Path(self.path).read_text(errors="replace")
        except OSError as exc:
            raise EngineMissing(f"cannot read the YADE launcher {self.path}: {exc}") from None
        shebang = text.splitlines()[0] if text.startswith("#!") else ""
        folder = re.search(r"sys\.path\.insert\(\s*1\s*,\s*'([^']+)'\s*\)", text)
        python = shebang[2:].strip().split()[0] if shebang else ""
        if not (python and folder and Path(python).exists() and Path(folder.group(1)).is_dir()):
            raise EngineMissing(f"{self.path} does not name YADE's Python and module folder as "
                                "Debian's yade launcher does; run with YadeEngine(launcher=True)")
        return python, folder.group(1)

    def command(self, script: Path, params: Path | None) -> tuple[list[str], dict]:
        """The command line and environment that run ``script`` on ``params``."""
        threads = str(int(self.threads))
        env = dict(os.environ, OMP_NUM_THREADS=threads, YADECAL_PARENT_PID=str(os.getpid()))
        args = [str(script)] + ([] if params is None else [str(params)])
        if self.launcher:
            return [self.path, "-n", "-x", f"-j{threads}"] + args, env
        python, folder = self.library
        if folder:
            env["PYTHONPATH"] = os.pathsep.join([folder] + [p for p in [env.get("PYTHONPATH")] if p])
        return [python, str(resources.scene("boot.py"))] + args, env

    @functools.cached_property
    def version(self) -> str:
        """``2023.02a`` from ``yade --version``, asked once per installed launcher
        (engines/versions.py)."""
        def ask():
            out = subprocess.run([self.path, "--version"], capture_output=True, text=True, timeout=120)
            for line in out.stdout.splitlines():
                if line.startswith("Yade version"):
                    return line.split(":", 1)[1].strip()
            return "unknown"
        return versions.cached_version(self.path, ask)

    def run_script(self, script: Path, params: Path, workdir: Path,
                   timeout: float | None = None) -> Outcome:
        if (self.persistent and not self.launcher and Path(script).parent == resources.scene("worker.py").parent
                and "\ndef main(" in Path(script).read_text()):    # yadecal's own scenes with a main()
            return self._run_in_worker(Path(script), Path(params), Path(workdir), timeout)
        workdir = Path(workdir)
        log = workdir / "yade.log"
        cmd, env = self.command(script, params)
        t0 = time.perf_counter()
        with open(log, "w") as fh:
            proc = subprocess.Popen(cmd, cwd=workdir, stdout=fh, stderr=subprocess.STDOUT,
                                    stdin=subprocess.DEVNULL, start_new_session=True, env=env)
            processes.started(proc)         # an interrupt can stop it (engines/processes.py)
            try:
                rc, timed_out, stalled = self._watch(proc, timeout or self.timeout, t0)
            finally:
                processes.ended(proc)
        return Outcome(rc, tail(log), time.perf_counter() - t0, timed_out, stalled)

    # -- long-lived workers: YADE's start-up paid once per worker, not once per run -----------
    def _worker(self) -> subprocess.Popen:
        """An idle worker for this engine and the current scene code, or a new one.  Workers
        with older scene code (they have the old modules loaded) are ended."""
        code = scene_code_hash(resources.scene("worker.py"))
        base = (self.path if self.python is None else self.python, int(self.threads))
        proc, stale = None, []
        with _IDLE_LOCK:
            for key in list(_IDLE):
                if key[:2] == base and key[2] != code:
                    stale += _IDLE.pop(key)
            idle = _IDLE.get(base + (code,), [])
            while idle and proc is None:
                candidate = idle.pop()
                if candidate.poll() is None:
                    proc = candidate
        for old in stale:
            _kill(old)
        if proc is None:
            cmd, env = self.command(resources.scene("worker.py"), None)
            proc = _spawn(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                          stderr=subprocess.DEVNULL, start_new_session=True, env=env,
                          text=True, bufsize=1)
            proc.pool_key = base + (code,)
        processes.started(proc)         # leased: an interrupt stops the worker with the run in it
        return proc

    @staticmethod
    def _release_worker(proc):
        """The run ended cleanly: the worker waits for the next run."""
        processes.ended(proc)
        with _IDLE_LOCK:
            _IDLE.setdefault(proc.pool_key, []).append(proc)

    @staticmethod
    def _drop_worker(proc):
        processes.ended(proc)
        _kill(proc)

    def _run_in_worker(self, script: Path, params: Path, workdir: Path, timeout) -> Outcome:
        """One run in this thread's worker; a crash, timeout or stall ends the worker (the next
        run starts a new one), so only the run in flight is lost."""
        t0 = time.perf_counter()
        proc = self._worker()
        try:
            proc.stdin.write(json.dumps({"scene": str(script), "params": str(params),
                                         "workdir": str(workdir)}) + "\n")
            proc.stdin.flush()
        except OSError:                  # the worker died since its last run: a fresh one
            self._drop_worker(proc)
            proc = self._worker()
            proc.stdin.write(json.dumps({"scene": str(script), "params": str(params),
                                         "workdir": str(workdir)}) + "\n")
            proc.stdin.flush()

        def wait(seconds):
            ready, _, _ = select.select([proc.stdout], [], [], seconds)
            if not ready:
                raise subprocess.TimeoutExpired(proc.args, seconds)
            line = proc.stdout.readline()
            if not line:
                return proc.wait()       # end of file: the worker died with the run
            if line.startswith('{"done"'):
                return 0                 # the run ended; the scene wrote its result file
            raise subprocess.TimeoutExpired(proc.args, 0)    # not an answer: read on

        try:
            rc, timed_out, stalled = self._watch(proc, timeout or self.timeout, t0, wait)
        except BaseException:
            self._drop_worker(proc)
            raise
        if rc != 0:
            self._drop_worker(proc)
        else:
            self._release_worker(proc)
        return Outcome(rc, tail(workdir / "yade.log"), time.perf_counter() - t0, timed_out, stalled)

    def _watch(self, proc, timeout: float, t0: float, wait=None):
        """Wait for the process (or, with ``wait``, for its answer); kill its group at the
        timeout or when it stalls.  Returns (returncode, timed_out, stalled)."""
        wait = wait or (lambda seconds: proc.wait(timeout=seconds))
        history = []                    # (wall time, cpu seconds) samples over the stall window
        while True:
            try:
                return wait(POLL_S), False, False
            except subprocess.TimeoutExpired:
                pass
            now = time.perf_counter()
            timed_out = now - t0 > timeout
            cpu = cpu_seconds(proc.pid) if self.stall_s > 0 else None
            stalled = False
            if cpu is not None:
                history.append((now, cpu))
                while len(history) > 1 and now - history[1][0] >= self.stall_s:
                    history.pop(0)
                t_old, cpu_old = history[0]
                stalled = now - t_old >= self.stall_s and cpu - cpu_old < STALL_CPU_FRACTION * (now - t_old)
            if timed_out or stalled:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
                return None, timed_out, stalled and not timed_out
