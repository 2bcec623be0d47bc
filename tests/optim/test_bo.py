from __future__ import annotations

import numpy as np

from codesign.optim import PRESETS, make_optimizer
from codesign.optim.synthetic import make_problem, run

FAST = {"num_restarts": 2, "raw_samples": 64}
PROBLEM = make_problem("hartmann6")


def test_initial_design_is_uniform_and_counts_pending_points() -> None:
    opt = make_optimizer("bo", 5, 7, n_init=4, **FAST)
    X = np.vstack([opt.ask(2), opt.ask(2)])
    np.testing.assert_array_equal(X, np.random.default_rng(7).random((4, 5)))
    assert opt.in_initial_design  # 4 pending but no simulated design yet
    opt.tell(X, [1.0, None, None, None])
    assert opt.in_initial_design  # a GP needs two simulated designs
    opt.tell(opt.ask(1), [2.0])
    assert not opt.in_initial_design and opt.gp is None
    opt.ask(1)
    assert opt.gp is not None and len(opt.gp.train_targets) == 5  # rejected: worst score


def test_pending_points_steer_the_next_ask_and_leave_when_told() -> None:
    problem = make_problem("branin", dim=4)
    opt = make_optimizer("bo", 4, 0, n_init=5, **FAST)
    run(opt, problem, budget=5, batch=5)
    first, second = opt.ask(1), opt.ask(1)
    assert len(opt.pending) == 2
    assert np.abs(first - second).max() > 1e-3
    opt.tell(second, problem(second))
    np.testing.assert_array_equal(opt.pending, first)


def test_told_designs_that_were_not_asked_replace_the_oldest_pending_ones() -> None:
    # A replayed batch whose re-asked designs differ from the recorded ones (issue 14,
    # item 9): the recorded designs are told, and no phantom pending design stays behind.
    problem = make_problem("branin", dim=4)
    opt = make_optimizer("bo", 4, 0, n_init=5, **FAST)
    run(opt, problem, budget=5, batch=5)
    asked = opt.ask(2)
    recorded = np.clip(asked + 0.01, 0.0, 1.0)
    opt.tell(recorded, problem(recorded))
    assert len(opt.pending) == 0
    older, newer = opt.ask(1), opt.ask(1)
    other = np.full((1, 4), 0.25)
    opt.tell(other, problem(other))  # equals no pending design: the oldest leaves
    np.testing.assert_array_equal(opt.pending, newer)
    opt.tell(np.vstack([newer, older]), problem(np.vstack([newer, older])))
    assert len(opt.pending) == 0


def test_defaults_are_the_modern_gp_and_bo_paper_the_supplementary() -> None:
    assert make_optimizer("bo", 4, 0).config.to_dict() == {
        "kernel": "default", "acquisition": "qlognei", "beta": 2.0, "n_init": 10,
        "num_restarts": 4, "raw_samples": 256, "rejected": "worst", "warm_start": True}
    method, options = PRESETS["bo_paper"]
    paper = make_optimizer(method, 4, 0, **options).config
    assert (paper.kernel, paper.acquisition, paper.num_restarts, paper.raw_samples) == (
        "matern", "qucb", 10, 1024)
    problem = make_problem("branin", dim=4)
    opt = make_optimizer(method, 4, 0, n_init=5, **{**options, **FAST})
    run(opt, problem, budget=7, batch=2)  # q-UCB with the Matern kernel proposes
    assert opt.gp.covar_module.base_kernel.nu == 2.5


def test_excluded_rejections_stay_out_of_the_gp() -> None:
    opt = make_optimizer("bo", 3, 0, n_init=3, rejected="exclude", **FAST)
    X = opt.ask(4)
    opt.tell(X, [1.0, None, 2.0, 0.5])
    opt.ask(1)
    assert len(opt.gp.train_targets) == 3 and len(opt.history) == 4


def test_bo_beats_uniform_at_a_small_budget(uniform_hartmann) -> None:
    # 10 random designs, then 4 batches of 5 in 185 dimensions, with BoTorch's current
    # kernel (dimension-scaled priors) and a cheap acquisition (2 restarts, 64 raw
    # samples). The paper's Matern priors keep every lengthscale at their mode 1/3 with so
    # few points in 185 dimensions, which makes the proposals nearly random (see
    # docs/optimizers.md). Besides the best score, the mean score of the proposals (all
    # designs after the initial ones) shows that the GP learned something.
    uniform = uniform_hartmann
    bo = [
        run(make_optimizer("bo", 185, s, **FAST), PROBLEM, 30, 5)
        for s in range(3)
    ]
    assert np.median([y.max() for y in bo]) > np.median([y.max() for y in uniform])
    proposals = np.median([y[10:].mean() for y in bo])
    assert proposals > 1.5 * np.median([y[10:].mean() for y in uniform])
