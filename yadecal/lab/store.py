"""The run store: one SQLite file (plus a folder of run directories) shared by every command.

A run is keyed by a content hash of everything that determines its result (scene template,
model, micro-parameters, test conditions, specimen, seeds, numerics, engine version), so a
repeated run is a lookup.  Failed runs are stored too, with their reason and the tail of the
engine's log.  Default location: the user's cache directory; override with ``--store`` or
the ``YADECAL_STORE`` environment variable.
"""
from __future__ import annotations

import hashlib
import json
import os
import sqlite3
import time
from pathlib import Path

import platformdirs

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
)"""


def default_root() -> Path:
    env = os.environ.get("YADECAL_STORE")
    return Path(env) if env else Path(platformdirs.user_cache_dir("yadecal"))


def content_key(payload: dict) -> str:
    return hashlib.sha256(json.dumps(payload, sort_keys=True, default=str).encode()).hexdigest()[:24]


class RunStore:
    def __init__(self, root: Path | str | None = None):
        self.root = (Path(root) if root else default_root()).resolve()   # YADE runs in other folders
        self.root.mkdir(parents=True, exist_ok=True)
        self.db_path = self.root / "runs.sqlite"
        with self._connect() as db:
            db.execute(SCHEMA)

    def _connect(self):
        db = sqlite3.connect(self.db_path, timeout=60)
        db.row_factory = sqlite3.Row
        return db

    def run_dir(self, key: str) -> Path:
        d = self.root / "runs" / key[:2] / key
        d.mkdir(parents=True, exist_ok=True)
        return d

    def get(self, key: str) -> dict | None:
        with self._connect() as db:
            row = db.execute("SELECT * FROM runs WHERE key = ?", (key,)).fetchone()
        if row is None:
            return None
        rec = dict(row)
        rec["request"] = json.loads(rec["request"])
        rec["properties"] = json.loads(rec["properties"] or "{}")
        return rec

    def put(self, key: str, *, status: str, request: dict, properties: dict | None = None,
            curve: str | None = None, message: str = "", log_tail: str = "",
            wall_time_s: float = 0.0, dem_time_s: float = 0.0, engine: str = "") -> None:
        with self._connect() as db:
            db.execute(
                "INSERT OR REPLACE INTO runs VALUES (?,?,?,?,?,?,?,?,?,?,?,?,?)",
                (key, status, request.get("test"), request.get("model"), engine,
                 json.dumps(request, sort_keys=True), json.dumps(properties or {}), curve,
                 message, log_tail, wall_time_s, dem_time_s, time.time()))

    def delete(self, key: str) -> None:
        with self._connect() as db:
            db.execute("DELETE FROM runs WHERE key = ?", (key,))

    def summary(self) -> dict:
        with self._connect() as db:
            rows = db.execute("SELECT status, COUNT(*) FROM runs GROUP BY status").fetchall()
        return {r[0]: r[1] for r in rows}

    def failures(self, limit: int = 20) -> list[dict]:
        with self._connect() as db:
            rows = db.execute("SELECT key, test, message FROM runs WHERE status = 'failed' "
                              "ORDER BY created DESC LIMIT ?", (limit,)).fetchall()
        return [dict(r) for r in rows]
