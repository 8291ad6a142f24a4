"""An engine's version is asked once per installed executable (engines/versions.py): a cached
`yadecal run` must not start YADE just to read its version."""
import os

from yadecal.lab.engines import versions


def test_the_version_is_asked_once_and_again_when_the_executable_changes(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    exe = tmp_path / "engine"
    exe.write_text("#!/bin/sh\necho 1.0\n")
    asked = []

    def ask(answer):
        def f():
            asked.append(answer)
            return answer
        return f

    assert versions.cached_version(str(exe), ask("1.0")) == "1.0"
    assert versions.cached_version(str(exe), ask("never asked")) == "1.0"
    assert asked == ["1.0"]
    assert versions.cache_file().is_file()
    exe.write_text("#!/bin/sh\necho 2.0 and longer\n")          # another install: asked again
    os.utime(exe, ns=(1, 2))
    assert versions.cached_version(str(exe), ask("2.0")) == "2.0"
    assert asked == ["1.0", "2.0"]


def test_unknown_answers_and_unusable_caches_are_not_kept(tmp_path, monkeypatch):
    exe = tmp_path / "engine"
    exe.write_text("x")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    calls = []
    assert versions.cached_version(str(exe), lambda: calls.append(1) or "unknown") == "unknown"
    assert versions.cached_version(str(exe), lambda: calls.append(1) or "unknown") == "unknown"
    assert len(calls) == 2
    (tmp_path / "file").write_text("not a folder")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "file"))     # cannot be written: asked every time
    assert versions.cached_version(str(exe), lambda: "3.0") == "3.0"
    assert versions.cached_version(str(tmp_path / "missing"), lambda: "4.0") == "4.0"
