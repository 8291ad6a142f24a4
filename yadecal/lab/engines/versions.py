"""An engine's version, asked once per installed executable.

Asking costs a process start (``yade --version`` starts YADE: about 0.5 s idle, more under
load), and every store key holds the engine version, so a cached ``yadecal run`` would pay it
each time.  The answer is kept in ``$XDG_CACHE_HOME/yadecal/engine_versions.json`` (default
``~/.cache``), keyed by the executable's real path, size and modification time: installing
another version of the package replaces the file, which asks again.  A cache that cannot be
read or written is ignored (the engine is then asked every time).
"""
from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Callable


def cache_file() -> Path:
    root = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(root) / "yadecal" / "engine_versions.json"


def _key(executable: str) -> str:
    real = os.path.realpath(executable)
    st = os.stat(real)
    return f"{real}|{st.st_size}|{st.st_mtime_ns}"


def _read(path: Path) -> dict:
    try:
        data = json.loads(path.read_text())
        return data if isinstance(data, dict) else {}
    except (OSError, ValueError):
        return {}


def cached_version(executable: str, ask: Callable[[], str]) -> str:
    """The version of ``executable``: from the cache, or ``ask()`` and remember the answer
    (not an ``unknown`` one, which is asked again next time)."""
    try:
        key = _key(executable)
    except OSError:
        return ask()
    path = cache_file()
    known = _read(path)
    if key in known:
        return known[key]
    version = ask()
    if version != "unknown":
        known = {k: v for k, v in _read(path).items() if os.path.exists(k.split("|", 1)[0])}
        known[key] = version
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            with tempfile.NamedTemporaryFile("w", dir=path.parent, delete=False, suffix=".tmp") as f:
                json.dump(known, f, indent=1)
            os.replace(f.name, path)
        except OSError:
            pass
    return version
