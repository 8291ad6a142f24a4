"""The run store: one SQLite file (plus a folder of run directories) shared by every command.

A run is keyed by a content hash of everything that determines its result (scene template,
model, micro-parameters, test conditions, specimen, seeds, numerics, engine version), so a
repeated run is a lookup.  Default location: the user's cache directory; override with
``--store`` or the ``YADECAL_STORE`` environment variable.

Failed runs are stored too, with their reason and the tail of the engine's log, in one of
three kinds (``classify``):

* ``environment`` — killed, interrupted, timed out, stalled, disk full, engine missing: the
  machine failed, not the model.  Such a record is never served: the next call that needs the
  run computes it again.
* ``physics`` — non-finite values (``nan``), a specimen that fell apart, a result that is not
  quasi-static, a sample that could not be consolidated: the model failed; kept and served.
* ``error`` — the engine or scene failed in a way the same input repeats (a crash, an
  exception in the scene): kept and served.

``yadecal store`` lists, retries and forgets failures (by run, by reason, or all).  Kinds and
reasons live in their own table (``failures``); the ``runs`` table keeps its first layout, so
an older yadecal can still use the store, and a failure it records without a kind is
classified from its message when this version next opens the store.

A run in flight is *claimed* (table ``claims``: key, host, pid, process start time,
heartbeat), so that a second command on the same store waits for the first one's run instead
of computing it again.  A claim whose process is gone (same host: the pid is dead or reused;
another host: no heartbeat for ``STALE_HEARTBEAT_S``) is taken over.

Errors of the store itself (a folder that cannot be written, a missing parent folder, a file
that is not a SQLite database, a full disk) raise ``StoreError`` with one sentence.
"""
from __future__ import annotations

import errno
import hashlib
import json
import os
import re
import socket
import sqlite3
import threading
import time
from contextlib import contextmanager
from pathlib import Path

import platformdirs

COLUMNS = ("key", "status", "test", "model", "engine", "request", "properties", "curve", "message",
           "log_tail", "wall_time_s", "dem_time_s", "created")
# The runs table keeps the layout of the first stores, so that older yadecal versions can still
# use a store this one has opened; the kind and reason of a failure live in their own table.
SCHEMA = """
CREATE TABLE IF NOT EXISTS runs (
    key TEXT PRIMARY KEY,
    status TEXT NOT NULL,            -- ok | failed
    test TEXT, model TEXT, engine TEXT,
    request TEXT NOT NULL,           -- JSON: what was asked
    properties TEXT,                 -- JSON: SI units
    curve TEXT,                      -- path of the curve CSV
    message TEXT, log_tail TEXT,
    wall_time_s REAL, dem_time_s REAL,
    created REAL
);
CREATE TABLE IF NOT EXISTS failures (
    key TEXT PRIMARY KEY,            -- a failed run of the runs table
    kind TEXT NOT NULL,              -- environment | physics | error
    reason TEXT NOT NULL,            -- e.g. timed_out, interrupted, nan (see REASONS)
    created REAL                     -- the run record's created time it classifies
);
CREATE TABLE IF NOT EXISTS claims (
    key TEXT PRIMARY KEY,            -- a run in flight
    host TEXT NOT NULL, pid INTEGER NOT NULL,
    started REAL,                    -- the claiming process's start time (pid reuse check)
    heartbeat REAL NOT NULL
);
"""

# reason -> kind.  Environment failures are retried on the next call that needs the run.
REASONS = {
    "killed": "environment", "interrupted": "environment", "timed_out": "environment",
    "stalled": "environment", "disk_full": "environment", "engine_missing": "environment",
    "nan": "physics", "fell_apart": "physics", "not_quasi_static": "physics",
    "not_consolidated": "physics",
    "crashed": "error", "error": "error",
    "cancelled": "environment",       # never started (an interrupt came first): not stored
}
KINDS = ("environment", "physics", "error")

# The one rule that reads a failure message (ours, the scene's or the engine's log) as a reason.
_PATTERNS = [
    ("interrupted", r"\binterrupted\b"),
    ("disk_full", r"no space left on device|disk is full|disk full|errno 28\b|\benospc\b"),
    ("engine_missing", r"executable .* not found|enginemissing"),
    ("timed_out", r"\btimed out\b"),
    ("stalled", r"\bstalled\b"),
    ("killed", r"exited with code -(9|15|2|1|3)\b|\((sigkill|sigterm|sigint|sighup)\b|killed by signal"),
    ("fell_apart", r"fell apart|atom loss|falls apart"),
    ("not_quasi_static", r"not quasi-static|non-quasi-static"),
    ("not_consolidated", r"consolidation did not reach"),
    ("nan", r"non-finite|not finite|\bnan\b|floatingpointerror"),
    ("crashed", r"without writing result\.json|crashed|segmentation fault|exited with code"),
]
STALE_HEARTBEAT_S = 120.0        # a claim from another host with no heartbeat for this long is stale
HEARTBEAT_S = 20.0
WAIT_POLL_S = 0.5


class StoreError(RuntimeError):
    """The run store cannot be opened, read or written (one sentence, naming the store)."""


def classify(message: str, log_tail: str = "") -> tuple[str, str]:
    """(kind, reason) of a failure from its message (and the engine's log tail)."""
    text = f"{message}\n{log_tail}".lower()
    head = (message or "").lower()
    for reason, pattern in _PATTERNS:
        # the message decides; the log tail only for what a message cannot know (a full disk)
        if re.search(pattern, head) or (reason == "disk_full" and re.search(pattern, text)):
            return REASONS[reason], reason
    return "error", "error"


def failure_of_exception(exc: BaseException) -> str | None:
    """The reason an exception of our own I/O implies, if it is one of the environment's."""
    if isinstance(exc, OSError) and exc.errno in (errno.ENOSPC, errno.EDQUOT):
        return "disk_full"
    if isinstance(exc, sqlite3.OperationalError) and "full" in str(exc):
        return "disk_full"
    if type(exc).__name__ == "EngineMissing":
        return "engine_missing"
    return None


def default_root() -> Path:
    env = os.environ.get("YADECAL_STORE")
    return Path(env) if env else Path(platformdirs.user_cache_dir("yadecal"))


def content_key(payload: dict) -> str:
    return hashlib.sha256(json.dumps(payload, sort_keys=True, default=str).encode()).hexdigest()[:24]


def process_start_time(pid: int) -> float | None:
    """Start time of a process in clock ticks since boot (Linux /proc), to tell a reused pid."""
    try:
        return float(Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[19])
    except (OSError, IndexError, ValueError):
        return None


def process_alive(pid: int, started: float | None) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        pass                      # someone else's process: alive
    now = process_start_time(pid)
    return started is None or now is None or now == started


class RunStore:
    def __init__(self, root: Path | str | None = None):
        given = root is not None and str(root) != ""
        self.root = (Path(root) if given else default_root()).resolve()   # YADE runs in other folders
        self.db_path = self.root / "runs.sqlite"
        self.host = socket.gethostname()
        self._open(require_parent=given)

    # -- opening -------------------------------------------------------------------------
    def _open(self, require_parent: bool) -> None:
        where = f"run store {self.root}"
        if self.root.exists() and not self.root.is_dir():
            raise StoreError(f"{where} is a file, not a folder: choose another --store")
        if require_parent and not self.root.exists() and not self.root.parent.is_dir():
            raise StoreError(f"{where}: its parent folder {self.root.parent} does not exist "
                             "(create it first or choose another --store)")
        try:
            self.root.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise StoreError(f"{where} cannot be created: {exc.strerror or exc}") from None
        if not os.access(self.root, os.W_OK | os.X_OK):
            raise StoreError(f"{where} is read-only for this user: choose another --store "
                             "(or YADECAL_STORE)")
        try:
            with self._connect() as db:
                db.executescript(SCHEMA)
                self._migrate(db)
        except sqlite3.DatabaseError as exc:
            text = str(exc)
            if "not a database" in text or "malformed" in text or "corrupt" in text:
                raise StoreError(f"{where}: {self.db_path.name} is not a readable SQLite database "
                                 f"({text}); move it aside to start a fresh store") from None
            if "full" in text:
                raise StoreError(f"{where}: the disk is full ({text})") from None
            raise StoreError(f"{where} cannot be opened: {text}") from None

    def _migrate(self, db) -> None:
        """Classify the failures recorded without a kind (by an older yadecal, or before this
        version) from their messages; drop classifications of runs that are gone or ok."""
        rows = db.execute("SELECT r.key, r.message, r.log_tail, r.created FROM runs r "
                          "LEFT JOIN failures f ON f.key = r.key WHERE r.status != 'ok' "
                          "AND (f.key IS NULL OR f.created IS NOT r.created)").fetchall()
        for key, message, log_tail, created in rows:
            kind, reason = classify(message or "", log_tail or "")
            db.execute("INSERT OR REPLACE INTO failures VALUES (?,?,?,?)", (key, kind, reason, created))
        db.execute("DELETE FROM failures WHERE key NOT IN (SELECT key FROM runs WHERE status != 'ok')")

    @contextmanager
    def _connect(self):
        """A connection that commits on success, always closes, and turns SQLite's errors about
        the disk or the file into StoreError."""
        db = None
        try:
            db = sqlite3.connect(self.db_path, timeout=60)
            db.row_factory = sqlite3.Row
            with db:
                yield db
        except sqlite3.OperationalError as exc:
            text = str(exc)
            if "full" in text:
                raise StoreError(f"run store {self.root}: the disk is full ({text}); free space "
                                 "and run the command again (finished runs are kept)") from None
            if "readonly" in text or "read-only" in text or "unable to open" in text:
                raise StoreError(f"run store {self.root} cannot be written ({text})") from None
            raise
        finally:
            if db is not None:
                db.close()

    # -- records -------------------------------------------------------------------------
    def run_dir(self, key: str) -> Path:
        d = self.root / "runs" / key[:2] / key
        d.mkdir(parents=True, exist_ok=True)
        return d

    def get(self, key: str) -> dict | None:
        """The stored record of a run (whatever its status), or None."""
        with self._connect() as db:
            row = db.execute("SELECT r.*, f.kind AS failure_kind, f.reason AS reason, f.created AS classified "
                             "FROM runs r LEFT JOIN failures f ON f.key = r.key WHERE r.key = ?",
                             (key,)).fetchone()
        if row is None:
            return None
        rec = dict(row)
        if rec["status"] == "ok":
            rec["failure_kind"] = rec["reason"] = None
        elif rec["failure_kind"] is None or rec.pop("classified") != rec["created"]:
            rec["failure_kind"], rec["reason"] = classify(rec["message"] or "", rec["log_tail"] or "")
        rec.pop("classified", None)
        rec["request"] = json.loads(rec["request"])
        rec["properties"] = json.loads(rec["properties"] or "{}")
        return rec

    def reusable(self, key: str) -> dict | None:
        """The record to serve for a run, or None when it must be computed (absent, or a failure
        of the environment, which the next call retries)."""
        rec = self.get(key)
        if rec is None or (rec["status"] != "ok" and rec.get("failure_kind") == "environment"):
            return None
        return rec

    def put(self, key: str, *, status: str, request: dict, properties: dict | None = None,
            curve: str | None = None, message: str = "", log_tail: str = "",
            wall_time_s: float = 0.0, dem_time_s: float = 0.0, engine: str = "",
            reason: str | None = None) -> None:
        """Record a run; a failure gets its kind and reason (``classify`` unless ``reason``)."""
        kind = None
        if status != "ok":
            kind, reason = (REASONS[reason], reason) if reason else classify(message, log_tail)
        else:
            reason = None
        created = time.time()
        values = (key, status, request.get("test"), request.get("model"), engine,
                  json.dumps(request, sort_keys=True), json.dumps(properties or {}), curve,
                  message, log_tail, wall_time_s, dem_time_s, created)
        with self._connect() as db:
            db.execute(f"INSERT OR REPLACE INTO runs ({', '.join(COLUMNS)}) "
                       f"VALUES ({', '.join('?' * len(COLUMNS))})", values)
            if kind is None:
                db.execute("DELETE FROM failures WHERE key = ?", (key,))
            else:
                db.execute("INSERT OR REPLACE INTO failures VALUES (?,?,?,?)", (key, kind, reason, created))

    def delete(self, key: str) -> None:
        with self._connect() as db:
            db.execute("DELETE FROM runs WHERE key = ?", (key,))
            db.execute("DELETE FROM failures WHERE key = ?", (key,))

    def summary(self) -> dict:
        """Runs by status, failures split by kind: {"ok": n, "failed (physics)": m, ...}."""
        with self._connect() as db:
            rows = db.execute("SELECT r.status, f.kind, COUNT(*) FROM runs r LEFT JOIN failures f "
                              "ON f.key = r.key GROUP BY r.status, f.kind").fetchall()
        return {(r[0] if r[0] == "ok" else f"{r[0]} ({r[1] or 'error'})"): r[2] for r in rows}

    # -- failures ------------------------------------------------------------------------
    def failures(self, limit: int | None = 20, *, key: str | None = None, reason: str | None = None,
                 kind: str | None = None) -> list[dict]:
        """Failed runs, newest first, optionally one run (a key or its unique prefix), one
        reason or one kind."""
        sql, args = ("SELECT r.key, r.test, r.model, r.engine, r.message, f.kind AS failure_kind, "
                     "f.reason AS reason, r.created FROM runs r LEFT JOIN failures f ON f.key = r.key "
                     "WHERE r.status != 'ok'"), []
        if key:
            sql += " AND substr(r.key, 1, ?) = ?"
            args += [len(key), key]
        if reason:
            sql += " AND f.reason = ?"
            args.append(reason)
        if kind:
            sql += " AND f.kind = ?"
            args.append(kind)
        sql += " ORDER BY r.created DESC"
        if limit:
            sql += f" LIMIT {int(limit)}"
        with self._connect() as db:
            return [dict(r) for r in db.execute(sql, args).fetchall()]

    def forget(self, keys) -> int:
        """Delete the records of these failed runs (the next call computes them); returns how many."""
        n = 0
        with self._connect() as db:
            for k in keys:
                n += db.execute("DELETE FROM runs WHERE key = ? AND status != 'ok'", (k,)).rowcount
                db.execute("DELETE FROM failures WHERE key = ?", (k,))
        return n

    # -- claims on runs in flight --------------------------------------------------------
    def claim(self, key: str) -> bool:
        """Claim a run for this process; False when a live process holds it.  A stale claim
        (its process gone) is taken over."""
        me = (self.host, os.getpid(), process_start_time(os.getpid()))
        with self._connect() as db:
            db.execute("BEGIN IMMEDIATE")
            row = db.execute("SELECT host, pid, started, heartbeat FROM claims WHERE key = ?",
                             (key,)).fetchone()
            if row is not None and not self._stale(row) and (row[0], row[1]) != me[:2]:
                return False
            if row is not None and (row[0], row[1]) == me[:2] and key in _HELD.get(self.db_path, {}):
                return False                               # another thread of this process
            db.execute("INSERT OR REPLACE INTO claims VALUES (?,?,?,?,?)", (key, *me, time.time()))
            _heartbeat(self).hold(key)          # before the commit: no other thread sees it unheld
        return True

    def release(self, key: str) -> None:
        _heartbeat(self).drop(key)
        with self._connect() as db:
            db.execute("DELETE FROM claims WHERE key = ? AND host = ? AND pid = ?",
                       (key, self.host, os.getpid()))

    def claim_holder(self, key: str) -> dict | None:
        with self._connect() as db:
            row = db.execute("SELECT host, pid, started, heartbeat FROM claims WHERE key = ?",
                             (key,)).fetchone()
        return None if row is None else dict(row)

    def _stale(self, row) -> bool:
        host, pid, started, beat = row[0], row[1], row[2], row[3]
        if host == self.host:
            return not process_alive(int(pid), started)
        return time.time() - float(beat) > STALE_HEARTBEAT_S

    def wait_for(self, key: str, cancelled=lambda: False) -> str:
        """Wait while another live process holds the claim on ``key``: "free" when it is
        released or stale (the caller claims it then), "cancelled" if ``cancelled()``."""
        while True:
            holder = self.claim_holder(key)
            if holder is None or self._stale((holder["host"], holder["pid"], holder["started"],
                                              holder["heartbeat"])):
                return "free"
            if cancelled():
                return "cancelled"
            time.sleep(WAIT_POLL_S)


# One heartbeat thread per process and store file keeps this process's claims fresh (they
# matter to other hosts sharing the store; on one host the pid check decides).
_HELD: dict[Path, dict] = {}
_HEART: dict[Path, "_Heartbeat"] = {}
_HEART_LOCK = threading.Lock()


class _Heartbeat:
    def __init__(self, store: RunStore):
        self.store, self.held = store, _HELD.setdefault(store.db_path, {})
        self.thread: threading.Thread | None = None

    def hold(self, key):
        with _HEART_LOCK:
            self.held[key] = True
            if self.thread is None or not self.thread.is_alive():
                self.thread = threading.Thread(target=self._beat, daemon=True, name="yadecal-claims")
                self.thread.start()

    def drop(self, key):
        with _HEART_LOCK:
            self.held.pop(key, None)

    def _beat(self):
        while True:
            time.sleep(HEARTBEAT_S)
            with _HEART_LOCK:
                keys = list(self.held)
            if not keys:
                continue
            try:
                with self.store._connect() as db:
                    db.executemany("UPDATE claims SET heartbeat = ? WHERE key = ? AND pid = ?",
                                   [(time.time(), k, os.getpid()) for k in keys])
            except (StoreError, sqlite3.Error):
                pass            # the next beat tries again; a missed beat only matters to other hosts


def _heartbeat(store: RunStore) -> _Heartbeat:
    with _HEART_LOCK:
        hb = _HEART.get(store.db_path)
        if hb is None or hb.store.db_path != store.db_path:
            hb = _HEART[store.db_path] = _Heartbeat(store)
        return hb
