"""The on-disk cache that generated objects and LABO's pretrained networks share.

Everything lives under one root, ``$CODESIGN_CACHE`` if set, else ``~/.cache/codesign``,
one folder per kind (``objects``, ``labo``). Entries are keyed by a digest of what made
them and written atomically, so concurrent runs may race to write one without ever
reading (or leaving) a half-written entry. An entry also carries the digest of its own
content, checked when it is read: one damaged afterwards (a truncated copy, a full disk)
is rebuilt with a warning, never trusted: the rebuilt entry replaces it in one atomic
step (``atomic_dir(replace=True)``), so a reader sees the old entry or the new one, never
none; temporary files a killed writer left are removed once they are an hour old
(``remove_stale``).
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import hashlib
import json
import os
import shutil
import tempfile
import time
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path

ENV_VAR = "CODESIGN_CACHE"
STALE_AFTER = 3600.0  # s: a temporary file or folder this old has lost its writer


class CorruptEntry(ValueError):
    """A cache entry that fails its check (digest, size or parse); it must be rebuilt."""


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
    writers never share one; a reader sees the old file or the whole new one. The file
    gets the permissions a plain ``open`` would give (``mkstemp``'s 0600 masked by the
    umask instead), so records and caches stay readable by others. Returns ``path``.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.fchmod(fd, 0o666 & ~_umask())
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


def _umask() -> int:
    """The process's umask (read by setting it and putting it back)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def atomic_dir(final: Path, marker: str = "meta.json", replace: bool = False) -> Iterator[Path]:
    """Yield a temporary sibling of ``final``; rename it to ``final`` when the body ends.

    If ``final`` exists (another process created it meanwhile: it holds ``marker``), its
    copy is kept and ours dropped; with ``replace`` (``final`` is a damaged entry being
    rebuilt) ours replaces it atomically (``swap_dirs``) and the old one is removed.
    """
    tmp = Path(tempfile.mkdtemp(prefix=f".tmp-{final.name}-", dir=final.parent))
    try:
        yield tmp
        tmp.chmod(0o755)  # mkdtemp makes it private; the cache is readable like any folder
        try:
            os.rename(tmp, final)
        except OSError as err:
            if replace and err.errno in (errno.ENOTEMPTY, errno.EEXIST):
                swap_dirs(tmp, final)  # the old entry is now at tmp, removed below
            elif not (final / marker).exists():
                raise
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


_AT_FDCWD = -100  # renameat2's "relative to the working directory"
_SWAP_FLAG = 2  # Linux renameat2 RENAME_EXCHANGE and macOS renamex_np RENAME_SWAP


def _native_swap(a: bytes, b: bytes) -> int | None:
    """Swap two paths with the system's call: 0 when done, the errno when it refused,
    None when the C library has no such call."""
    libc = ctypes.CDLL(None, use_errno=True)
    if (renameat2 := getattr(libc, "renameat2", None)) is not None:
        status = renameat2(_AT_FDCWD, a, _AT_FDCWD, b, _SWAP_FLAG)
    elif (renamex_np := getattr(libc, "renamex_np", None)) is not None:
        status = renamex_np(a, b, _SWAP_FLAG)
    else:
        return None
    return 0 if status == 0 else ctypes.get_errno()


def swap_dirs(a: Path, b: Path) -> None:
    """Exchange two existing folders atomically: every reader of either path sees one of
    the two folders, never none (Linux ``renameat2(RENAME_EXCHANGE)``, macOS
    ``renamex_np(RENAME_SWAP)``). Where neither exists (another system, a file system
    without it), ``b`` is moved aside and ``a`` renamed to it: then ``b`` is missing for
    the instant between the two renames.

    Raises:
        OSError: a rename failed.
    """
    code = _native_swap(os.fsencode(a), os.fsencode(b))
    if code == 0:
        return
    if code not in (None, errno.EINVAL, errno.ENOSYS, errno.ENOTSUP):
        raise OSError(code, os.strerror(code), str(a), None, str(b))
    aside = Path(tempfile.mkdtemp(prefix=f".tmp-{b.name}-", dir=b.parent))
    os.rename(b, aside / b.name)
    os.rename(a, b)
    os.rename(aside / b.name, a)
    aside.rmdir()


def file_digest(path: Path) -> str:
    """The SHA-256 (hex) of a file's bytes."""
    return hashlib.sha256(path.read_bytes()).hexdigest()


def write_verified(path: Path, payload: bytes) -> Path:
    """Write ``payload`` atomically behind a line holding its SHA-256 (``read_verified``)."""
    digest = hashlib.sha256(payload).hexdigest().encode()
    return write_atomic(path, lambda tmp: tmp.write_bytes(digest + b"\n" + payload))


def read_verified(path: Path) -> bytes:
    """The payload ``write_verified`` wrote to ``path``.

    Raises:
        OSError: the file cannot be read.
        CorruptEntry: its digest line is missing or does not match its content.
    """
    data = path.read_bytes()
    digest, newline, payload = data[:64], data[64:65], data[65:]
    if newline != b"\n" or hashlib.sha256(payload).hexdigest().encode() != digest:
        raise CorruptEntry(f"{path.name} does not match its digest ({len(data)} bytes): "
                           "truncated or damaged")
    return payload


def remove_stale(folder: Path, pattern: str, max_age: float = STALE_AFTER) -> list[Path]:
    """Delete what matches ``pattern`` in ``folder`` (files or folders) unchanged for
    ``max_age`` s: temporaries of killed writers (a live writer's are younger). Returns
    what was removed."""
    now = time.time()
    removed = []
    for path in folder.glob(pattern) if folder.is_dir() else ():
        try:
            if now - path.stat().st_mtime < max_age:
                continue
            if path.is_dir():
                shutil.rmtree(path, ignore_errors=True)
            else:
                path.unlink(missing_ok=True)
        except OSError:
            continue
        removed.append(path)
    return removed
