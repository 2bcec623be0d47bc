"""What a run's evaluations depend on besides its config: the task set's files and the code.

A run records ``inputs.json`` (an artifact) with a digest per task (its name,
its fields, the bytes of its URDFs and of the meshes they name) and per source
file of the packages that decide evaluations (``codesign.design``, ``sim``,
``optim``), and their overall digests as tags. A resume recomputes them and
refuses, naming what changed, when they differ: a changed task set would mix
two sets in one run; changed code may score the same design differently.
"""

from __future__ import annotations

import hashlib
import json
import re
from collections.abc import Mapping
from dataclasses import asdict
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from codesign.sim import TaskSet

ARTIFACT = "inputs.json"
TASKSET_TAG, CODE_TAG = "taskset_digest", "code_digest"
CODE_PACKAGES = ("design", "sim", "optim")
_PACKAGE_ROOT = Path(__file__).resolve().parents[1]
_MESH = re.compile(rb'filename\s*=\s*"([^"]+)"')
_SHOWN = 3  # names listed per kind of change


def _file_digest(path: Path) -> str:
    try:
        return hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError:
        return "missing"


def _urdf_digest(path: Path) -> str:
    """The URDF's bytes and those of each file it names (relative to its folder)."""
    h = hashlib.sha256()
    try:
        text = path.read_bytes()
    except OSError:
        return "missing"
    h.update(text)
    for name in _MESH.findall(text):
        h.update(_file_digest(path.parent / name.decode()).encode())
    return h.hexdigest()


def taskset_manifest(ts: TaskSet) -> dict[str, str]:
    """``{"train/<task>" | "test/<task>": digest}`` over the task set's tasks."""
    out = {}
    for split, tasks in (("train", ts.train), ("test", ts.test)):
        for task in tasks:
            fields = {k: v for k, v in asdict(task).items()
                      if k not in ("urdf_path", "sim_urdf_path")}
            h = hashlib.sha256(json.dumps(fields, sort_keys=True, default=str).encode())
            h.update(_urdf_digest(Path(task.urdf_path)).encode())
            h.update(_urdf_digest(Path(task.sim_urdf_path)).encode())
            out[f"{split}/{task.name}"] = h.hexdigest()
    return out


def code_manifest() -> dict[str, str]:
    """``{"sim/trial.py": digest, ...}`` over the packages that decide evaluations."""
    return {str(p.relative_to(_PACKAGE_ROOT)): _file_digest(p)
            for package in CODE_PACKAGES
            for p in sorted((_PACKAGE_ROOT / package).rglob("*.py"))}


def digest(manifest: Mapping[str, str]) -> str:
    """One short digest (16 hex digits) of a manifest."""
    return hashlib.sha256(json.dumps(sorted(manifest.items())).encode()).hexdigest()[:16]


def changed(then: Mapping[str, str], now: Mapping[str, str]) -> list[str]:
    """The names in both manifests whose digests differ, sorted."""
    return sorted(k for k in set(now) & set(then) if now[k] != then[k])


def changes(then: Mapping[str, str], now: Mapping[str, str]) -> str | None:
    """What differs between two manifests (added, removed, changed names), or None."""
    parts = []
    for label, names in (("added", sorted(set(now) - set(then))),
                         ("removed", sorted(set(then) - set(now))),
                         ("changed", changed(then, now))):
        if names:
            more = f" and {len(names) - _SHOWN} more" if len(names) > _SHOWN else ""
            parts.append(f"{len(names)} {label} ({', '.join(names[:_SHOWN])}{more})")
    return "; ".join(parts) or None


def manifests(ts: TaskSet) -> dict[str, dict[str, str]]:
    """The content of ``inputs.json``."""
    return {"taskset": taskset_manifest(ts), "code": code_manifest()}


def tags(recorded: Mapping[str, Mapping[str, str]]) -> dict[str, str]:
    return {TASKSET_TAG: digest(recorded["taskset"]), CODE_TAG: digest(recorded["code"])}
