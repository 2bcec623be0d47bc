"""Start any optimizer from given designs (a known hand to refine).

``StartFrom(optimizer, designs)`` asks the given designs first, in order, then whatever
the wrapped optimizer asks; every tell goes to the wrapped optimizer, so the given
designs enter its record (BO's GP and trust region, LABO's training data, CMA-ES's first
population, which CMA-ES ranks like any other). The wrapped optimizer's own first asks
are not consumed: a batch that mixes given and own designs asks it only for the rest.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import torch

from codesign.optim.base import Optimizer

__all__ = ["StartFrom"]


class StartFrom:
    """An optimizer whose first asks are given designs.

    Args:
        optimizer: The optimizer to start.
        designs: Designs, shape (m, dim), in [0, 1], asked first.

    Raises:
        ValueError: For designs of the wrong shape or outside [0, 1].
    """

    def __init__(self, optimizer: Optimizer, designs: np.ndarray) -> None:
        designs = np.asarray(designs, dtype=np.float64)
        if designs.ndim != 2 or designs.shape[1] != optimizer.dim or len(designs) == 0:
            raise ValueError(
                f"start designs must have shape (m, {optimizer.dim}) with m >= 1, "
                f"got {designs.shape}"
            )
        if not np.isfinite(designs).all() or designs.min() < 0.0 or designs.max() > 1.0:
            raise ValueError("start designs must be finite and lie in [0, 1]")
        self.optimizer = optimizer
        self.designs = designs
        self._asked = 0  # given designs handed out so far

    @property
    def dim(self) -> int:
        return self.optimizer.dim

    @property
    def wants_rewards(self) -> bool:
        return self.optimizer.wants_rewards

    def __getattr__(self, name: str) -> Any:
        # what the wrapped optimizer shows (last_losses, last_timings, history, ...)
        if name == "optimizer":
            raise AttributeError(name)
        return getattr(self.optimizer, name)

    def ask(self, n: int) -> np.ndarray:
        """The next given designs, then the wrapped optimizer's; shape (n, dim)."""
        n = self.optimizer._check_n(n)
        given = self.designs[self._asked : self._asked + n]
        self._asked += len(given)
        if len(given) == n:
            return given.copy()
        return np.concatenate([given, self.optimizer.ask(n - len(given))])

    def tell(
        self,
        X: np.ndarray,
        scores: Sequence[float | None] | np.ndarray,
        labels: np.ndarray | None = None,
        rewards: np.ndarray | None = None,
    ) -> None:
        """Tell the wrapped optimizer (see ``Optimizer.tell``; ``rewards`` only to one
        that ``wants_rewards``)."""
        if rewards is None:
            self.optimizer.tell(X, scores, labels)
        else:
            self.optimizer.tell(X, scores, labels, rewards=rewards)  # type: ignore[call-arg]

    def state_dict(self) -> dict[str, Any]:
        """The wrapped optimizer's state, the given designs and how many were asked."""
        return {
            **self.optimizer.state_dict(),
            "start": {"designs": torch.from_numpy(self.designs.copy()), "asked": self._asked},
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Resume from ``state_dict()``.

        Raises:
            ValueError: If the state was written with other start designs, or none.
        """
        start = state.get("start")
        if start is None or not np.array_equal(start["designs"].numpy(), self.designs):
            raise ValueError("state was written with other start designs")
        self.optimizer.load_state_dict({k: v for k, v in state.items() if k != "start"})
        self._asked = int(start["asked"])
