"""Cheap synthetic maximization problems on the unit cube ``[0, 1]^dim``.

The paper's premise is a 185-d design space in which only some directions matter. These
are the standard test problems of high-dimensional Bayesian optimization, placed in
``[0, 1]^dim`` by a seeded embedding (a problem is fully defined by name, dim and seed):

- ``hartmann6``: Hartmann-6 on 6 random coordinates (axes); the others have no effect.
- ``hartmann6_rotated``: Hartmann-6 in a random rotated 6-d subspace: its argument is
  ``0.5 + Q^T (x - 0.5)`` with ``Q`` (dim, 6) random orthonormal columns, so every
  coordinate matters a little and none is inactive. Hartmann-6 is evaluated wherever that
  argument falls (it is defined on all of R^6; its global maximum there is the unit-cube
  one, 3.32237, checked by 300 L-BFGS starts in [-1.5, 2.5]^6).
- ``branin``: Branin on 2 random coordinates.
- ``ackley``: a dense problem: Ackley on the box [-5, 10]^dim (the TuRBO paper's box)
  with a random half of the coordinates mirrored (``u -> 1 - u``), so its maximizer lies
  at ``u_i`` = 1/3 or 2/3 on every coordinate, far from the cube's centre.
- ``conditional`` (``codesign.optim.conditional``): the hand problem's structure, a
  finger-count switch, per-finger blocks and per-task-type control blocks, with per-task
  rewards.

Scores are to be maximized: each test function is negated. Each problem also emits
per-task 0/1 success labels, standing in for the simulator's grasp successes so that
LABO's predictor has something to learn: the function's *sub-objectives* (Hartmann-6: its
four exponential terms; Branin: its quadratic valley term and its cosine term; Ackley: its
distance term and its cosine term) thresholded at the quantiles ``LEVELS`` of their values
under uniform designs, i.e. tasks of increasing difficulty.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from codesign.optim.base import Optimizer

__all__ = [
    "DEFAULT_SEED",
    "LEVELS",
    "PROBLEMS",
    "SyntheticProblem",
    "make_problem",
    "run",
    "tell_rewards",
]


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
_H6_ARGMAX = (0.20169, 0.150011, 0.476874, 0.275332, 0.311652, 0.6573)
_BRANIN_ARGMAX = ((np.pi + 5.0) / 15.0, 2.275 / 15.0)


def _hartmann6(u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Negated Hartmann-6.

    Args:
        u: Points, shape (n, 6); the usual domain is [0, 1]^6.

    Returns:
        -hartmann6(x), shape (n,), maximum 3.32237; and its four weighted exponential
        terms, shape (n, 4).
    """
    inner = np.sum(_H6_A[None] * (u[:, None, :] - _H6_P[None]) ** 2, axis=-1)  # (n, 4)
    terms = np.exp(-inner) * _H6_ALPHA
    return terms.sum(1), terms


#: Ackley's box: a unit-cube coordinate u maps to ACKLEY_LOW + (ACKLEY_HIGH - ACKLEY_LOW) u.
ACKLEY_LOW, ACKLEY_HIGH = -5.0, 10.0


def _ackley(u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Negated Ackley (a = 20, b = 0.2, c = 2 pi) on the box [-5, 10]^k.

    Args:
        u: Points, shape (n, k), in [0, 1]; the box coordinate is ``-5 + 15 u``.

    Returns:
        -ackley(x), shape (n,), maximum 0 at x = 0 (u = 1/3); and its two terms, shape
        (n, 2): ``20 exp(-0.2 rms(x))`` and ``exp(mean cos(2 pi x))``.
    """
    x = ACKLEY_LOW + (ACKLEY_HIGH - ACKLEY_LOW) * u
    terms = np.stack(
        [
            20.0 * np.exp(-0.2 * np.sqrt(np.mean(x**2, axis=1))),
            np.exp(np.mean(np.cos(2.0 * np.pi * x), axis=1)),
        ],
        1,
    )
    return terms.sum(1) - 20.0 - np.e, terms


#: Quantiles of each sub-objective (under uniform designs) that define the tasks.
LEVELS = (0.5, 0.9)
#: The seed of the instance ``make_problem`` gives when none is named (the tests' one).
DEFAULT_SEED = 12345
_Function = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]


@dataclass(frozen=True)
class _Spec:
    """A test function and how it is embedded: ``axes``, ``rotation`` or ``mirror``."""

    function: _Function
    k: int | None  # the function's own dimension; None: the cube's
    optimum: float
    embedding: str


_SPECS: dict[str, _Spec] = {
    "branin": _Spec(_branin, 2, -0.397887, "axes"),
    "hartmann6": _Spec(_hartmann6, 6, 3.32237, "axes"),
    "hartmann6_rotated": _Spec(_hartmann6, 6, 3.32237, "rotation"),
    "ackley": _Spec(_ackley, None, 0.0, "mirror"),
}
_ARGMAX = {"branin": _BRANIN_ARGMAX, "hartmann6": _H6_ARGMAX, "hartmann6_rotated": _H6_ARGMAX}


@dataclass(frozen=True)
class SyntheticProblem:
    """A test function embedded in ``[0, 1]^dim``; built by ``make_problem``.

    Attributes:
        name: One of ``PROBLEMS``.
        dim: Dimension of the design space.
        seed: Seed of the embedding (random axes, rotation or mirrored coordinates).
        active: Coordinates the score depends on (all of them for the rotated and the
            dense problem); for ``axes`` problems in the function's argument order.
        optimum: The maximum score.
        thresholds: Per sub-objective, the values at ``LEVELS``; shape (m, len(LEVELS)).
        basis: ``rotation`` only: ``Q``, shape (dim, 6), orthonormal columns.
        mirrored: ``ackley`` only: which coordinates are mirrored, shape (dim,).
    """

    name: str
    dim: int
    seed: int
    active: tuple[int, ...]
    optimum: float
    thresholds: tuple[tuple[float, ...], ...]
    basis: np.ndarray | None = field(default=None, compare=False, repr=False)
    mirrored: np.ndarray | None = field(default=None, compare=False, repr=False)

    @property
    def n_tasks(self) -> int:
        """Number of success labels per design: sub-objectives times levels."""
        return len(self.thresholds) * len(LEVELS)

    @property
    def inactive(self) -> tuple[int, ...]:
        """Coordinates the score does not depend on (empty for dense embeddings)."""
        return tuple(sorted(set(range(self.dim)) - set(self.active)))

    @property
    def argmax(self) -> np.ndarray:
        """A design with the maximum score, shape (dim,), in [0, 1]; inactive coordinates
        at 0.5."""
        embedding = _SPECS[self.name].embedding
        if embedding == "mirror":
            assert self.mirrored is not None
            return np.where(self.mirrored, 1.0 - 1.0 / 3.0, 1.0 / 3.0)
        inner = np.asarray(_ARGMAX[self.name])
        if embedding == "rotation":
            assert self.basis is not None
            return 0.5 + self.basis @ (inner - 0.5)
        x = np.full(self.dim, 0.5)
        x[list(self.active)] = inner
        return x

    def to_inner(self, X: np.ndarray) -> np.ndarray:
        """The test function's argument for designs.

        Args:
            X: Designs, shape (n, dim).

        Returns:
            Shape (n, k): the active coordinates (axes), ``0.5 + (X - 0.5) Q`` (rotation)
            or X with the mirrored coordinates flipped (k = dim).

        Raises:
            ValueError: For designs of another shape.
        """
        X = np.atleast_2d(np.asarray(X, dtype=np.float64))
        if X.ndim != 2 or X.shape[1] != self.dim:
            raise ValueError(f"expected designs of shape (n, {self.dim}), got {X.shape}")
        embedding = _SPECS[self.name].embedding
        if embedding == "rotation":
            return 0.5 + (X - 0.5) @ self.basis
        if embedding == "mirror":
            return np.where(self.mirrored, 1.0 - X, X)
        return X[:, list(self.active)]

    def _evaluate(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return _SPECS[self.name].function(self.to_inner(X))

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


PROBLEMS: tuple[str, ...] = tuple(_SPECS)


def make_problem(name: str, dim: int = 185, seed: int = DEFAULT_SEED) -> SyntheticProblem:
    """Embed a named test function in ``[0, 1]^dim``.

    Everything random (the axes, the rotation, the mirrored coordinates, the label
    thresholds) comes from ``seed``, so a problem is the same in every process.

    Args:
        name: One of ``PROBLEMS``.
        dim: Dimension of the design space; at least the function's own dimension.
        seed: Seed of the embedding (>= 0).

    Returns:
        The problem.

    Raises:
        ValueError: For an unknown name, a too small ``dim`` or a negative seed.
    """
    if name == "conditional":
        from codesign.optim.conditional import make_conditional

        return make_conditional(dim, seed)  # type: ignore[return-value]
    if name not in _SPECS:
        raise ValueError(f"unknown problem {name!r}; known: {', '.join(PROBLEMS)}, "
                         "conditional")
    spec = _SPECS[name]
    k = spec.k or 1
    if isinstance(dim, bool) or not isinstance(dim, int) or dim < k:
        raise ValueError(f"problem {name!r} needs an int dim >= {k}, got {dim!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"seed must be an int >= 0, got {seed!r}")
    rng = np.random.default_rng(seed)
    basis = mirrored = None
    if spec.embedding == "axes":
        active = tuple(int(i) for i in rng.choice(dim, size=k, replace=False))
        terms = spec.function(rng.random((4096, k)))[1]
    else:
        active = tuple(range(dim))
        if spec.embedding == "rotation":
            basis = np.linalg.qr(rng.standard_normal((dim, k)))[0]
        else:
            mirrored = rng.random(dim) < 0.5
        partial = SyntheticProblem(name, dim, seed, active, spec.optimum, (), basis, mirrored)
        terms = partial._evaluate(rng.random((4096, dim)))[1]
    thresholds = tuple(tuple(float(v) for v in np.quantile(t, LEVELS)) for t in terms.T)
    return SyntheticProblem(name, dim, seed, active, spec.optimum, thresholds, basis, mirrored)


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
        tell_rewards(optimizer, problem, X, y)
        scores.extend(y.tolist())
    return np.asarray(scores)


def tell_rewards(optimizer: Optimizer, problem: SyntheticProblem, X: np.ndarray,
                 y: np.ndarray) -> None:
    """Tell ``optimizer`` the scores ``y`` (n,) of designs X (n, dim) and their labels,
    and their per-task rewards where it ``wants_rewards`` and the problem has them
    (``conditional``)."""
    if optimizer.wants_rewards and hasattr(problem, "rewards"):
        optimizer.tell(X, y, problem.labels(X), rewards=problem.rewards(X))  # type: ignore
    else:
        optimizer.tell(X, y, problem.labels(X))
