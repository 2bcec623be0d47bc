"""Each reward term and the vicinity check on hand-built states."""

from __future__ import annotations

import math

import numpy as np
import pytest

from codesign.sim import rewards

ZERO = (0.0, 0.0, 0.0)


def test_grasp_reward_terms() -> None:
    assert rewards.grasp_reward(False, 0.0) == 0.0
    assert rewards.grasp_reward(True, 0.0) == pytest.approx(-0.01)
    assert rewards.grasp_reward(False, 2 / 3) == pytest.approx(0.01 * 2 / 3)
    assert rewards.grasp_reward(True, 1.0) == pytest.approx(0.0)


def test_perturb_reward_terms() -> None:
    assert rewards.perturb_reward(True, 800.0, 0.5) == pytest.approx(800e-5 + 0.5e-5)
    assert rewards.perturb_reward(False, 800.0, 0.5) == pytest.approx(-0.05 + 0.5e-5)


@pytest.mark.parametrize(
    ("grasp", "moved", "inside"),
    [
        ("power", (2.9, 0.0, 0.0), True),
        ("power", (2.2, 2.2, 0.0), False),  # 3.11 m in the plane
        ("power", (0.0, 0.0, 1.01), False),
        ("power", (0.0, 0.0, -0.99), True),
        ("pinch", (0.0, 0.0, 0.04), False),  # not lifted enough
        ("pinch", (1.9, 0.0, 0.3), True),
        ("pinch", (2.1, 0.0, 0.3), False),
        ("lateral", (0.0, 2.9, 0.29), True),
        ("lateral", (0.0, 0.0, -0.31), False),
    ],
)
def test_vicinity_positions(grasp: str, moved: tuple[float, float, float], inside: bool) -> None:
    start = (1.0, -2.0, 5.0)
    pos = tuple(s + m for s, m in zip(start, moved, strict=True))
    assert rewards.in_vicinity(grasp, start, pos, ZERO, ZERO) is inside


def test_lateral_orientation_rule() -> None:
    start = (0.0, 0.0, 10.0)
    assert rewards.in_vicinity("lateral", start, start, ZERO, (1.2, 1.2, 0.0))
    assert not rewards.in_vicinity("lateral", start, start, ZERO, (1.3, 1.3, 0.0))
    # orientation is ignored for power and pinch
    assert rewards.in_vicinity("power", start, start, ZERO, (3.0, 3.0, 3.0))


def test_orientation_change_wraps() -> None:
    assert rewards.orientation_change(
        (math.pi - 0.1, 0, 0), (-math.pi + 0.1, 0, 0)
    ) == pytest.approx(0.2)
    assert rewards.orientation_change(ZERO, (0.5, -0.5, 1.0)) == pytest.approx(2.0)


def test_perturb_directions_cover_octants() -> None:
    dirs = rewards.perturb_directions(8)
    assert dirs.shape == (8, 3)
    np.testing.assert_allclose(np.linalg.norm(dirs, axis=1), 1.0)
    assert len({tuple(np.sign(d)) for d in dirs}) == 8
    other = rewards.perturb_directions(5)
    np.testing.assert_allclose(np.linalg.norm(other, axis=1), 1.0)


def test_unknown_grasp_type() -> None:
    with pytest.raises(ValueError, match="unknown grasp type"):
        rewards.in_vicinity("hook", ZERO, ZERO, ZERO, ZERO)


@pytest.mark.parametrize("grasp", ["power", "pinch", "lateral"])
def test_vicinity_floor_is_the_lowest_height_in_the_vicinity(grasp: str) -> None:
    floor = rewards.vicinity_floor(grasp)
    start, euler = (0.0, 0.0, 1.0), (0.0, 0.0, 0.0)
    assert rewards.in_vicinity(grasp, start, (0.0, 0.0, 1.0 + floor + 1e-6), euler, euler)
    assert not rewards.in_vicinity(grasp, start, (0.0, 0.0, 1.0 + floor - 1e-6), euler, euler)
