"""The page in headless Chromium: it loads with no script error and draws the hand, and
each grasp type's animation draws the hand and the object.

The browser runs on virtual time (``--virtual-time-budget``), so what it has done when it
reports does not depend on the machine's speed. ``make test`` installs Chromium."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from codesign.design import GRASP_TYPES
from codesign.design.hand import FINGER_RGBA
from codesign.view import ViewTrial

from .conftest import page_json

BROWSERS = ("chromium", "chromium-browser")
SIZE = (800, 600)  # the window, in pixels
FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--no-first-run",
         "--virtual-time-budget=10000", f"--window-size={SIZE[0]},{SIZE[1]}")


@pytest.fixture(scope="module")
def chromium() -> str:
    found = next((path for name in BROWSERS if (path := shutil.which(name))), None)
    if found is None:
        pytest.fail("chromium is not installed: `make test` installs it (apt-get install "
                    "chromium)", pytrace=False)
    return found


def _browse(chromium: str, url: str, profile: Path, *action: str) -> str:
    """Run headless Chromium on ``url`` with ``action`` (``--dump-dom``, ``--screenshot``)."""
    done = subprocess.run([chromium, *FLAGS, f"--user-data-dir={profile}", *action, url],
                          capture_output=True, text=True, timeout=300, check=False)
    assert done.returncode == 0, done.stderr[-2000:]
    return done.stdout


def _body(dom: str) -> dict[str, str]:
    """The ``data-*`` attributes of the page's ``<body>``."""
    tag = re.search(r"<body([^>]*)>", dom)
    assert tag, dom[:500]
    return dict(re.findall(r'data-([\w-]+)="([^"]*)"', tag.group(1)))


def test_the_page_loads_and_draws_the_hand(chromium: str, reference_page: Path,
                                           tmp_path: Path) -> None:
    body = _body(_browse(chromium, reference_page.as_uri(), tmp_path, "--dump-dom"))
    assert (body["status"], body["errors"], body["view"]) == ("drawn", "0", "hand")
    assert int(body["parts"]) == 1 + 6 + 3  # the palm, 3 x 2 segments, 3 tips
    faces = sum(m["faces"] for m in page_json(reference_page)["hand"])
    assert int(body["triangles"]) > faces // 4  # about half of them face the camera
    assert int(body["painted"]) > 0.02 * SIZE[0] * SIZE[1]


@pytest.mark.parametrize("grasp", GRASP_TYPES)
def test_each_grasp_plays_to_its_last_frame(chromium: str, reference_page: Path,
                                            reference_trials: list[ViewTrial], tmp_path: Path,
                                            grasp: str) -> None:
    trial = next(t for t in reference_trials if t.grasp_type == grasp)
    body = _body(_browse(chromium, f"{reference_page.as_uri()}#{grasp}:end", tmp_path,
                         "--dump-dom"))
    assert (body["status"], body["errors"], body["view"]) == ("drawn", "0", grasp)
    assert int(body["frame"]) == len(trial.track.poses) - 1
    assert int(body["parts"]) == 1 + 6 + 3 + 1  # every link and the object
    assert int(body["painted"]) > 0.02 * SIZE[0] * SIZE[1]


def test_a_screenshot_shows_the_fingers_colours(chromium: str, reference_page: Path,
                                                tmp_path: Path) -> None:
    shot = tmp_path / "hand.png"
    _browse(chromium, reference_page.as_uri(), tmp_path / "profile", f"--screenshot={shot}")
    pixels = np.asarray(Image.open(shot).convert("RGB"), dtype=float) / 255
    for rgba in FINGER_RGBA[:3]:  # each finger shaded: a multiple of its colour
        colour = np.array(rgba[:3])
        k = (pixels @ colour) / (colour @ colour)
        near = np.linalg.norm(pixels - k[..., None] * colour, axis=-1) < 0.04
        assert np.count_nonzero(near & (k > 0.3)) > 200, rgba
