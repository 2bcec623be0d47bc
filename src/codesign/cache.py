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


def write_atomic(path: Path, write: Callable[[Path], None]) -> None:
    """Write a file through ``write(temporary path)`` and rename it to ``path`` (the
    temporary file is named by the process, so concurrent writers never share one)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".tmp-{path.name}-{os.getpid()}")
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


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
