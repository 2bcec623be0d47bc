"""Shared fixtures of the object and task-set tests: one private cache, generated once."""

from __future__ import annotations

from pathlib import Path

import pytest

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
