from __future__ import annotations

import numpy as np
import pytest

from codesign.optim.conditional import (
    FINGER_BLOCK,
    INERT,
    USED,
    _centre,
    _control_index,
    _size_index,
)
from codesign.optim.synthetic import make_problem

PROBLEM = make_problem("conditional", 185, seed=3)


def _best() -> np.ndarray:
    best = np.full(PROBLEM.dim, INERT)
    best[0] = _centre(np.array(3), 2, 5)
    for i in range(6):
        best[1 + i * FINGER_BLOCK] = _centre(np.array(3), 2, 3)
        best[_size_index(i)] = PROBLEM.sizes[i]
        for t in range(3):
            best[_control_index(t, i)] = PROBLEM.controls[t, i]
    return best


def test_the_optimum_is_three_fingers_of_three_segments_on_every_target() -> None:
    best = _best()
    assert PROBLEM(best[None])[0] == pytest.approx(PROBLEM.optimum)
    four = best.copy()
    four[0] = _centre(np.array(4), 2, 5)
    assert PROBLEM(four[None])[0] < PROBLEM.optimum  # a close second
    uniform = PROBLEM(np.random.default_rng(0).random((500, PROBLEM.dim)))
    assert uniform.max() < PROBLEM.optimum / 2


def test_inert_coordinates_change_nothing_and_canonical_keeps_the_scores() -> None:
    structure = PROBLEM.structure
    X = np.random.default_rng(1).random((200, PROBLEM.dim))
    live = structure.live(X)
    assert not live[:, USED:].any() and live[:, 0].all()
    noise = np.where(live, X, np.random.default_rng(2).random(X.shape))
    np.testing.assert_allclose(PROBLEM.rewards(noise), PROBLEM.rewards(X))
    np.testing.assert_allclose(PROBLEM(structure.canonical(X)), PROBLEM(X))
    moved = X.copy()
    moved[:, 0] = 1.0 - moved[:, 0]  # the switch: another finger count for most
    assert not np.allclose(PROBLEM(moved), PROBLEM(X))


def test_the_blocks_read_the_type_rewards_and_the_score_is_their_mean_less_the_cost() -> None:
    structure = PROBLEM.structure
    X = np.random.default_rng(4).random((50, PROBLEM.dim))
    rewards = PROBLEM.rewards(X)
    np.testing.assert_allclose(rewards[:, 1::2], rewards[:, ::2] ** 2)  # the harder tasks
    targets = structure.targets(PROBLEM(X), rewards)
    weights = np.array([b.weight for b in structure.blocks])
    np.testing.assert_allclose(PROBLEM(X), targets @ weights - structure.assess(X)[0])


def test_a_too_small_dimension_is_refused() -> None:
    with pytest.raises(ValueError, match="dim >= 85"):
        make_problem("conditional", 40)
