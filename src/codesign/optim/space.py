"""Input spaces of the GP and the trust region that ``turbo`` and ``labo`` propose in.

BO composes a GP over an *input space*: a map between designs in ``[0, 1]^dim`` and GP
inputs in ``[0, 1]^k`` that owns whatever it learns, its fit and its state (the way
BoTorch composes input transforms with a model). ``IdentitySpace`` is plain BO on the
raw parameters; LABO's learned latent space is ``codesign.optim.labo.LatentSpace``.

``TrustRegion`` is TuRBO-1's box (Eriksson et al. 2019): a box around the best point with
side ``length`` (relative to the cube), stretched per coordinate by the GP's
lengthscales, which doubles after ``success_tolerance`` improving batches in a row and
halves after ``failure_tolerance`` batches without improvement.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from codesign.optim.base import History

__all__ = ["IdentitySpace", "InputSpace", "TrustRegion"]


class InputSpace(Protocol):
    """What BO needs of the space its GP works in.

    Attributes:
        dim: Dimension ``k`` of the GP inputs.
        last_losses: Mean training losses of the last ``fit`` (empty if nothing trains).
    """

    dim: int
    last_losses: dict[str, float]

    def fit(self, history: History, seed: int) -> None:
        """Learn from the told designs before a GP fit (no-op if nothing is learned)."""

    def encode(self, X: np.ndarray) -> np.ndarray:
        """GP inputs, shape (m, k), in [0, 1], of designs (m, design dim)."""

    def decode(self, Z: np.ndarray, anchor: tuple[np.ndarray, np.ndarray] | None = None
               ) -> np.ndarray:
        """Designs, shape (m, design dim), in [0, 1], of GP inputs (m, k); ``anchor``: an
        input (k,) and the design (design dim,) it must decode to (the trust region's
        centre and the best design), for a space whose round trip is not exact."""

    def state_dict(self) -> dict[str, Any]:
        """The space's learned state (plain data)."""

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore ``state_dict()``."""


class IdentitySpace:
    """The raw parameters: the GP works on the designs themselves."""

    def __init__(self, dim: int) -> None:
        self.dim = dim
        self.last_losses: dict[str, float] = {}

    def fit(self, history: History, seed: int) -> None:
        """Nothing to learn."""

    def encode(self, X: np.ndarray) -> np.ndarray:
        """The designs themselves."""
        return X

    def decode(self, Z: np.ndarray, anchor: tuple[np.ndarray, np.ndarray] | None = None
               ) -> np.ndarray:
        """The inputs themselves (exact: an anchor already decodes to its design)."""
        return Z

    def state_dict(self) -> dict[str, Any]:
        return {}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Nothing to restore."""


@dataclass
class TrustRegion:
    """TuRBO-1's adaptive box in a ``[0, 1]^k`` input space.

    Attributes:
        length_init: Side of a new region (relative to the cube's side).
        length_min: A region smaller than this has collapsed (the method restarts it).
        length_max: The largest side.
        success_tolerance: Improving batches in a row that double the side.
        failure_tolerance: Batches in a row without improvement that halve the side.
        length: The current side.
        successes: Improving batches in a row so far.
        failures: Batches without improvement in a row so far.
    """

    length_init: float
    length_min: float
    length_max: float
    success_tolerance: int
    failure_tolerance: int
    length: float = 0.0
    successes: int = 0
    failures: int = 0

    def __post_init__(self) -> None:
        if self.length == 0.0:
            self.length = self.length_init

    @classmethod
    def from_config(cls, config: Any) -> TrustRegion:
        """A new region with the ``length_*`` and ``*_tolerance`` fields of a method's
        config (``TuRBOConfig``, ``LABOConfig``)."""
        return cls(config.length_init, config.length_min, config.length_max,
                   config.success_tolerance, config.failure_tolerance)

    @property
    def collapsed(self) -> bool:
        """Whether the side fell below ``length_min``."""
        return self.length < self.length_min

    def reset(self) -> None:
        """A new region of side ``length_init``."""
        self.length, self.successes, self.failures = self.length_init, 0, 0

    def update(self, improved: bool) -> None:
        """Count one told batch and resize the region (TuRBO-1's rule)."""
        if improved:
            self.successes, self.failures = self.successes + 1, 0
        else:
            self.successes, self.failures = 0, self.failures + 1
        if self.successes >= self.success_tolerance:
            self.length, self.successes = min(2.0 * self.length, self.length_max), 0
        elif self.failures >= self.failure_tolerance:
            self.length, self.failures = self.length / 2.0, 0

    def bounds(self, center: np.ndarray, lengthscales: np.ndarray | None) -> np.ndarray:
        """The box around ``center``, shape (2, k), clipped to [0, 1].

        Args:
            center: The best point's GP input, shape (k,).
            lengthscales: The GP's lengthscales, shape (k,), or None for a cube: the side
                of coordinate i is ``length * w_i / prod(w)^(1/k)`` with ``w`` the
                lengthscales, so the box keeps the volume of a cube of side ``length``.
        """
        half = np.full(center.shape, self.length / 2.0)
        if lengthscales is not None:
            w = np.asarray(lengthscales, dtype=np.float64)
            half = half * w / np.exp(np.mean(np.log(w)))
        return np.stack([np.clip(center - half, 0.0, 1.0), np.clip(center + half, 0.0, 1.0)])

    def state_dict(self) -> dict[str, Any]:
        return {"length": self.length, "successes": self.successes, "failures": self.failures}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.length = float(state["length"])
        self.successes, self.failures = int(state["successes"]), int(state["failures"])
