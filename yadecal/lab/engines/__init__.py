"""Engines run as subprocesses: YADE (scenes/) and LIGGGHTS (liggghts_inputs/)."""
from yadecal.lab.engines.yade import YadeEngine, Outcome

__all__ = ["YadeEngine", "Outcome"]
