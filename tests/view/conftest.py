"""A 3-finger reference hand filmed on the smoke set's three grasp types (cheap physics),
and the page of it, shared by the view's tests."""

from __future__ import annotations

import json
import re
from dataclasses import replace
from pathlib import Path

import pytest

from codesign.design import decode, reference_theta
from codesign.sim import get_protocol, load_taskset, picture_tasks
from codesign.view import ViewTrial, film_and_track, write_view

CHEAP = replace(get_protocol("rapid"), solver_iterations=50)


@pytest.fixture(scope="session")
def reference_trials() -> list[ViewTrial]:
    design = decode(reference_theta(), fingers=3)
    return [film_and_track(design, task, CHEAP, pictures=False)[1]
            for task in picture_tasks(load_taskset("smoke")).values()]


@pytest.fixture(scope="session")
def reference_page(reference_trials: list[ViewTrial],
                   tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("view") / "hand.html"
    return write_view(decode(reference_theta(), fingers=3), reference_trials, path,
                      "reference hand", ["a test page"])


def page_json(path: Path) -> dict:
    """The data a page written by ``write_view`` holds."""
    found = re.search(r'<script id="hand-data" type="application/json">(.*?)</script>',
                      path.read_text(), re.S)
    assert found, "the page holds its data"
    return json.loads(found.group(1))
