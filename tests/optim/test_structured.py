from __future__ import annotations

import numpy as np
import pytest
import torch

from codesign.design import DIM, decode
from codesign.design.layout import LAYOUT
from codesign.design.structure import canonical, live_mask
from codesign.optim import make_optimizer
from codesign.optim.base import History, check_tell
from codesign.optim.structured import HandStructure, StructuredOptimizer
from codesign.optim.synthetic import make_problem, run

TYPES = ("power",) * 2 + ("pinch",) * 2 + ("lateral",) * 2
FAST = {"n_init": 6, "n_candidates": 200, "restart_candidates": 300}


def _fingers(X: np.ndarray) -> np.ndarray:
    return np.array([decode(x).n_fingers for x in X])


def _rewards(X: np.ndarray) -> np.ndarray:
    """Per-task rewards (n, 6) that only a 4-finger hand earns, more the longer its
    first segment."""
    first = LAYOUT.slice("segment_length").start
    earned = (_fingers(X) == 4) * (0.5 + 0.5 * X[:, first])
    return np.repeat(earned[:, None], len(TYPES), axis=1)


def _drive(opt: StructuredOptimizer, structure: HandStructure, asks: int) -> None:
    for _ in range(asks):
        X = opt.ask(2)
        rewards = _rewards(X)
        opt.tell(X, rewards.mean(axis=1) - structure.assess(X)[0], None, rewards)


def test_every_asked_design_is_canonical_and_never_one_the_rule_rejects() -> None:
    structure = HandStructure(TYPES)
    opt = StructuredOptimizer(DIM, 0, make_optimizer("structured", DIM, 0, **FAST).config,
                              structure)
    _drive(opt, structure, 6)
    X = opt.history.X
    np.testing.assert_array_equal(X, canonical(X))
    assert not structure.assess(X)[1].any()
    assert all(decode(x).rejection is None for x in X)


def test_candidates_move_only_the_live_coordinates_of_the_centre() -> None:
    structure = HandStructure(TYPES, fingers=3)
    opt = make_optimizer("structured", DIM, 1, structure=structure, **FAST)
    _drive(opt, structure, 4)
    centre = opt._centre()
    moved = opt._candidates()[0] != centre
    assert moved.any(axis=1).all()  # each moves something
    assert not moved[:, ~live_mask(centre, 3)].any()  # and nothing inert
    assert moved.sum(axis=1).mean() < live_mask(centre, 3).sum() / 2  # a subset


def test_a_restart_centres_on_the_hand_structure_the_model_rates_best() -> None:
    structure = HandStructure(TYPES)
    opt = make_optimizer("structured", DIM, 2, structure=structure, failure_tolerance=1,
                         length_min=0.7, length_init=0.8, **{**FAST, "n_init": 20})
    _drive(opt, structure, 10)  # the random initial design: 20 hands
    assert (_fingers(opt.history.X) == 4).any()
    while opt.restarts == 0:
        _drive(opt, structure, 1)
    anchor = opt._anchor
    assert anchor is not None and decode(anchor).n_fingers == 4
    np.testing.assert_array_equal(opt.ask(2)[0], anchor)  # asked first


def test_a_loaded_state_asks_what_the_original_asks() -> None:
    structure = HandStructure(TYPES)
    opt = make_optimizer("structured", DIM, 3, structure=structure, **FAST)
    _drive(opt, structure, 5)
    copy = make_optimizer("structured", DIM, 3, structure=structure, **FAST)
    copy.load_state_dict(opt.state_dict())
    np.testing.assert_array_equal(copy.history.rewards, opt.history.rewards)
    np.testing.assert_array_equal(copy.ask(2), opt.ask(2))


def test_without_a_structure_it_searches_the_cube() -> None:
    problem = make_problem("branin", dim=6)
    opt = make_optimizer("structured", 6, 0, **FAST)
    scores = run(opt, problem, budget=30, batch=3)
    assert scores[FAST["n_init"]:].max() > np.sort(scores[:FAST["n_init"]])[-1] - 1e-9
    assert scores.max() > problem.optimum - 1.0


def test_the_hand_structure_names_its_blocks_by_grasp_type_and_share() -> None:
    structure = HandStructure(("power", "power", "pinch"), fingers=None, cost_weight=0.1)
    assert [(b.name, round(b.weight, 3)) for b in structure.blocks] == [
        ("power", 0.667), ("pinch", 0.333)]
    rewards = np.array([[1.0, 0.0, 0.5]])
    np.testing.assert_allclose(structure.targets(np.array([0.0]), rewards), [[0.5, 0.5]])
    with pytest.raises(ValueError, match="task types must be"):
        HandStructure(("power", "grip"))


def test_rewards_are_checked_and_kept_with_nan_rows_for_rejected_designs() -> None:
    X = np.full((2, 3), 0.5)
    with pytest.raises(ValueError, match="rewards must have shape"):
        check_tell(3, X, [1.0, None], None, rewards=np.zeros((2,)))
    with pytest.raises(ValueError, match="finite for every design"):
        check_tell(3, X, [1.0, None], None, rewards=np.array([[np.nan], [0.0]]))
    history = History(3)
    history.add(check_tell(3, X, [1.0, None], None))
    history.add(check_tell(3, X, [2.0, None], None, rewards=np.array([[0.3], [0.9]])))
    np.testing.assert_array_equal(np.isnan(history.rewards[:, 0]), [True, True, False, True])
    state = history.state_dict()
    old = History(3)
    old.load_state_dict({k: v for k, v in state.items() if k != "rewards"})
    assert old.rewards is None and len(old) == 4  # a state written before rewards loads
    assert isinstance(state["rewards"], torch.Tensor)
