from __future__ import annotations

import numpy as np

from codesign.optim import make_optimizer
from codesign.optim.space import TrustRegion
from codesign.optim.synthetic import make_problem, run

FAST = {"num_restarts": 2, "raw_samples": 64}


def test_the_region_doubles_on_successes_halves_on_failures_and_collapses() -> None:
    region = TrustRegion(0.8, 0.1, 1.6, success_tolerance=2, failure_tolerance=2)
    region.update(True)
    region.update(True)
    assert region.length == 1.6
    region.update(True)
    region.update(True)
    assert region.length == 1.6  # capped
    for _ in range(8):
        region.update(False)
    assert region.length == 0.1 and not region.collapsed
    region.update(False)
    region.update(False)
    assert region.collapsed
    region.reset()
    assert region.length == 0.8
    box = region.bounds(np.array([0.5, 0.9]), np.array([1.0, 4.0]))
    np.testing.assert_allclose(box, [[0.3, 0.1], [0.7, 1.0]])  # stretched by lengthscale


def test_proposals_stay_in_the_region_and_a_collapse_restarts() -> None:
    problem = make_problem("branin", dim=4)
    opt = make_optimizer("turbo", 4, 0, n_init=4, length_init=0.4, length_min=0.1,
                         failure_tolerance=1, success_tolerance=5, **FAST)
    run(opt, problem, budget=4, batch=4)
    best = opt.history.X[np.argmax(opt.history.scores)]
    X = opt.ask(2)
    assert np.abs(X - best).max() <= 0.4 * 4 ** 0.5 / 2 + 1e-9  # inside the stretched box
    constant = np.zeros(2)
    for _ in range(3):  # no improvement: 0.4 -> 0.2 -> 0.1 -> collapse
        opt.tell(X, constant + problem(opt.history.X).min() - 1.0)
        X = opt.ask(2)
    assert opt.restarts == 1 and opt.region.length == 0.4
    assert opt.in_initial_design or len(opt.pending) == 2  # a fresh initial design began
    np.testing.assert_array_equal(X, X.clip(0, 1))


def test_turbo_beats_uniform_at_a_small_budget(uniform_hartmann) -> None:
    # 10 random designs (uniform search's with the same seed), then 4 batches of 5: the
    # best is compared seed by seed's median with uniform search on the same seeds, and
    # the proposals' mean score (far less noisy than a best-of-30) with uniform designs'.
    problem = make_problem("hartmann6")
    turbo = [run(make_optimizer("turbo", 185, s, **FAST), problem, 30, 5) for s in range(3)]
    uniform = uniform_hartmann[:3]
    assert np.median([y.max() for y in turbo]) > np.median([y.max() for y in uniform])
    proposals = np.median([y[10:].mean() for y in turbo])
    assert proposals > 2 * np.median([y[10:].mean() for y in uniform_hartmann])
