"""Run a YADE scene headless as a subprocess: ``yade -n -x -jN scene.py PARAMS.json``.

Parameters travel as a JSON file; the scene writes its results next to it.  A run that
exceeds its timeout is killed with its whole process group; the tail of YADE's log is kept
for the failure record.
"""
from __future__ import annotations

import functools
import os
import shutil
import signal
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path


class EngineMissing(RuntimeError):
    pass


@dataclass
class Outcome:
    returncode: int | None      # None when killed at the timeout
    log_tail: str
    wall_time_s: float
    timed_out: bool = False


def tail(path: Path, lines: int = 40) -> str:
    try:
        text = Path(path).read_text(errors="replace")
    except OSError:
        return ""
    return "\n".join(text.splitlines()[-lines:])


@dataclass
class YadeEngine:
    executable: str = "yade"
    threads: int = 1
    timeout: float = 3600.0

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
            try:
                rc = proc.wait(timeout=timeout or self.timeout)
                timed_out = False
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
                rc, timed_out = None, True
        return Outcome(rc, tail(log), time.perf_counter() - t0, timed_out)
