"""Run a YADE scene headless as a subprocess: ``yade -n -x -jN scene.py PARAMS.json``.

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

import functools
import os
import shutil
import signal
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path

from yadecal.lab.engines import processes


class EngineMissing(RuntimeError):
    pass


@dataclass
class Outcome:
    returncode: int | None      # None when killed at the timeout or for stalling
    log_tail: str
    wall_time_s: float
    timed_out: bool = False
    stalled: bool = False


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


@dataclass
class YadeEngine:
    executable: str = field(default_factory=lambda: os.environ.get("YADECAL_YADE", "yade"))
    threads: int = 1
    timeout: float = 3600.0
    stall_s: float = 300.0         # watchdog window (s); 0 switches the watchdog off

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
    def version(self) -> str:
        out = subprocess.run([self.path, "--version"], capture_output=True, text=True, timeout=120)
        for line in out.stdout.splitlines():
            if line.startswith("Yade version"):
                return line.split(":", 1)[1].strip()
        return "unknown"

    def run_script(self, script: Path, params: Path, workdir: Path,
                   timeout: float | None = None) -> Outcome:
        workdir = Path(workdir)
        log = workdir / "yade.log"
        cmd = [self.path, "-n", "-x", f"-j{int(self.threads)}", str(script), str(params)]
        env = dict(os.environ, OMP_NUM_THREADS=str(int(self.threads)))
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

    def _watch(self, proc, timeout: float, t0: float):
        """Wait for the process; kill its group at the timeout or when it stalls.
        Returns (returncode, timed_out, stalled)."""
        history = []                    # (wall time, cpu seconds) samples over the stall window
        while True:
            try:
                return proc.wait(timeout=POLL_S), False, False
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
