"""What every laboratory shares: the store lookup, the claim on a run in flight, timing,
failure recording and batches through one executor (``cluster.Executor``).

A laboratory (``laboratory.Laboratory`` for YADE, ``granular.GranularLab`` for LIGGGHTS)
says how to key a request (``key``), how to compute it (``execute``) and how to rebuild a
request from a stored record (``request_from_record``); ``RunLab`` does the rest:

* a run whose record is in the store is served from it — unless the record is a failure of
  the environment (killed, interrupted, timed out, stalled, disk full), which is computed again;
* otherwise the run is claimed; a second command (or thread) that needs the same run waits
  for the claim and then serves the first one's record; a claim whose process is gone is
  taken over;
* a run that fails in any way becomes a stored failure with its kind and reason
  (``store.classify``) and never raises out of a batch; a run whose engine was stopped by an
  interrupt is recorded as ``interrupted``.
"""
from __future__ import annotations

import functools
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable

from yadecal.lab.cluster import Executor, Progress
from yadecal.lab.engines import processes
from yadecal.lab.store import REASONS, RunStore, classify, failure_of_exception


@dataclass
class RunResult:
    key: str
    status: str                  # ok | failed
    properties: dict
    curve: str | None
    message: str
    wall_time_s: float
    dem_time_s: float
    cached: bool
    request: object | None = field(default=None, repr=False)
    reason: str | None = None    # failed runs: e.g. timed_out, interrupted, nan (store.REASONS)

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    @property
    def failure_kind(self) -> str | None:
        """environment | physics | error for a failed run (store.REASONS), else None."""
        return None if self.ok else REASONS.get(self.reason or "error", "error")

    @classmethod
    def from_record(cls, key: str, rec: dict, request=None) -> "RunResult":
        """A result served from the run store."""
        return cls(key, rec["status"], rec["properties"], rec["curve"], rec["message"] or "",
                   rec["wall_time_s"], rec["dem_time_s"], True, request, rec.get("reason"))

    def to_json(self) -> dict:
        return {"run_id": self.key, "status": self.status, "properties": self.properties,
                "curve": self.curve, "message": self.message, "wall_time_s": self.wall_time_s,
                "dem_time_s": self.dem_time_s, "cached": self.cached,
                **({"reason": self.reason, "failure_kind": self.failure_kind} if not self.ok else {})}


@dataclass
class Computed:
    """What ``execute`` found: the run's status and everything to record."""
    status: str
    properties: dict = field(default_factory=dict)
    message: str = ""
    log_tail: str = ""
    curve: str | None = None
    dem_time_s: float | None = None    # None: the wall time
    reason: str | None = None          # None: classified from the message


class RunLab:
    """Base of the laboratories: store, claims, timing, failures, batches."""

    engine_name = "engine"

    def __init__(self, store: RunStore | str | Path | None, engine):
        self.store = store if isinstance(store, RunStore) else RunStore(store)
        self.engine = engine
        self._interrupt = None         # the running batch's Interrupt (local runs)

    def __reduce__(self):              # to Dask workers: the store by its folder, the engine
        return (type(self), (str(self.store.root), self.engine))

    # -- what a laboratory says ----------------------------------------------------------
    def key(self, req) -> str:
        return req.key(self.engine.version)

    def execute(self, req, key: str, timeout: float | None) -> Computed:
        raise NotImplementedError

    def request_from_record(self, request: dict):
        raise NotImplementedError

    def stages(self, requests: list) -> list[list]:
        """Batches to run before ``requests`` (e.g. shared packings), then ``requests``."""
        return [requests]

    @property
    def engine_label(self) -> str:
        return f"{self.engine_name} {self.engine.version}"

    # -- one run -------------------------------------------------------------------------
    def cancelled(self) -> bool:
        """An interrupt asked this batch (or, on a Dask worker, this process) to stop."""
        return (self._interrupt is not None and self._interrupt.is_set()) or processes.CANCEL.is_set()

    def compute(self, req, timeout: float | None = None) -> RunResult:
        """The run's result: from the store, from another process's claim, or computed now."""
        key = self.key(req)
        while True:
            rec = self.store.reusable(key)
            if rec is not None:
                return RunResult.from_record(key, rec, req)
            if self.cancelled():
                return RunResult(key, "failed", {}, None, "cancelled by an interrupt before it started",
                                 0.0, 0.0, False, req, "cancelled")
            if self.store.claim(key):
                break
            self.store.wait_for(key, self.cancelled)        # another run of it is in flight
        try:
            rec = self.store.reusable(key)      # finished by the claim's holder meanwhile
            if rec is not None:
                return RunResult.from_record(key, rec, req)
            processes.reset_thread()
            t0 = time.perf_counter()
            try:
                out = self.execute(req, key, timeout)
            except Exception as exc:            # specimen generation or I/O: still a recorded failure
                out = Computed("failed", message=f"{type(exc).__name__}: {exc}",
                               reason=failure_of_exception(exc))
            wall = time.perf_counter() - t0
            if out.status != "ok" and (processes.terminated_in_this_thread() or
                                       (self.cancelled() and out.reason is None)):
                out.reason = "interrupted"
                out.message = f"interrupted after {wall:.0f} s (engine stopped): {out.message}"
            dem = wall if out.dem_time_s is None else out.dem_time_s
            self.store.put(key, status=out.status, request=req.as_dict(), properties=out.properties,
                           curve=out.curve, message=out.message, log_tail=out.log_tail,
                           wall_time_s=wall, dem_time_s=dem, engine=self.engine_label, reason=out.reason)
            reason = None if out.status == "ok" else (out.reason or classify(out.message, out.log_tail)[1])
            return RunResult(key, out.status, out.properties, out.curve, out.message, wall, dem, False,
                             req, reason)
        finally:
            self.store.release(key)

    def run(self, req, timeout: float | None = None) -> RunResult:
        """One run (Ctrl-C stops its engine and records it as interrupted)."""
        return self.run_many([req], progress=False, timeout=timeout)[0]

    # -- batches -------------------------------------------------------------------------
    def run_many(self, requests: Iterable, workers: int = 1, client=None, progress: bool = True,
                 desc: str = "DEM runs", timeout: float | None = None) -> list[RunResult]:
        """Run a batch; results in request order.  ``client``: a dask.distributed.Client.
        Raises ``cluster.BatchInterrupted`` after an interrupt (what finished is stored)."""
        requests = list(requests)
        executor = Executor(workers, client)
        self._interrupt = executor.interrupt
        task = functools.partial(self.compute, timeout=timeout)
        try:
            *before, last = self.stages(requests)
            for stage in before:
                executor.map(task, stage)
            bar = Progress(len(last), desc, enabled=progress)
            try:
                results = executor.map(task, last, on_result=lambda n, r: bar.update(r))
            finally:
                bar.close()
        finally:
            self._interrupt = None
        for res, req in zip(results, last):
            res.request = req
        return results
