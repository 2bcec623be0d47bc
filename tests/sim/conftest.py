"""Shared fixtures of the simulation tests: the smoke task set, and one private object
cache generated once."""

from __future__ import annotations

from pathlib import Path

import pytest

from codesign.sim import TaskSet, load_taskset
from codesign.sim.objects import ObjectAsset
from codesign.sim.shapes import generate_objects


@pytest.fixture(scope="session")
def object_cache(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A private object cache for the session (never the user's ``~/.cache``)."""
    return tmp_path_factory.mktemp("object-cache")


@pytest.fixture(scope="session")
def paper_objects(object_cache: Path) -> tuple[ObjectAsset, ...]:
    """All 82 objects of seed 0 (the roster and the novel-only ones), generated once per
    session (about 8 s)."""
    return generate_objects(0, cache_dir=object_cache)


@pytest.fixture(scope="session")
def smoke() -> TaskSet:
    """The smoke task set (2 training tasks, 1 novel)."""
    return load_taskset("smoke")
