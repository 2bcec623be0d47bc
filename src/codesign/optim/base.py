"""The optimizer interface shared by all methods, its input checks and its told-data record.

An optimizer works on the unit cube ``[0, 1]^dim`` and maximizes a score. It is driven by
``ask(n)`` (propose ``n`` designs) and ``tell(X, scores, labels, rewards)`` (report what the
designs scored). A design rejected without simulation is told with the score ``None``; a
method documents what it does with it. Labels are per-task 0/1 successes (LABO uses them);
an optimizer whose ``wants_rewards`` is True is also told the per-task rewards the score
is made of (``structured``).

State dicts hold only plain data: dicts, lists, strings, numbers, booleans, ``None`` and
torch tensors, so they survive ``torch.save`` / ``torch.load(weights_only=True)``.
"""

from __future__ import annotations

import dataclasses
from abc import ABC, abstractmethod
from collections.abc import Sequence
from typing import Any, ClassVar

import numpy as np
import torch

from codesign.optim.configs import Config, require_choice, require_positive

__all__ = [
    "Config",
    "History",
    "Optimizer",
    "Told",
    "check_tell",
    "require_choice",
    "require_positive",
    "rng_state",
    "set_rng_state",
]


@dataclasses.dataclass(frozen=True)
class Told:
    """A checked ``tell``.

    Attributes:
        X: Designs, shape (n, dim), float64 in [0, 1].
        scores: Scores, shape (n,), float64; NaN marks a rejected design (told as None).
        labels: 0/1 successes, shape (n, n_tasks), float64, or None when none were told.
        rewards: Per-task rewards, shape (n, n_tasks), float64, NaN rows for rejected
            designs, or None when none were told.
    """

    X: np.ndarray
    scores: np.ndarray
    labels: np.ndarray | None
    rewards: np.ndarray | None = None

    @property
    def feasible(self) -> np.ndarray:
        """Boolean mask, shape (n,), of the designs that were simulated."""
        return ~np.isnan(self.scores)


def check_tell(
    dim: int,
    X: np.ndarray,
    scores: Sequence[float | None] | np.ndarray,
    labels: np.ndarray | None,
    n_tasks: int | None = None,
    rewards: np.ndarray | None = None,
) -> Told:
    """Check and convert the arguments of ``tell``.

    Args:
        dim: Dimension of the design space.
        X: Designs, shape (n, dim), in [0, 1].
        scores: n scores; ``None`` for a design rejected without simulation.
        labels: 0/1 successes, shape (n, n_tasks), or None.
        n_tasks: Number of tasks told before, if any; later labels must match it.
        rewards: Per-task rewards, shape (n, n_tasks), finite where the score is not None
            (NaN or anything in a rejected design's row), or None.

    Returns:
        The checked data.

    Raises:
        ValueError: For wrong shapes, points outside [0, 1], NaN or infinite scores,
            labels other than 0/1, non-finite rewards of a simulated design or a changed
            number of tasks.
    """
    X = np.asarray(X, dtype=np.float64)
    if X.ndim != 2 or X.shape[1] != dim:
        raise ValueError(f"X must have shape (n, {dim}), got {X.shape}")
    if not np.all(np.isfinite(X)) or X.min(initial=0.0) < 0.0 or X.max(initial=1.0) > 1.0:
        raise ValueError("X must be finite and lie in [0, 1]")
    if isinstance(scores, np.ndarray) and scores.dtype != object:
        if scores.ndim != 1:
            raise ValueError(f"scores must have shape ({len(X)},), got {scores.shape}")
        if np.isnan(scores).any():
            raise ValueError("scores contain NaN; tell a rejected design with None")
        values = scores.astype(np.float64)
    else:
        items = list(scores)
        if any(s is not None and np.ndim(s) != 0 for s in items):
            raise ValueError("scores must be a flat sequence of numbers or None")
        if any(s is not None and np.isnan(float(s)) for s in items):
            raise ValueError("scores contain NaN; tell a rejected design with None")
        values = np.array([np.nan if s is None else float(s) for s in items], dtype=np.float64)
    if values.shape != (len(X),):
        raise ValueError(f"scores must have shape ({len(X)},), got {values.shape}")
    if np.isinf(values).any():
        raise ValueError("scores must be finite")
    if labels is not None:
        labels = np.asarray(labels, dtype=np.float64)
        if labels.ndim != 2 or labels.shape[0] != len(X) or labels.shape[1] < 1:
            raise ValueError(f"labels must have shape ({len(X)}, n_tasks), got {labels.shape}")
        if n_tasks is not None and labels.shape[1] != n_tasks:
            raise ValueError(f"labels must have {n_tasks} tasks as before, got {labels.shape[1]}")
        if not np.isin(labels, (0.0, 1.0)).all():
            raise ValueError("labels must be 0 or 1")
    return Told(X, values, labels, _check_rewards(rewards, values, n_tasks))


def _check_rewards(rewards: np.ndarray | None, scores: np.ndarray,
                   n_tasks: int | None) -> np.ndarray | None:
    """``rewards`` (n, n_tasks) as float64 with rejected rows NaN, checked (see
    ``check_tell``)."""
    if rewards is None:
        return None
    rewards = np.array(rewards, dtype=np.float64)
    n = len(scores)
    if rewards.ndim != 2 or rewards.shape[0] != n or rewards.shape[1] < 1:
        raise ValueError(f"rewards must have shape ({n}, n_tasks), got {rewards.shape}")
    if n_tasks is not None and rewards.shape[1] != n_tasks:
        raise ValueError(f"rewards must have {n_tasks} tasks as before, got {rewards.shape[1]}")
    feasible = ~np.isnan(scores)
    if not np.isfinite(rewards[feasible]).all():
        raise ValueError("rewards must be finite for every design with a score")
    rewards[~feasible] = np.nan
    return rewards


class History:
    """Every design told so far, with its score (NaN if rejected) and labels (NaN if none).

    Attributes:
        X: Designs, shape (N, dim).
        scores: Scores, shape (N,); NaN marks rejected designs.
        labels: Labels, shape (N, n_tasks), NaN rows where none were told; None until the
            first labels arrive.
        rewards: Per-task rewards, shape (N, n_tasks), NaN rows where none were told
            (and for rejected designs); None until the first rewards arrive.
    """

    def __init__(self, dim: int) -> None:
        self.X = np.zeros((0, dim))
        self.scores = np.zeros(0)
        self.labels: np.ndarray | None = None
        self.rewards: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.X)

    @property
    def n_tasks(self) -> int | None:
        """Number of tasks in the labels or rewards, or None before any."""
        told = self.labels if self.labels is not None else self.rewards
        return None if told is None else told.shape[1]

    @property
    def n_feasible(self) -> int:
        """Number of designs that were simulated (score not None)."""
        return int((~np.isnan(self.scores)).sum())

    def add(self, told: Told) -> None:
        """Append a checked ``tell``; rows without labels (rewards) get NaN ones."""
        n_old = len(self)
        self.X = np.concatenate([self.X, told.X])
        self.scores = np.concatenate([self.scores, told.scores])
        self.labels = _appended(self.labels, told.labels, n_old, len(told.X))
        self.rewards = _appended(self.rewards, told.rewards, n_old, len(told.X))

    def state_dict(self) -> dict[str, Any]:
        """The record as tensors (labels None before any)."""
        return {
            "X": torch.from_numpy(self.X.copy()),
            "scores": torch.from_numpy(self.scores.copy()),
            "labels": None if self.labels is None else torch.from_numpy(self.labels.copy()),
            "rewards": None if self.rewards is None else torch.from_numpy(self.rewards.copy()),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore the record from ``state_dict()`` (one written before rewards were
        recorded restores none)."""
        self.X = state["X"].numpy().copy()
        self.scores = state["scores"].numpy().copy()
        self.labels = None if state["labels"] is None else state["labels"].numpy().copy()
        rewards = state.get("rewards")
        self.rewards = None if rewards is None else rewards.numpy().copy()


def _appended(old: np.ndarray | None, new: np.ndarray | None, n_old: int,
              n_new: int) -> np.ndarray | None:
    """Per-task rows ``old`` (n_old, tasks) with ``new`` (n_new, tasks) appended, NaN rows
    standing in for whichever is None; None while both are."""
    if old is None and new is None:
        return None
    tasks = (new if new is not None else old).shape[1]
    old = np.full((n_old, tasks), np.nan) if old is None else old
    new = np.full((n_new, tasks), np.nan) if new is None else new
    return np.concatenate([old, new])


def rng_state(rng: np.random.Generator) -> dict[str, Any]:
    """A numpy Generator's state as plain data (the 128-bit PCG64 words as strings)."""
    state = rng.bit_generator.state
    return {
        "bit_generator": state["bit_generator"],
        "state": {k: str(v) for k, v in state["state"].items()},
        "has_uint32": state["has_uint32"],
        "uinteger": state["uinteger"],
    }


def set_rng_state(rng: np.random.Generator, state: dict[str, Any]) -> None:
    """Restore a state written by ``rng_state``."""
    rng.bit_generator.state = {
        "bit_generator": state["bit_generator"],
        "state": {k: int(v) for k, v in state["state"].items()},
        "has_uint32": state["has_uint32"],
        "uinteger": state["uinteger"],
    }


class Optimizer(ABC):
    """Ask/tell maximizer on ``[0, 1]^dim``.

    Subclasses set ``name`` and ``config_class``, implement ``ask``, ``tell``,
    ``_extra_state`` and ``_load_extra_state``; the common header of the state dict
    (method, dim, seed, config) is written and checked here.

    Args:
        dim: Dimension of the design space (>= 1).
        seed: Seed of every random choice the optimizer makes.
        config: The method's validated config.
    """

    name: ClassVar[str]
    config_class: ClassVar[type[Config]]
    #: Config fields that do not change what the optimizer proposes (not checked on load).
    runtime_fields: ClassVar[tuple[str, ...]] = ()
    #: Whether ``from_options`` takes the problem's ``structure`` (``optim.structured``).
    uses_structure: ClassVar[bool] = False
    #: Whether ``tell`` takes the per-task ``rewards`` (the loop passes them only then).
    wants_rewards: ClassVar[bool] = False

    def __init__(self, dim: int, seed: int, config: Config) -> None:
        if isinstance(dim, bool) or not isinstance(dim, int | np.integer) or dim < 1:
            raise ValueError(f"dim must be a positive int, got {dim!r}")
        if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
            raise ValueError(f"seed must be a non-negative int, got {seed!r}")
        self.dim = int(dim)
        self.seed = int(seed)
        self.config = config

    @abstractmethod
    def ask(self, n: int) -> np.ndarray:
        """Propose designs.

        Args:
            n: Number of designs (>= 1).

        Returns:
            Designs, shape (n, dim), float64 in [0, 1].
        """

    @abstractmethod
    def tell(
        self,
        X: np.ndarray,
        scores: Sequence[float | None] | np.ndarray,
        labels: np.ndarray | None = None,
    ) -> None:
        """Report the scores of designs. An optimizer whose ``wants_rewards`` is True
        also takes ``rewards``: rewards per training task, shape (n, n_tasks) (a rejected
        design's row is ignored), or None.

        Args:
            X: Designs, shape (n, dim), in [0, 1].
            scores: n scores to maximize; ``None`` for a design rejected unsimulated.
            labels: 0/1 successes per training task, shape (n, n_tasks), or None.

        Raises:
            ValueError: For wrong shapes, NaN scores or labels other than 0/1.
        """

    @abstractmethod
    def _extra_state(self) -> dict[str, Any]:
        """The method's own state (plain data)."""

    @abstractmethod
    def _load_extra_state(self, state: dict[str, Any]) -> None:
        """Restore the method's own state from ``_extra_state()``."""

    def state_dict(self) -> dict[str, Any]:
        """Everything needed to resume: a fresh optimizer made with the same arguments and
        loaded with this state asks what this one would ask.

        Returns:
            Plain data (dicts, lists, numbers, strings, tensors).
        """
        return {
            "method": self.name,
            "dim": self.dim,
            "seed": self.seed,
            "config": self.config.to_dict(),
            **self._extra_state(),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Resume from ``state_dict()``.

        Args:
            state: A state written by an optimizer of the same method, dim, seed and
                config (runtime-only fields such as a cache folder may differ).

        Raises:
            ValueError: If the state belongs to another method, dim, seed or config.
        """
        mine = {"method": self.name, "dim": self.dim, "seed": self.seed}
        theirs = {k: state.get(k) for k in mine}
        if theirs != mine:
            raise ValueError(f"state is for {theirs}, this optimizer is {mine}")
        config = {k: v for k, v in self.config.to_dict().items() if k not in self.runtime_fields}
        saved = {k: v for k, v in state["config"].items() if k not in self.runtime_fields}
        if saved != config:
            diff = sorted(k for k in config if config[k] != saved.get(k))
            raise ValueError(f"state was written with another config (differs in {diff})")
        self._load_extra_state(state)

    @classmethod
    def from_options(cls, dim: int, seed: int, options: dict[str, Any]) -> Optimizer:
        """Make the optimizer from keyword options (the config's fields).

        Raises:
            ValueError: For an unknown option or an invalid value.
        """
        return cls(dim, seed, cls.config_class.from_options(options))

    def _check_n(self, n: int) -> int:
        """Validate the ``n`` of ``ask``."""
        if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
            raise ValueError(f"n must be a positive int, got {n!r}")
        return int(n)
