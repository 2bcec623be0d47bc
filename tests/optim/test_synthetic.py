from __future__ import annotations

import numpy as np
import pytest

from codesign.optim import make_optimizer
from codesign.optim.synthetic import LEVELS, PROBLEMS, make_problem, run


@pytest.mark.parametrize("seed", [0, 7])
@pytest.mark.parametrize("name", PROBLEMS)
def test_optimum_at_the_known_maximizer_and_not_above(name: str, seed: int) -> None:
    problem = make_problem(name, seed=seed)
    x = problem.argmax
    assert x.shape == (185,) and 0.0 <= x.min() and x.max() <= 1.0
    np.testing.assert_allclose(problem(x[None]), [problem.optimum], atol=1e-4)
    rng = np.random.default_rng(0)
    assert problem(rng.random((2000, problem.dim))).max() < problem.optimum
    # Small steps away from the maximizer never score more.
    steps = np.clip(x + 0.01 * rng.standard_normal((200, problem.dim)), 0.0, 1.0)
    assert problem(steps).max() <= problem.optimum + 1e-6


@pytest.mark.parametrize("name", ["hartmann6", "branin"])
def test_axis_embedding_reads_only_its_random_axes(name: str) -> None:
    problem = make_problem(name, seed=3)
    k = {"hartmann6": 6, "branin": 2}[name]
    assert len(set(problem.active)) == k and len(problem.inactive) == 185 - k
    rng = np.random.default_rng(1)
    X = rng.random((50, 185))
    Y = rng.random((50, 185))
    Y[:, list(problem.active)] = X[:, list(problem.active)]
    np.testing.assert_array_equal(problem(X), problem(Y))
    np.testing.assert_array_equal(problem.to_inner(X), X[:, list(problem.active)])
    assert make_problem(name, seed=4).active != problem.active


def test_rotated_embedding_is_an_orthonormal_6d_subspace_through_the_centre() -> None:
    problem = make_problem("hartmann6_rotated", seed=2)
    Q = problem.basis
    assert Q is not None and Q.shape == (185, 6)
    np.testing.assert_allclose(Q.T @ Q, np.eye(6), atol=1e-12)
    assert problem.inactive == ()
    assert np.all(np.abs(Q).sum(axis=1) > 0)  # every coordinate matters a little
    rng = np.random.default_rng(2)
    X = rng.random((20, 185)) * 0.5 + 0.25
    # Moving orthogonally to the subspace does not change the score ...
    step = rng.standard_normal((20, 185))
    step -= step @ Q @ Q.T
    Y = X + 0.2 * step / np.abs(step).max(axis=1, keepdims=True)
    np.testing.assert_allclose(problem(Y), problem(X), atol=1e-12)
    # ... and the function reads Hartmann-6 at 0.5 + Q^T (x - 0.5).
    axis = make_problem("hartmann6", seed=2)
    U = np.full((20, 185), 0.5)
    U[:, list(axis.active)] = 0.5 + (X - 0.5) @ Q
    np.testing.assert_allclose(problem(X), axis(U), atol=1e-12)
    np.testing.assert_allclose(problem.to_inner(np.full((1, 185), 0.5)), 0.5, atol=1e-12)
    other = make_problem("hartmann6_rotated", seed=3).basis
    assert other is not None and not np.allclose(np.abs(other.T @ Q), np.eye(6), atol=0.1)


def test_ackley_is_dense_with_its_optimum_off_the_centre() -> None:
    problem = make_problem("ackley", seed=5)
    x = problem.argmax
    assert problem.inactive == ()
    assert set(np.round(x, 6)) == {round(1 / 3, 6), round(2 / 3, 6)}
    assert np.linalg.norm(x - 0.5) > 2.0  # sqrt(185) / 6
    assert problem(np.full((1, 185), 0.5))[0] < -9.0
    # The textbook formula at a point, computed here independently.
    u = np.random.default_rng(5).random(185)
    z = -5.0 + 15.0 * np.where(problem.mirrored, 1.0 - u, u)
    ackley = (
        (-20 * np.exp(-0.2 * np.sqrt(np.mean(z**2))) - np.exp(np.mean(np.cos(2 * np.pi * z))))
        + 20
        + np.e
    )
    np.testing.assert_allclose(problem(u[None]), [-ackley], rtol=1e-12)
    # Every coordinate matters.
    for i in (0, 100, 184):
        moved = x.copy()
        moved[i] = 0.9
        assert problem(moved[None])[0] < -1e-3
    assert not np.array_equal(make_problem("ackley", seed=6).mirrored, problem.mirrored)


@pytest.mark.parametrize("name", PROBLEMS)
def test_labels_threshold_sub_objectives_at_their_quantiles(name: str) -> None:
    problem = make_problem(name, seed=1)
    X = np.random.default_rng(1).random((4000, problem.dim))
    labels = problem.labels(X)
    assert labels.shape == (4000, problem.n_tasks)
    assert set(np.unique(labels)) <= {0.0, 1.0}
    per_level = labels.reshape(4000, -1, len(LEVELS))
    assert np.all(np.diff(per_level, axis=-1) <= 0)  # the harder level implies the easier
    np.testing.assert_allclose(per_level.mean(axis=(0, 1)), 1 - np.asarray(LEVELS), atol=0.03)
    assert problem.labels(problem.argmax[None]).sum() > labels.sum(axis=1).mean()


def test_problem_is_defined_by_name_dim_and_seed_and_rejects_bad_input() -> None:
    assert make_problem("branin") == make_problem("branin")
    np.testing.assert_array_equal(
        make_problem("hartmann6_rotated", seed=1).basis,
        make_problem("hartmann6_rotated", seed=1).basis,
    )
    assert make_problem("branin", seed=1) != make_problem("branin", seed=2)
    with pytest.raises(ValueError, match="unknown problem 'sphere'.*branin"):
        make_problem("sphere")
    with pytest.raises(ValueError, match="dim >= 6"):
        make_problem("hartmann6", dim=4)
    with pytest.raises(ValueError, match="seed must be an int >= 0, got -1"):
        make_problem("ackley", seed=-1)
    with pytest.raises(ValueError, match="shape"):
        make_problem("branin")(np.zeros((2, 3)))


def test_run_tells_the_whole_budget() -> None:
    problem = make_problem("branin", dim=10)
    scores = run(make_optimizer("uniform", 10, 0), problem, budget=7, batch=3)
    assert scores.shape == (7,)
