"""The engine processes this Python process has started, so that an interrupt can stop them.

Each engine runs in its own session (process group), so a terminal's Ctrl-C does not reach
it and nothing but this registry can stop it.  The engines register each child right after
starting it (``started``) and drop it when it has ended (``ended``); ``terminate_all`` sends
SIGTERM to every registered group, then SIGKILL to what is left after ``grace_s``.  Each
thread also remembers whether a process it started was terminated here
(``terminated_in_this_thread``), so that the run it belongs to is recorded as interrupted,
not as a crash; a Dask worker calls ``terminate_all`` through ``Client.run``.
"""
from __future__ import annotations

import os
import signal
import threading
import time

_LOCK = threading.Lock()
CANCEL = threading.Event()               # set on a Dask worker by an interrupted batch
_RUNNING: dict[int, tuple] = {}          # pid -> (Popen, owning thread's state)
_LOCAL = threading.local()


def _state() -> dict:
    if not hasattr(_LOCAL, "state"):
        _LOCAL.state = {"terminated": False}
    return _LOCAL.state


def started(proc) -> None:
    """Register an engine child (started with ``start_new_session=True``)."""
    with _LOCK:
        _RUNNING[proc.pid] = (proc, _state())


def ended(proc) -> None:
    with _LOCK:
        _RUNNING.pop(proc.pid, None)


def running() -> int:
    with _LOCK:
        return len(_RUNNING)


def reset_thread() -> None:
    """Forget, for this thread, that an engine was terminated (call before each run)."""
    _state()["terminated"] = False


def terminated_in_this_thread() -> bool:
    return _state()["terminated"]


def _signal_group(pid: int, sig) -> None:
    try:
        os.killpg(pid, sig)
    except (ProcessLookupError, PermissionError):
        pass


def terminate_all(grace_s: float = 3.0) -> int:
    """SIGTERM every registered engine's process group, SIGKILL after ``grace_s``; returns
    how many engines were running."""
    with _LOCK:
        procs = list(_RUNNING.values())
    for proc, state in procs:
        state["terminated"] = True
        _signal_group(proc.pid, signal.SIGTERM)
    deadline = time.monotonic() + grace_s
    for proc, _ in procs:
        while proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        if proc.poll() is None:
            _signal_group(proc.pid, signal.SIGKILL)
    return len(procs)


def cancel_process() -> int:
    """Cancel every run of this process: runs not yet started return at once (``CANCEL``),
    running engines are terminated.  Called on each Dask worker through ``Client.run``."""
    CANCEL.set()
    return terminate_all()


def clear_cancel() -> None:
    CANCEL.clear()
