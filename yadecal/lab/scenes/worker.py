# A YADE process that runs scenes one after the other, so that YADE's start-up (interpreter,
# plugins: about a second idle, several on a loaded machine) is paid once per worker instead
# of once per run.  Started like any scene (boot.py: the parent-death guard first):
#     python3 boot.py worker.py
# Requests arrive on stdin, one JSON line each: {"scene": path, "params": path, "workdir": path};
# the scene must define main(params) (scenes/lab.py does).  Each run gets a clean O.reset()
# scene, its own working directory and its own yade.log (stdout and stderr, C++ output too);
# the worker answers on its original stdout with one line {"done": params} when the run
# ended (the scene writes its own result file).  A crash of YADE ends the worker: only the
# run in flight is lost, and yadecal starts a new worker for the next run.
import importlib.util
import json
import os
import sys
import traceback

control = os.fdopen(os.dup(1), "w")          # answers go here; fds 1 and 2 go to each run's log
_null = os.open(os.devnull, os.O_WRONLY)
os.dup2(_null, 1)                            # (YADE prints on import)

from yade.wrapper import O  # noqa: E402

scenes = {}


def scene_module(path):
    if path not in scenes:
        spec = importlib.util.spec_from_file_location("scene_%d" % len(scenes), path)
        mod = importlib.util.module_from_spec(spec)
        sys.path.insert(0, os.path.dirname(path))
        spec.loader.exec_module(mod)
        scenes[path] = mod
    return scenes[path]


for line in sys.stdin:
    req = json.loads(line)
    os.chdir(req["workdir"])
    with open(os.path.join(req["workdir"], "yade.log"), "w") as log:
        sys.stdout.flush()
        sys.stderr.flush()
        os.dup2(log.fileno(), 1)
        os.dup2(log.fileno(), 2)
        try:
            O.reset()
            scene_module(req["scene"]).main(req["params"])
        except BaseException:                # the scene records its own failures; this is the rest
            traceback.print_exc()
        sys.stdout.flush()
        sys.stderr.flush()
    control.write(json.dumps({"done": req["params"]}) + "\n")
    control.flush()
