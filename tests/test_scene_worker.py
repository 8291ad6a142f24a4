"""A long-lived YADE worker (YadeEngine(persistent=True), scenes/worker.py) runs scene after
scene with YADE's start-up paid once: each run in a clean O.reset() scene gives exactly what a
fresh process gives, and a worker killed mid-run costs only that run.  Real YADE, 300 spheres."""
import os
import signal
import threading
import time

from yadecal.lab.engines.yade import YadeEngine, end_idle_workers, idle_workers
from yadecal.lab.laboratory import Laboratory


def test_runs_in_one_worker_equal_fresh_processes_and_a_crash_costs_one_run(tmp_path, lab, tiny):
    reqs = [lab.request("ucs", specimen=tiny, material={"bond_tensile_strength": 21e6}),
            lab.request("direct_tension", specimen=tiny, material={"bond_tensile_strength": 21e6}),
            lab.request("triaxial_compression", specimen=tiny, conditions={"confining_pressure": 2e6},
                        material={"bond_tensile_strength": 21e6})]
    fresh_lab = Laboratory(tmp_path / "fresh", YadeEngine(persistent=False))
    fresh = [fresh_lab.run(r) for r in reqs]           # one process per run
    end_idle_workers()                                 # no worker of earlier tests
    worker_lab = Laboratory(tmp_path / "store", YadeEngine(persistent=True))
    pooled = [worker_lab.run(r) for r in reqs]
    assert all(r.ok for r in fresh + pooled), [r.message for r in fresh + pooled]
    for a, b in zip(fresh, pooled):
        assert a.properties == b.properties
    procs = idle_workers()
    assert len(procs) == 1 and procs[0].poll() is None        # one worker did all three, each run
                                                              # in a new thread (Laboratory.run)

    # kill the worker while it runs: that run fails, the next one gets a new worker
    victim = worker_lab.request("ucs", specimen=tiny, conditions={"strain_rate": 0.02})   # ~20x longer
    killer = threading.Timer(3.0, lambda: os.killpg(procs[0].pid, signal.SIGKILL))
    killer.start()
    t0 = time.time()
    lost = worker_lab.run(victim)
    killer.join()
    assert not lost.ok and time.time() - t0 < 60
    again = worker_lab.run(worker_lab.request("ucs", specimen=tiny, material={"bond_tensile_strength": 23e6}))
    assert again.ok, again.message
    assert len(idle_workers()) == 1 and idle_workers()[0] is not procs[0]
