"""Each reward term on hand-built states (the vicinity check: test_grasps.py)."""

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
