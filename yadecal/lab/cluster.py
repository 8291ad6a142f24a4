"""Where batches run: the local machine (default) or an existing Dask cluster, through one path.

``client_for(scheduler=None, cluster=None, workers=2)`` returns None for local runs (the
laboratory then runs ``workers`` engine processes side by side), or a dask.distributed Client:
connected to a running scheduler address (``tcp://host:8786``), or to a SLURM/PBS cluster
started through dask-jobqueue.  Workers must see the same run-store folder (a shared file
system) and have the engines installed.

``Executor(workers, client).map(fn, items)`` is that one path: a thread pool of ``workers``
threads, or Dask futures on ``client``; results in item order.  Interrupts stop it: the first
Ctrl-C (SIGINT) or a SIGTERM cancels the queued items, terminates the running engines'
process groups (here through ``engines.processes``, on Dask workers through ``Client.run``)
within seconds, lets their runs be recorded as interrupted, and raises ``BatchInterrupted``
once every running item has returned; what was computed is in the store.  A second Ctrl-C
raises KeyboardInterrupt at once.
"""
from __future__ import annotations

import signal
import sys
import threading
import time
from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait
from typing import Callable, Iterable

from yadecal.lab.engines import processes

POLL_S = 0.2


class BatchInterrupted(KeyboardInterrupt):
    """A batch stopped by an interrupt; ``done`` results were computed (and stored)."""

    def __init__(self, message: str, done: int = 0, stopped: int = 0, cancelled: int = 0):
        super().__init__(message)
        self.message, self.done, self.stopped, self.cancelled = message, done, stopped, cancelled

    def __str__(self):
        return self.message


def client_for(scheduler: str | None = None, cluster: str | None = None, workers: int = 2,
               cores_per_job: int = 1, memory: str = "2GB", walltime: str = "04:00:00"):
    if scheduler and cluster:
        raise ValueError("give either a scheduler address or a cluster kind, not both")
    if not scheduler and not cluster:
        return None
    from dask.distributed import Client
    if scheduler:
        return Client(scheduler)
    import dask_jobqueue
    kinds = {"slurm": dask_jobqueue.SLURMCluster, "pbs": dask_jobqueue.PBSCluster}
    if cluster not in kinds:
        raise ValueError(f"cluster {cluster!r} unknown; choose one of {sorted(kinds)}")
    job_cluster = kinds[cluster](cores=cores_per_job, processes=cores_per_job, memory=memory,
                                 walltime=walltime)
    job_cluster.scale(jobs=workers)
    return Client(job_cluster)


class Progress:
    """A tqdm bar showing runs done, failed, cached and the ETA."""

    def __init__(self, total: int, desc: str, enabled: bool = True):
        from tqdm import tqdm
        self.failed = self.cached = 0
        self.bar = tqdm(total=total, desc=desc, disable=not enabled, unit="run", leave=True)

    def update(self, res):
        self.failed += not res.ok
        self.cached += res.cached
        self.bar.set_postfix(failed=self.failed, cached=self.cached, refresh=False)
        self.bar.update(1)

    def close(self):
        self.bar.close()


class Interrupt:
    """The cancellation flag of one batch, raised by SIGINT/SIGTERM while the batch runs in
    the main thread (elsewhere only by ``set``)."""

    def __init__(self):
        self.event = threading.Event()
        self.signals = 0
        self._previous: dict = {}

    def is_set(self) -> bool:
        return self.event.is_set()

    def set(self) -> None:
        self.event.set()

    def _handler(self, signum, frame):
        self.signals += 1
        if self.signals > 1:                 # the second Ctrl-C: stop at once
            self.restore()
            raise KeyboardInterrupt
        self.event.set()
        print(f"\ninterrupt ({signal.Signals(signum).name}): cancelling queued runs and stopping "
              "running engines (Ctrl-C again to quit at once)", file=sys.stderr, flush=True)

    def __enter__(self):
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._previous[sig] = signal.signal(sig, self._handler)
        return self

    def restore(self):
        for sig, old in self._previous.items():
            signal.signal(sig, old)
        self._previous = {}

    def __exit__(self, *exc):
        self.restore()
        return False


class Executor:
    """Run ``fn`` over items on a local thread pool (``workers``) or a Dask ``client``."""

    def __init__(self, workers: int = 1, client=None, interrupt: Interrupt | None = None):
        if int(workers) < 1:
            raise ValueError(f"workers must be >= 1, got {workers}")
        self.workers, self.client = int(workers), client
        self.interrupt = interrupt or Interrupt()

    def map(self, fn: Callable, items: Iterable, on_result: Callable | None = None) -> list:
        items = list(items)
        results: list = [None] * len(items)
        with self.interrupt:
            if self.client is not None:
                self._dask(fn, items, results, on_result)
            else:
                self._local(fn, items, results, on_result)
        return results

    # -- the two back ends ---------------------------------------------------------------
    def _local(self, fn, items, results, on_result):
        pool = ThreadPoolExecutor(max_workers=self.workers)
        futures = {pool.submit(fn, item): n for n, item in enumerate(items)}
        pending = set(futures)
        try:
            while pending:
                done, pending = wait(pending, timeout=POLL_S, return_when=FIRST_COMPLETED)
                for fut in done:
                    if not fut.cancelled():
                        self._take(fut.result(), futures[fut], results, on_result)
                if self.interrupt.is_set() and pending:
                    self._stop_local(pending, futures, results, on_result)
                    break
        except BaseException:               # a second Ctrl-C or an error: stop everything now
            self.interrupt.set()
            pool.shutdown(wait=False, cancel_futures=True)
            processes.terminate_all(grace_s=1.0)
            raise
        pool.shutdown(wait=True, cancel_futures=True)
        self._raise_if_interrupted(results, len(items))

    def _stop_local(self, pending, futures, results, on_result):
        for fut in pending:
            fut.cancel()
        running = {f for f in pending if not f.cancelled()}
        processes.terminate_all()
        while running:                    # their engines are gone: they return in seconds
            done, running = wait(running, timeout=1.0)
            processes.terminate_all(grace_s=1.0)      # one that started meanwhile
            for fut in done:
                self._take(fut.result(), futures[fut], results, on_result)

    def _dask(self, fn, items, results, on_result):
        self.client.run(processes.clear_cancel)        # a previous interrupted batch's flag
        futures = {self.client.submit(fn, item, pure=False): n for n, item in enumerate(items)}
        pending = set(futures)
        while pending:
            done, pending = _dask_split(pending, POLL_S)
            for fut in done:
                self._take(fut.result(), futures[fut], results, on_result)
            if self.interrupt.is_set() and pending:
                self._stop_dask(pending, futures, results, on_result)
                break
        self._raise_if_interrupted(results, len(items))

    def _stop_dask(self, pending, futures, results, on_result):
        # the client cannot tell a queued task from a running one: every worker cancels its
        # runs (those not started return at once, running engines are terminated) and each
        # task returns, recorded as interrupted or not started
        self.client.run(processes.cancel_process)
        deadline = time.monotonic() + 60
        left = set(pending)
        while left and time.monotonic() < deadline:
            done, left = _dask_split(left, 1.0)
            self.client.run(processes.cancel_process)   # an engine that started meanwhile
            for fut in done:
                if fut.status == "finished":
                    self._take(fut.result(), futures[fut], results, on_result)
        self.client.cancel(list(left))
        self.client.run(processes.clear_cancel)

    # -- shared --------------------------------------------------------------------------
    @staticmethod
    def _take(res, n, results, on_result):
        results[n] = res
        if on_result is not None:
            on_result(n, res)

    def _raise_if_interrupted(self, results, total):
        if not self.interrupt.is_set():
            return
        reasons = [getattr(r, "reason", None) if r is not None else "cancelled" for r in results]
        stopped = reasons.count("interrupted")
        cancelled = reasons.count("cancelled")
        done = total - stopped - cancelled
        raise BatchInterrupted(
            f"interrupted: {done} of {total} runs finished and are in the store, {stopped} running "
            f"engine(s) stopped and recorded as interrupted, {cancelled} queued run(s) cancelled; "
            "the same command resumes from the store", done, stopped, cancelled)


def _dask_split(futures, timeout):
    """(done, not done) after waiting up to ``timeout`` s for the first of ``futures``."""
    from dask.distributed import wait as dask_wait
    try:
        r = dask_wait(list(futures), timeout=timeout, return_when="FIRST_COMPLETED")
        return set(r.done), set(r.not_done)
    except Exception:          # dask raises a TimeoutError when nothing finished in time
        done = {f for f in futures if f.done()}
        return done, set(futures) - done

