"""Uniform random search: i.i.d. designs from ``[0, 1]^dim``."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from codesign.optim.base import Optimizer, check_tell, rng_state, set_rng_state
from codesign.optim.configs import UniformConfig

__all__ = ["UniformConfig", "UniformOptimizer"]


class UniformOptimizer(Optimizer):
    """I.i.d. uniform designs from a seeded numpy Generator.

    ``tell`` only checks its arguments: the proposals never depend on what was told, and a
    rejected design (score ``None``) is simply ignored.

    Args:
        dim: Dimension of the design space.
        seed: Seed of the generator.
        config: Its (empty) config.
    """

    name = "uniform"
    config_class = UniformConfig

    def __init__(self, dim: int, seed: int, config: UniformConfig | None = None) -> None:
        super().__init__(dim, seed, config or UniformConfig())
        self._rng = np.random.default_rng(self.seed)

    def ask(self, n: int) -> np.ndarray:
        """Draw ``n`` designs, shape (n, dim), uniformly from [0, 1)."""
        return self._rng.random((self._check_n(n), self.dim))

    def tell(
        self,
        X: np.ndarray,
        scores: Sequence[float | None] | np.ndarray,
        labels: np.ndarray | None = None,
    ) -> None:
        """Check the arguments (see ``Optimizer.tell``); nothing is kept."""
        check_tell(self.dim, X, scores, labels)

    def _extra_state(self) -> dict[str, Any]:
        return {"rng": rng_state(self._rng)}

    def _load_extra_state(self, state: dict[str, Any]) -> None:
        set_rng_state(self._rng, state["rng"])
