"""Cheap synthetic maximization problems embedded in a high-dimensional unit cube.

The paper's premise is a 185-d design space in which only some dimensions matter. These
problems place a classic low-dimensional test function on a few *active* coordinates of
``[0, 1]^dim``; the other coordinates have no effect. Scores are to be maximized (the
test functions are negated). Each problem also emits per-task 0/1 success labels, standing
in for the simulator's grasp successes so that LABO's predictor has something to learn:
the function's *sub-objectives* (Hartmann-6: its four exponential terms; Branin: its
quadratic valley term and its cosine term) thresholded at the quantiles ``LEVELS`` of
their values under uniform designs, i.e. tasks of increasing difficulty.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from codesign.optim.base import Optimizer

__all__ = ["LEVELS", "PROBLEMS", "SyntheticProblem", "make_problem", "run"]


def _branin(u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Negated Branin on the unit square.

    Args:
        u: Points, shape (n, 2), in [0, 1].

    Returns:
        -branin(x), shape (n,), maximum -0.397887 at three points; and its negated terms,
        shape (n, 2): the quadratic valley and the cosine.
    """
    x1 = 15.0 * u[:, 0] - 5.0
    x2 = 15.0 * u[:, 1]
    b, c = 5.1 / (4.0 * np.pi**2), 5.0 / np.pi
    t = 1.0 / (8.0 * np.pi)
    terms = -np.stack([(x2 - b * x1**2 + c * x1 - 6.0) ** 2, 10.0 * (1.0 - t) * np.cos(x1)], 1)
    return terms.sum(1) - 10.0, terms


_H6_ALPHA = np.array([1.0, 1.2, 3.0, 3.2])
_H6_A = np.array(
    [
        [10.0, 3.0, 17.0, 3.5, 1.7, 8.0],
        [0.05, 10.0, 17.0, 0.1, 8.0, 14.0],
        [3.0, 3.5, 1.7, 10.0, 17.0, 8.0],
        [17.0, 8.0, 0.05, 10.0, 0.1, 14.0],
    ]
)
_H6_P = 1e-4 * np.array(
    [
        [1312, 1696, 5569, 124, 8283, 5886],
        [2329, 4135, 8307, 3736, 1004, 9991],
        [2348, 1451, 3522, 2883, 3047, 6650],
        [4047, 8828, 8732, 5743, 1091, 381],
    ]
)


def _hartmann6(u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Negated Hartmann-6 on the unit hypercube.

    Args:
        u: Points, shape (n, 6), in [0, 1].

    Returns:
        -hartmann6(x), shape (n,), maximum 3.32237; and its four weighted exponential
        terms, shape (n, 4).
    """
    inner = np.sum(_H6_A[None] * (u[:, None, :] - _H6_P[None]) ** 2, axis=-1)  # (n, 4)
    terms = np.exp(-inner) * _H6_ALPHA
    return terms.sum(1), terms


#: Quantiles of each sub-objective (under uniform designs) that define the tasks.
LEVELS = (0.5, 0.9)
_Function = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]
_FUNCTIONS: dict[str, tuple[_Function, int, float]] = {
    "branin": (_branin, 2, -0.397887),
    "hartmann6": (_hartmann6, 6, 3.32237),
}


@dataclass(frozen=True)
class SyntheticProblem:
    """A test function on a few active coordinates of ``[0, 1]^dim``.

    Attributes:
        name: Name of the test function ("branin", "hartmann6").
        dim: Dimension of the design space.
        active: Indices of the coordinates the function reads, in its argument order.
        optimum: The maximum score.
        thresholds: Per sub-objective, the values at ``LEVELS``; shape (m, len(LEVELS)).
    """

    name: str
    dim: int
    active: tuple[int, ...]
    optimum: float
    thresholds: tuple[tuple[float, ...], ...]

    @property
    def n_tasks(self) -> int:
        """Number of success labels per design: sub-objectives times levels."""
        return len(self.thresholds) * len(LEVELS)

    def _evaluate(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        X = np.atleast_2d(np.asarray(X, dtype=np.float64))
        if X.shape[1] != self.dim:
            raise ValueError(f"expected designs of shape (n, {self.dim}), got {X.shape}")
        return _FUNCTIONS[self.name][0](X[:, list(self.active)])

    def __call__(self, X: np.ndarray) -> np.ndarray:
        """Scores of designs.

        Args:
            X: Designs, shape (n, dim), in [0, 1].

        Returns:
            Scores to maximize, shape (n,).
        """
        return self._evaluate(X)[0]

    def labels(self, X: np.ndarray) -> np.ndarray:
        """Per-task successes: sub-objective i at level k succeeds when it reaches its
        ``LEVELS[k]`` quantile.

        Args:
            X: Designs, shape (n, dim), in [0, 1].

        Returns:
            0/1 labels, shape (n, n_tasks); column ``i * len(LEVELS) + k``.
        """
        terms = self._evaluate(X)[1]
        thresholds = np.asarray(self.thresholds)
        return (terms[:, :, None] >= thresholds[None]).reshape(len(terms), -1).astype(float)


def make_problem(name: str, dim: int = 185) -> SyntheticProblem:
    """Embed a named test function in ``[0, 1]^dim``.

    The active coordinates are spread over the cube's dimensions by a fixed generator, so
    a problem is the same in every process.

    Args:
        name: One of ``PROBLEMS``.
        dim: Dimension of the design space; at least the function's own dimension.

    Returns:
        The problem.

    Raises:
        ValueError: For an unknown name or a too small ``dim``.
    """
    if name not in _FUNCTIONS:
        raise ValueError(f"unknown problem {name!r}; known: {', '.join(PROBLEMS)}")
    function, k, optimum = _FUNCTIONS[name]
    if dim < k:
        raise ValueError(f"problem {name!r} needs dim >= {k}, got {dim}")
    rng = np.random.default_rng(12345)
    active = tuple(int(i) for i in rng.choice(dim, size=k, replace=False))
    terms = function(rng.random((4096, k)))[1]
    thresholds = tuple(tuple(float(v) for v in np.quantile(t, LEVELS)) for t in terms.T)
    return SyntheticProblem(name, dim, active, optimum, thresholds)


PROBLEMS: tuple[str, ...] = tuple(_FUNCTIONS)


def run(optimizer: Optimizer, problem: SyntheticProblem, budget: int, batch: int) -> np.ndarray:
    """Drive an optimizer on a problem: ask ``batch`` designs, score them, tell scores and
    labels, until ``budget`` designs are scored.

    Args:
        optimizer: An optimizer of dimension ``problem.dim``.
        problem: The problem.
        budget: Number of designs to score.
        batch: Designs per ask (the last ask may be smaller).

    Returns:
        The scores in the order they were told, shape (budget,).
    """
    scores: list[float] = []
    while len(scores) < budget:
        X = optimizer.ask(min(batch, budget - len(scores)))
        y = problem(X)
        optimizer.tell(X, y, problem.labels(X))
        scores.extend(y.tolist())
    return np.asarray(scores)
