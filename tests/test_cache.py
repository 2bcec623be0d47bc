"""The shared on-disk cache: its root, keys and atomic writes."""

from __future__ import annotations

import os
import stat
import threading
from pathlib import Path

import pytest

from codesign import cache


def test_cache_dir_follows_the_environment(monkeypatch, tmp_path) -> None:
    monkeypatch.setenv("CODESIGN_CACHE", str(tmp_path))
    assert cache.cache_dir("labo") == tmp_path / "labo"
    monkeypatch.delenv("CODESIGN_CACHE")
    assert cache.cache_dir("objects") == Path.home() / ".cache" / "codesign" / "objects"


def test_key_digest_ignores_key_order_and_sees_values() -> None:
    assert cache.key_digest({"a": 1, "b": 2}) == cache.key_digest({"b": 2, "a": 1})
    assert cache.key_digest({"a": 1}) != cache.key_digest({"a": 2})
    assert len(cache.key_digest({"a": 1})) == 20


def test_write_atomic_leaves_the_file_or_nothing(tmp_path) -> None:
    target = tmp_path / "deep" / "entry.bin"
    cache.write_atomic(target, lambda tmp: tmp.write_bytes(b"done"))
    assert target.read_bytes() == b"done"

    def half_written(tmp: Path) -> None:
        tmp.write_bytes(b"half")
        raise RuntimeError("killed mid-write")

    with pytest.raises(RuntimeError):
        cache.write_atomic(target, half_written)
    assert target.read_bytes() == b"done" and sorted(p.name for p in target.parent.iterdir()) == [
        "entry.bin"]


def test_write_atomic_gives_a_plain_files_permissions(tmp_path) -> None:
    old = os.umask(0o022)
    try:
        path = cache.write_atomic(tmp_path / "a.json", lambda tmp: tmp.write_text("{}"))
    finally:
        os.umask(old)
    assert stat.S_IMODE(path.stat().st_mode) == 0o644


def test_atomic_dir_keeps_the_first_complete_copy(tmp_path) -> None:
    final = tmp_path / "obj"
    with cache.atomic_dir(final) as tmp:
        (tmp / "meta.json").write_text("first")
    with cache.atomic_dir(final) as tmp:  # another process finished first: ours is dropped
        (tmp / "meta.json").write_text("second")
    assert (final / "meta.json").read_text() == "first"
    assert [p.name for p in tmp_path.iterdir()] == ["obj"]


def _replace_while_reading(final: Path, times: int) -> list[str]:
    """Replace ``final`` by a fresh copy ``times`` times (``atomic_dir(replace=True)``)
    while a thread reads it; return what the reader found missing."""
    missing: list[str] = []
    done = threading.Event()

    def read() -> None:
        while not done.is_set():
            try:
                (final / "meta.json").read_text()
            except FileNotFoundError as err:
                missing.append(str(err))

    reader = threading.Thread(target=read)
    reader.start()
    try:
        for i in range(times):
            with cache.atomic_dir(final, replace=True) as tmp:
                (tmp / "meta.json").write_text(f"copy {i}")
    finally:
        done.set()
        reader.join()
    return missing


def test_atomic_dir_replace_swaps_a_damaged_entry_in_one_step(tmp_path) -> None:
    """A reader never finds the entry missing while it is replaced, over 300 replacements
    (the replaced copies are removed); the fallback that renames the old one aside first
    gives the same folders, with a gap."""
    final = tmp_path / "obj"
    final.mkdir()
    (final / "meta.json").write_text("damaged")
    assert _replace_while_reading(final, 300) == []
    assert (final / "meta.json").read_text() == "copy 299"
    assert [p.name for p in tmp_path.iterdir()] == ["obj"]


def test_swap_dirs_without_the_system_call_still_swaps(tmp_path, monkeypatch) -> None:
    monkeypatch.setattr(cache, "_native_swap", lambda a, b: None)
    a, b = tmp_path / "a", tmp_path / "b"
    for folder in (a, b):
        folder.mkdir()
        (folder / "name").write_text(folder.name)
    cache.swap_dirs(a, b)
    assert (a / "name").read_text() == "b" and (b / "name").read_text() == "a"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a", "b"]
