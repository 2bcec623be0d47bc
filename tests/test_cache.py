"""The shared on-disk cache: its root, keys and atomic writes."""

from __future__ import annotations

import os
import stat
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
