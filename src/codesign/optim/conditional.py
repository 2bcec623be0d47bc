"""``conditional``: a cheap synthetic problem with the hand problem's structure.

A design in ``[0, 1]^dim`` (dim >= ``USED``) is read as a hand-like thing:

* coordinate 0 is a switch, the *finger count* ``k = 2 + floor(5 x_0)`` (2..6);
* per finger ``i`` (6 slots) a block of ``1 + SLOTS`` coordinates: its *segment count*
  ``s_i = 2 + floor(3 u)`` (2..4) and ``SLOTS`` segment sizes, of which the first ``s_i``
  are read; a finger ``i >= k`` is not read at all;
* per task type ``t`` (3) a control block of ``CONTROLS`` coordinates per finger, read
  for the used fingers only;
* every other coordinate (``USED`` onwards) is never read.

Type ``t``'s reward is the mean over the used fingers of a Gaussian bump (width
``WIDTH``) around seeded targets of the finger's read sizes (shared by the types) and
its type-``t`` controls, scaled by how well ``k`` fingers and ``s_i`` segments suit
(``FINGER_FIT``, ``SEGMENT_FIT``: 3 fingers of 3 segments best, 4 fingers close). Each type has two
tasks: the reward and its square (a harder one). The score is the mean task reward less
a cost of ``FINGER_COST`` per finger and ``SEGMENT_COST`` per used segment; a success
label is a task reward of at least 0.5. ``structure`` says all of it to ``structured``,
as ``HandStructure`` says the hand's.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from codesign.optim.structured import Block

__all__ = ["ConditionalProblem", "ConditionalStructure", "make_conditional"]

FINGERS, SLOTS, CONTROLS, TYPES = 6, 4, 3, 3
FINGER_BLOCK = 1 + SLOTS
CONTROL_START = 1 + FINGERS * FINGER_BLOCK
USED = CONTROL_START + TYPES * FINGERS * CONTROLS  # 85 coordinates can be read
WIDTH = 0.3
FINGER_FIT = {2: 0.5, 3: 1.0, 4: 0.95, 5: 0.7, 6: 0.5}
SEGMENT_FIT = {2: 0.75, 3: 1.0, 4: 0.85}
FINGER_COST, SEGMENT_COST = 0.02, 0.004
INERT = 0.5


def _count(u: np.ndarray, low: int, n: int) -> np.ndarray:
    """The integer ``low + floor(n u)`` of unit values u (1 maps to the top bin)."""
    return low + np.minimum((u * n).astype(int), n - 1)


def _centre(count: np.ndarray, low: int, n: int) -> np.ndarray:
    """The unit value at the centre of ``count``'s bin."""
    return (count - low + 0.5) / n


def _size_index(i: int) -> np.ndarray:
    return 1 + i * FINGER_BLOCK + 1 + np.arange(SLOTS)


def _control_index(t: int, i: int) -> np.ndarray:
    return CONTROL_START + (t * FINGERS + i) * CONTROLS + np.arange(CONTROLS)


@dataclass(frozen=True)
class ConditionalStructure:
    """What the problem's layout says (a ``structured.Structure``).

    Attributes:
        dim: the design dimension.
        blocks: one per task type: the switch, every finger block and the type's
            controls, each of weight 1/3.
    """

    dim: int
    blocks: tuple[Block, ...] = field(init=False)

    def __post_init__(self) -> None:
        morphology = np.arange(CONTROL_START)
        blocks = tuple(Block(f"type{t}", np.concatenate(
            [morphology, *[_control_index(t, i) for i in range(FINGERS)]]), 1.0 / TYPES)
            for t in range(TYPES))
        object.__setattr__(self, "blocks", blocks)

    def counts(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Finger counts (n,) and segment counts (n, FINGERS) of designs X (n, dim)."""
        segments = X[:, 1 + np.arange(FINGERS) * FINGER_BLOCK]
        return _count(X[:, 0], 2, 5), _count(segments, 2, 3)

    def live(self, X: np.ndarray) -> np.ndarray:
        X = np.atleast_2d(X)
        k, s = self.counts(X)
        mask = np.zeros(X.shape, bool)
        mask[:, 0] = True
        for i in range(FINGERS):
            used = k > i
            mask[:, 1 + i * FINGER_BLOCK] = used
            mask[:, _size_index(i)] = used[:, None] & (np.arange(SLOTS)[None] < s[:, i:i + 1])
            for t in range(TYPES):
                mask[:, _control_index(t, i)] = used[:, None]
        return mask

    def canonical(self, X: np.ndarray) -> np.ndarray:
        X = np.atleast_2d(np.asarray(X, dtype=np.float64))
        k, s = self.counts(X)
        out = np.where(self.live(X), X, INERT)
        out[:, 0] = _centre(k, 2, 5)
        segment = 1 + np.arange(FINGERS) * FINGER_BLOCK
        out[:, segment] = np.where(k[:, None] > np.arange(FINGERS), _centre(s, 2, 3), INERT)
        return out

    def assess(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        k, s = self.counts(X)
        used = np.arange(FINGERS)[None] < k[:, None]
        cost = FINGER_COST * k + SEGMENT_COST * (s * used).sum(axis=1)
        return cost, np.zeros(len(X), bool)

    def targets(self, scores: np.ndarray, rewards: np.ndarray | None) -> np.ndarray:
        if rewards is None:
            return np.full((len(scores), TYPES), np.nan)
        return rewards.reshape(len(rewards), TYPES, 2).mean(axis=2)


@dataclass(frozen=True)
class ConditionalProblem:
    """The problem of the module docstring, for one seed (its bump targets).

    Attributes:
        name: ``conditional``.
        dim: the design dimension.
        seed: the seed of the targets.
        sizes: per finger the bump's centre over the sizes, shape (FINGERS, SLOTS).
        controls: per type and finger its centre over the controls, shape (TYPES,
            FINGERS, CONTROLS).
        optimum: the maximum score: 3 fingers of 3 segments on every target.
    """

    name: str
    dim: int
    seed: int
    sizes: np.ndarray = field(compare=False, repr=False)
    controls: np.ndarray = field(compare=False, repr=False)
    optimum: float = 0.0

    @property
    def structure(self) -> ConditionalStructure:
        return ConditionalStructure(self.dim)

    @property
    def n_tasks(self) -> int:
        return 2 * TYPES

    @property
    def active(self) -> tuple[int, ...]:
        """The coordinates some design reads."""
        return tuple(range(USED))

    @property
    def inactive(self) -> tuple[int, ...]:
        """The coordinates no design reads."""
        return tuple(range(USED, self.dim))

    def rewards(self, X: np.ndarray) -> np.ndarray:
        """Per-task rewards, shape (n, 6): per type its reward, then its square."""
        X = np.atleast_2d(X)
        k, s = self.structure.counts(X)
        out = np.zeros((len(X), TYPES))
        for t in range(TYPES):
            total = np.zeros(len(X))
            for i in range(FINGERS):
                read = np.arange(SLOTS)[None] < s[:, i:i + 1]
                sizes = (X[:, _size_index(i)] - self.sizes[i]) * read
                controls = X[:, _control_index(t, i)] - self.controls[t, i]
                bump = np.exp(-((sizes**2).sum(1) + (controls**2).sum(1)) / WIDTH**2)
                fit = np.vectorize(SEGMENT_FIT.get)(s[:, i])
                total += np.where(k > i, fit * bump, 0.0)
            out[:, t] = np.vectorize(FINGER_FIT.get)(k) * total / k
        return np.repeat(out, 2, axis=1) ** np.tile([1, 2], TYPES)

    def __call__(self, X: np.ndarray) -> np.ndarray:
        """Scores, shape (n,): the mean task reward less the cost."""
        return self.rewards(X).mean(axis=1) - self.structure.assess(np.atleast_2d(X))[0]

    def labels(self, X: np.ndarray) -> np.ndarray:
        """0/1 successes (n, 6): a task reward of at least 0.5."""
        return (self.rewards(X) >= 0.5).astype(float)


def make_conditional(dim: int = 185, seed: int = 0) -> ConditionalProblem:
    """The ``conditional`` problem in ``[0, 1]^dim`` with the targets of ``seed``.

    Raises:
        ValueError: a ``dim`` below ``USED`` or a negative seed.
    """
    if isinstance(dim, bool) or not isinstance(dim, int) or dim < USED:
        raise ValueError(f"problem 'conditional' needs an int dim >= {USED}, got {dim!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"seed must be an int >= 0, got {seed!r}")
    rng = np.random.default_rng(seed)
    sizes = rng.uniform(0.15, 0.85, (FINGERS, SLOTS))
    controls = rng.uniform(0.15, 0.85, (TYPES, FINGERS, CONTROLS))
    optimum = 1.0 - 3 * FINGER_COST - 9 * SEGMENT_COST  # 3 fingers of 3 segments, all hit
    return ConditionalProblem("conditional", dim, seed, sizes, controls, optimum)
