# The loading loop runs inside YADE: one O.run() to the end, and a PyRunner that calls a
# Python function every `every` steps (recording, servo logic, stop criteria).  The function
# sees the state exactly as after O.run(every, True) in a Python loop: the PyRunner is the
# last engine and fires in the last step of each chunk, so positions and forces are those of
# the finished step; the iteration and time after that step are passed to it.
#
# A tick stops the run by setting O.stopAtIter to the step in progress, never by O.pause():
# O.pause() clears YADE's running flag in the middle of the step, so O.wait() can return
# before that step has finished (O.iter one short), and an O.run() issued then revives the old
# loop thread, which steps on (one step too many: CI saw 3201 steps against 3200).  With
# stopAtIter, SimulationFlow ends the loop after the step is complete (core/SimulationFlow.cpp).
import time

from yade.wrapper import O, PyRunner

import __main__


class Loop:
    """Run ``tick(iteration, time)`` every `every` steps until it returns True (stop).

    A tick that raises stops the run; the exception is raised again from run()."""

    def __init__(self):
        self.python_s = 0.0        # wall time spent in ticks (the Python part of the loop)
        # per run(): name, steps, wall_s, cpu_s (the process's, all threads), python_s
        self.ticks = 0
        self.phases = []           # (written to result.json)

    def run(self, tick, every, name="loading"):
        every = max(1, int(every))
        error = []
        it0, py0, t_start, cpu0 = O.iter, self.python_s, time.perf_counter(), time.process_time()

        def call():
            t0 = time.perf_counter()
            try:
                if tick(O.iter + 1, O.time + O.dt):
                    O.stopAtIter = O.iter + 1  # the end of this step (see the note above)
            except BaseException as exc:       # re-raised below, with its own type and message
                error.append(exc)
                O.stopAtIter = O.iter + 1
            self.python_s += time.perf_counter() - t0
            self.ticks += 1

        __main__._yadecal_tick = call          # PyRunner commands run in __main__
        runner = PyRunner(command="_yadecal_tick()", iterPeriod=every, label="lab_loop")
        runner.iterLast = O.iter - 1           # first call in the last step of the first chunk
        runner.nDone = 1
        O.engines = O.engines + [runner]
        O.stopAtIter = 0                       # no stop left over from an earlier O.run(n)
        try:
            O.run()
            O.wait()
        finally:
            O.engines = [e for e in O.engines if getattr(e, "label", "") != "lab_loop"]
            del __main__._yadecal_tick
            self.phases.append({"name": name, "steps": O.iter - it0, "wall_s": time.perf_counter() - t_start,
                                "cpu_s": time.process_time() - cpu0, "python_s": self.python_s - py0})
        if error:
            raise error[0]
