"""Run a LIGGGHTS deck as a subprocess: ``liggghts -in DECK -var NAME VALUE ... -log LOG``.

Parameters travel only as ``-var`` pairs (the decks in ``liggghts_inputs/`` declare nothing
else); screen output goes to a file (``-screen none`` segfaults LIGGGHTS 3.8.0 once
``insert/pack`` runs).  A run that exceeds its timeout is killed with its process group.

LIGGGHTS fails in several ways, some of them silent; ``diagnose`` turns each into a reason:

* ``ERROR: ...`` line, exit code 1 (some carry garbage bytes: output is decoded with
  ``errors='replace'``);
* a missing STL file: exit code 1 and, with buffered stdout, no ERROR line (``error->one``
  ends in MPI_Abort, which drops the buffer; we run LIGGGHTS under ``stdbuf -o0`` so that the
  line survives, and name the missing file either way);
* a segfault (signal 11 / exit code 139);
* an unstable run that loses most of its atoms and still exits 0: the final atom count of
  the "Loop time ... with A atoms" lines must stay >= 95 % of the inserted count;
* a deck that ends without printing its ``YDC done`` marker.

Wall plates are written here as ASCII STL (LIGGGHTS cannot generate them).
"""
from __future__ import annotations

import functools
import os
import re
import shutil
import signal
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from yadecal.lab.engines import processes, versions
from yadecal.lab.engines.yade import EngineMissing
from yadecal.lab import resources

DECK_DIR = resources.deck_dir()
ATOM_LOSS_LIMIT = 0.95          # final / inserted atoms below this -> failure
_LOOP = re.compile(r"Loop time of\s+\S+\s+on\s+\d+\s+procs\s+for\s+(\d+)\s+steps\s+with\s+(\d+)\s+atoms")
_YDC = re.compile(r"^YDC (\w+)(.*)$")


@dataclass
class LiggghtsOutcome:
    returncode: int | None          # None when killed at the timeout
    log_tail: str
    wall_time_s: float
    timed_out: bool = False
    failure: str | None = None      # None: the run is fine
    steps: int = 0
    atoms_final: int | None = None
    atoms_inserted: int | None = None
    marks: dict = field(default_factory=dict)   # "YDC stage k=v ..." lines -> {stage: {k: v}}

    @property
    def ok(self) -> bool:
        return self.failure is None


def _decode(path: Path) -> str:
    try:
        return Path(path).read_bytes().decode("utf-8", errors="replace")
    except OSError:
        return ""


def parse_marks(text: str) -> dict:
    """``YDC stage key=value ...`` lines printed by the decks -> {stage: {key: float|str}}."""
    marks: dict = {}
    for line in text.splitlines():
        m = _YDC.match(line.strip())
        if not m:
            continue
        vals = {}
        for tok in m.group(2).split():
            if "=" in tok:
                k, v = tok.split("=", 1)
                try:
                    vals[k] = float(v)
                except ValueError:
                    vals[k] = v
        marks[m.group(1)] = vals
    return marks


def diagnose(returncode: int | None, text: str, *, timed_out: bool = False, wall_time_s: float = 0.0,
             files: tuple = (), atoms_expected: int | None = None) -> tuple[str | None, dict]:
    """(failure reason or None, facts) from an exit code and the screen/log text."""
    loops = [(int(s), int(a)) for s, a in _LOOP.findall(text)]
    marks = parse_marks(text)
    inserted = marks.get("inserted", {}).get("atoms")
    inserted = int(inserted) if inserted is not None else atoms_expected
    facts = {"steps": sum(s for s, _ in loops), "atoms_final": loops[-1][1] if loops else None,
             "atoms_inserted": inserted, "marks": marks}
    if timed_out:
        return f"timed out after {wall_time_s:.0f} s (killed)", facts
    if returncode is not None and (returncode < 0 or returncode >= 128):
        sig = -returncode if returncode < 0 else returncode - 128
        name = signal.Signals(sig).name if sig in signal.Signals._value2member_map_ else str(sig)
        what = "segmentation fault" if sig == signal.SIGSEGV else "killed by a signal"
        return f"LIGGGHTS crashed: {what} ({name}, exit code {returncode})", facts
    errors = [ln.strip() for ln in text.splitlines() if ln.strip().startswith("ERROR")]
    if returncode not in (0, None):
        missing = [str(f) for f in files if str(f).lower().endswith(".stl") and not Path(f).exists()]
        if missing:     # with buffered stdout the ERROR line of error->one() is lost
            return (f"missing STL file {missing[0]} (LIGGGHTS exited with code {returncode}, "
                    + (errors[0] if errors else "no ERROR line") + ")"), facts
    if errors:
        return f"LIGGGHTS {errors[0]}", facts
    if returncode not in (0, None):
        return f"LIGGGHTS exited with code {returncode} without an ERROR line", facts
    final = facts["atoms_final"]
    if inserted and final is not None and final < ATOM_LOSS_LIMIT * inserted:
        return (f"atom loss: {final} of {inserted} particles left ({100 * final / inserted:.0f} %); "
                "the run was unstable (time step, velocities or overlaps too large)"), facts
    if "done" not in marks:
        return "the deck ended without its completion marker (YDC done)", facts
    return None, facts


@dataclass
class LiggghtsEngine:
    executable: str = "liggghts"
    timeout: float = 1800.0

    @property
    def path(self) -> str:
        found = shutil.which(self.executable)
        if not found:
            raise EngineMissing(
                f"LIGGGHTS executable {self.executable!r} not found: install Debian's liggghts "
                "package (apt-get install liggghts)")
        return found

    @functools.cached_property
    def version(self) -> str:
        """``3.8.0`` from the banner of ``liggghts -h`` (which exits with code 1), asked once
        per installed executable (engines/versions.py)."""
        def ask():
            import tempfile
            with tempfile.TemporaryDirectory() as tmp:      # LIGGGHTS writes log.liggghts into its cwd
                out = subprocess.run([self.path, "-log", "none", "-h"], capture_output=True, timeout=120, cwd=tmp)
            text = out.stdout.decode("utf-8", errors="replace")
            m = re.search(r"LIGGGHTS-PUBLIC\s+([\d.]+)", text)
            return m.group(1) if m else "unknown"
        return versions.cached_version(self.path, ask)

    def run_deck(self, deck: str | Path, variables: dict, workdir: str | Path,
                 timeout: float | None = None, atoms_expected: int | None = None) -> LiggghtsOutcome:
        """Run ``deck`` with ``-var`` pairs in ``workdir``; never raises on a failed run."""
        workdir = Path(workdir)
        workdir.mkdir(parents=True, exist_ok=True)
        deck = Path(deck)
        if not deck.is_absolute():
            deck = DECK_DIR / deck
        screen, log = workdir / "screen.txt", workdir / "log.liggghts"
        variables = dict({"deck_dir": str(DECK_DIR)}, **variables)
        # unbuffered: an error->one() ends in MPI_Abort, which loses buffered ERROR lines
        stdbuf = shutil.which("stdbuf")
        cmd = ([stdbuf, "-o0", "-e0"] if stdbuf else []) + [self.path, "-in", str(deck), "-log", str(log),
                                                             "-echo", "none"]
        for name, value in variables.items():
            cmd += ["-var", str(name), _format(value)]
        (workdir / "command.txt").write_text(" ".join(cmd) + "\n")
        t0 = time.perf_counter()
        with open(screen, "wb") as fh:
            proc = subprocess.Popen(cmd, cwd=workdir, stdout=fh, stderr=subprocess.STDOUT,
                                    stdin=subprocess.DEVNULL, start_new_session=True,
                                    env=dict(os.environ, OMP_NUM_THREADS="1"))
            processes.started(proc)         # an interrupt can stop it (engines/processes.py)
            try:
                rc, timed_out = proc.wait(timeout=timeout or self.timeout), False
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
                rc, timed_out = None, True
            finally:
                processes.ended(proc)
        wall = time.perf_counter() - t0
        text = _decode(screen)
        files = tuple(v for v in variables.values() if isinstance(v, (str, Path)))
        failure, facts = diagnose(rc, text, timed_out=timed_out, wall_time_s=wall, files=files,
                                  atoms_expected=atoms_expected)
        tail = "\n".join(text.splitlines()[-40:])
        return LiggghtsOutcome(rc, tail, wall, timed_out, failure, **facts)


def _format(value) -> str:
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return repr(value)
    return str(value)


# ------------------------------------------------------------------------------------------
# Wall plates
# ------------------------------------------------------------------------------------------
def plate_stl(path: str | Path, axis: str, position: float, lo: tuple[float, float],
              hi: tuple[float, float], name: str = "plate") -> Path:
    """An ASCII STL rectangle normal to ``axis`` ('x', 'y' or 'z') at ``position``, spanning
    ``lo``..``hi`` in the other two axes (in x, y, z order), as two triangles."""
    a = "xyz".index(axis)
    others = [i for i in range(3) if i != a]
    if not (hi[0] > lo[0] and hi[1] > lo[1]):
        raise ValueError(f"plate {name}: empty span {lo}..{hi}")
    corners = np.zeros((4, 3))
    corners[:, a] = position
    corners[:, others[0]] = [lo[0], hi[0], hi[0], lo[0]]
    corners[:, others[1]] = [lo[1], lo[1], hi[1], hi[1]]
    normal = np.zeros(3)
    normal[a] = 1.0
    lines = [f"solid {name}"]
    for tri in ((0, 1, 2), (0, 2, 3)):
        lines.append(f"  facet normal {normal[0]:g} {normal[1]:g} {normal[2]:g}")
        lines.append("    outer loop")
        lines += [f"      vertex {corners[i, 0]:.10g} {corners[i, 1]:.10g} {corners[i, 2]:.10g}" for i in tri]
        lines.append("    endloop")
        lines.append("  endfacet")
    lines.append(f"endsolid {name}")
    path = Path(path)
    path.write_text("\n".join(lines) + "\n")
    return path


def box_plates(directory: str | Path, lo, hi, margin_lateral: float, margin_top: float,
               names=("bot", "top", "xlo", "xhi", "ylo", "yhi")) -> dict:
    """Six plates on the faces of the box lo..hi (z up).  Lateral plates overhang by
    ``margin_lateral`` sideways and reach ``margin_top`` above the top face so that the
    box stays closed while the plates move; returns {name: path}."""
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    (x0, y0, z0), (x1, y1, z1) = lo, hi
    m, t = margin_lateral, margin_top
    spec = {"bot": ("z", z0, (x0 - m, y0 - m), (x1 + m, y1 + m)),
            "top": ("z", z1, (x0 - m, y0 - m), (x1 + m, y1 + m)),
            "xlo": ("x", x0, (y0 - m, z0 - m), (y1 + m, z1 + t)),
            "xhi": ("x", x1, (y0 - m, z0 - m), (y1 + m, z1 + t)),
            "ylo": ("y", y0, (x0 - m, z0 - m), (x1 + m, z1 + t)),
            "yhi": ("y", y1, (x0 - m, z0 - m), (x1 + m, z1 + t))}
    return {n: plate_stl(d / f"{n}.stl", *spec[n], name=n) for n in names}
