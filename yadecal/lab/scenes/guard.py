# Imported first by every YADE scene: the scene must never outlive the process that started it.
#
# Linux delivers SIGKILL to this process when its parent dies (prctl PR_SET_PDEATHSIG); the
# parent's pid, passed by yadecal.lab.engines.yade in YADECAL_PARENT_PID, closes the race of a
# parent that died before the signal was armed.  (The signal follows the parent *thread* that
# started the process: yadecal waits for a one-run process in the thread that started it,
# and starts its long-lived workers from one thread that lives as long as the process.)
# Elsewhere (no prctl) a daemon thread polls the parent instead.
import ctypes
import os
import signal
import threading
import time

PR_SET_PDEATHSIG = 1


def _parent_gone(parent):
    return parent is not None and os.getppid() != parent


def arm():
    parent = os.environ.get("YADECAL_PARENT_PID")
    parent = int(parent) if parent and parent.isdigit() else None
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        armed = libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0) == 0
    except (OSError, AttributeError):
        armed = False
    if _parent_gone(parent):
        os._exit(3)
    if not armed and parent is not None:
        def watch():
            while not _parent_gone(parent):
                time.sleep(2.0)
            os._exit(3)
        threading.Thread(target=watch, daemon=True).start()
    return armed


ARMED = arm()
