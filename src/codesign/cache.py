"""The on-disk cache that generated objects and LABO's pretrained networks share.

Everything lives under one root, ``$CODESIGN_CACHE`` if set, else ``~/.cache/codesign``,
one folder per kind (``objects``, ``labo``). Entries are keyed by a digest of what made
them and written atomically, so concurrent runs may race to write one without ever
reading (or leaving) a half-written entry.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import shutil
import tempfile
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path

ENV_VAR = "CODESIGN_CACHE"


def cache_dir(kind: str) -> Path:
    """``$CODESIGN_CACHE/<kind>`` if that variable is set, else ``~/.cache/codesign/<kind>``."""
    root = os.environ.get(ENV_VAR)
    return (Path(root) if root else Path.home() / ".cache" / "codesign") / kind


def key_digest(key: Mapping[str, object], length: int = 20) -> str:
    """The first ``length`` hex digits of the SHA-256 of ``key`` as sorted JSON."""
    return hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:length]


def write_atomic(path: Path, write: Callable[[Path], None]) -> Path:
    """Write a file through ``write(temporary path)``, fsync it and rename it to ``path``.

    The temporary file (``.<name>.<random>.tmp`` beside ``path``) is unique, so concurrent
    writers never share one; a reader sees the old file or the whole new one. Returns
    ``path``.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    tmp = Path(name)
    try:
        write(tmp)
        fd = os.open(tmp, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


@contextlib.contextmanager
def atomic_dir(final: Path, marker: str = "meta.json") -> Iterator[Path]:
    """Yield a temporary sibling of ``final``; rename it to ``final`` when the body ends.

    If another process created ``final`` meanwhile (it holds ``marker``), its copy is
    kept and ours dropped.
    """
    tmp = Path(tempfile.mkdtemp(prefix=f".tmp-{final.name}-", dir=final.parent))
    try:
        yield tmp
        tmp.chmod(0o755)  # mkdtemp makes it private; the cache is readable like any folder
        try:
            os.rename(tmp, final)
        except OSError:
            if not (final / marker).exists():
                raise
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
