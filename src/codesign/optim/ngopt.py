"""Nevergrad's optimizers (NGOpt by default) on ``[0, 1]^dim`` through Nevergrad's ask/tell.

The parametrization is one ``ng.p.Array`` of shape (dim,) bounded to [0, 1], its random
state seeded with the optimizer's seed and its step set to ``sigma`` (0.5 of the cube's
side by default, three times Nevergrad's 1/6: docs/optimizers.md); Nevergrad minimizes,
so it is told ``-score``.
``NGOpt`` picks its algorithm from the dimension, ``budget`` and ``num_workers``: at
d = 185, budget 200 and 2 workers it runs Nevergrad's CMA-ES (full covariance,
population 19, first step 0.15 sigma) inside its ``MetaModel``, whose quadratic surrogate
needs more designs than the budget holds. A design Nevergrad did not ask (a start design)
is told as a child of the parametrization with that value; an optimizer that refuses such
designs (``TellNotAskedNotSupportedError``) does without them. A rejected design under
``rejected=exclude`` and a dropped pending one are never told. Bookkeeping, rejected
designs and the replayed state: ``codesign.optim.library``.
"""

from __future__ import annotations

from typing import Any

import nevergrad as ng
import numpy as np
from nevergrad.common.errors import TellNotAskedNotSupportedError

from codesign.optim.configs import NGOptConfig
from codesign.optim.library import LibraryOptimizer

__all__ = ["NGOptConfig", "NGOptOptimizer"]


class NGOptOptimizer(LibraryOptimizer):
    """A Nevergrad optimizer driven by ask and tell (minimizing ``-score``).

    Args:
        dim: Dimension of the design space.
        seed: Seed of the parametrization's random state.
        config: Settings.

    Raises:
        ValueError: For an optimizer name Nevergrad does not know.

    Attributes:
        optimizer: The Nevergrad optimizer.
    """

    name = "ngopt"
    config_class = NGOptConfig

    def __init__(self, dim: int, seed: int, config: NGOptConfig | None = None) -> None:
        config = config or NGOptConfig()
        if config.optimizer not in ng.optimizers.registry:
            raise ValueError(
                f"NGOptConfig.optimizer {config.optimizer!r} is not a Nevergrad optimizer; "
                "use a name of nevergrad.optimizers.registry (NGOpt, CMA, TwoPointsDE, PSO, ...)"
            )
        super().__init__(dim, seed, config)

    def _new(self) -> None:
        config: NGOptConfig = self.config  # type: ignore[assignment]
        space = ng.p.Array(shape=(self.dim,), lower=0.0, upper=1.0)
        space.random_state = np.random.RandomState(self.seed)
        if config.sigma is not None:
            space.set_mutation(sigma=config.sigma)
        cls = ng.optimizers.registry[config.optimizer]
        self.optimizer = cls(
            parametrization=space, budget=config.budget, num_workers=config.num_workers
        )

    def _ask_one(self) -> tuple[np.ndarray, Any]:
        candidate = self.optimizer.ask()
        return np.asarray(candidate.value, dtype=np.float64), candidate

    def _tell(self, handle: Any | None, x: np.ndarray, score: float | None) -> None:
        if score is None:
            return
        if handle is None:
            handle = self.optimizer.parametrization.spawn_child(new_value=x)
        try:
            self.optimizer.tell(handle, -score)
        except TellNotAskedNotSupportedError:
            pass

    def _drop(self, handle: Any) -> None:
        """Nevergrad needs no word of a candidate that is never told."""
