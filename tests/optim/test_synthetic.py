from __future__ import annotations

import numpy as np
import pytest

from codesign.optim import make_optimizer
from codesign.optim.synthetic import LEVELS, PROBLEMS, make_problem, run

# Known maximizers on the unit cube.
_ARGMAX = {
    "branin": [(np.pi + 5) / 15, 2.275 / 15],
    "hartmann6": [0.20169, 0.150011, 0.476874, 0.275332, 0.311652, 0.6573],
}


@pytest.mark.parametrize("name", PROBLEMS)
def test_optimum_at_known_maximizer_and_inactive_dims_ignored(name: str) -> None:
    problem = make_problem(name)
    rng = np.random.default_rng(0)
    X = rng.random((3, problem.dim))
    X[:, list(problem.active)] = _ARGMAX[name]
    np.testing.assert_allclose(problem(X), problem.optimum, atol=1e-4)
    assert problem(rng.random((2000, problem.dim))).max() < problem.optimum


@pytest.mark.parametrize("name", PROBLEMS)
def test_labels_threshold_sub_objectives_at_their_quantiles(name: str) -> None:
    problem = make_problem(name)
    X = np.random.default_rng(1).random((4000, problem.dim))
    labels = problem.labels(X)
    assert labels.shape == (4000, problem.n_tasks)
    assert set(np.unique(labels)) <= {0.0, 1.0}
    per_level = labels.reshape(4000, -1, len(LEVELS))
    assert np.all(np.diff(per_level, axis=-1) <= 0)  # the harder level implies the easier
    np.testing.assert_allclose(per_level.mean(axis=(0, 1)), 1 - np.asarray(LEVELS), atol=0.03)
    best = np.zeros((1, problem.dim))
    best[0, list(problem.active)] = _ARGMAX[name]
    assert problem.labels(best).sum() > labels.sum(axis=1).mean()


def test_problem_is_the_same_in_every_call_and_rejects_bad_input() -> None:
    assert make_problem("branin") == make_problem("branin")
    assert len(set(make_problem("hartmann6").active)) == 6
    with pytest.raises(ValueError, match="unknown problem 'sphere'.*branin"):
        make_problem("sphere")
    with pytest.raises(ValueError, match="dim >= 6"):
        make_problem("hartmann6", dim=4)
    with pytest.raises(ValueError, match="shape"):
        make_problem("branin")(np.zeros((2, 3)))


def test_run_tells_the_whole_budget() -> None:
    problem = make_problem("branin", dim=10)
    scores = run(make_optimizer("uniform", 10, 0), problem, budget=7, batch=3)
    assert scores.shape == (7,)
