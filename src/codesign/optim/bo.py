"""Bayesian optimization with a GP on the raw design parameters and batch UCB.

An initial random design, then per ``ask(n)``: fit a SingleTaskGP (float64, inputs in
[0, 1], ``Standardize`` outputs) to everything told and maximize ``qUpperConfidenceBound``
for ``q = n`` (``num_restarts`` starts chosen among ``raw_samples`` random points).

UCB sign: the paper writes ``mu - beta * sigma`` (a typo for a maximization); this uses
BoTorch's ``mu + sqrt(beta) * sigma`` (for q = 1; q-UCB is its Monte-Carlo batch form).

Rejected designs (score ``None``) are handled by ``rejected``: ``worst`` (default) puts
them in the GP with the worst score observed so far, recomputed at each fit, so the model
learns to avoid the regions that get rejected; ``exclude`` keeps them in the record only.

Pending designs: points asked and not yet told back verbatim are passed to q-UCB as
``X_pending`` so that two asks without a tell in between do not propose the same points.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from botorch.models import SingleTaskGP

from codesign.optim.base import (
    Config,
    History,
    Optimizer,
    check_tell,
    require_choice,
    require_positive,
    rng_state,
    set_rng_state,
)
from codesign.optim.gp import KERNELS, REJECTED_RULES, fit_gp, gp_targets, propose_ucb

__all__ = ["BOConfig", "BOOptimizer"]


@dataclass(frozen=True)
class BOConfig(Config):
    """Settings of GP-UCB.

    Attributes:
        kernel: ``matern`` (the paper's Matern-5/2 ARD ScaleKernel) or ``default``
            (BoTorch's current SingleTaskGP default).
        beta: UCB's exploration weight (``mu + sqrt(beta) sigma``).
        n_init: Number of uniform random designs before the first GP fit.
        num_restarts: Starting points of the acquisition's gradient ascent (paper: 10).
        raw_samples: Random points scored to choose those starts (paper: 1024).
        rejected: ``worst`` or ``exclude``: what the GP makes of a rejected design.
    """

    kernel: str = "matern"
    beta: float = 2.0
    n_init: int = 10
    num_restarts: int = 10
    raw_samples: int = 1024
    rejected: str = "worst"

    def __post_init__(self) -> None:
        super().__post_init__()
        require_choice(self, "kernel", KERNELS)
        require_choice(self, "rejected", REJECTED_RULES)
        require_positive(self, "beta", "n_init", "num_restarts", "raw_samples")


class BOOptimizer(Optimizer):
    """GP-UCB on the raw parameters; the base of LABO, which swaps the GP's input space.

    ``ask`` returns uniform random designs while fewer than ``n_init`` designs have been
    told or are pending, or fewer than two simulated ones were told (a batch that starts
    in that phase is random as a whole). Afterwards it calls ``_prepare`` and proposes by
    q-UCB on the inputs ``_to_gp(X)``, mapped back to designs by ``_from_gp``; here both
    are the identity.

    Args:
        dim: Dimension of the design space.
        seed: Seed of the random design and of every fit and acquisition.
        config: Settings.

    Attributes:
        history: Every design told, with scores and labels.
        gp: The GP fitted for the last proposal (None before the first), for inspection.
        last_timings: Seconds the last proposal spent in ``prepare`` (LABO's training),
            ``fit`` (encoding and GP fit) and ``acquisition`` (q-UCB and decoding).
    """

    name = "bo"
    config_class = BOConfig

    def __init__(self, dim: int, seed: int, config: BOConfig | None = None) -> None:
        super().__init__(dim, seed, config or self.config_class())
        self._rng = np.random.default_rng(self.seed)
        self.history = History(self.dim)
        self._pending = np.zeros((0, self.dim))
        self.gp: SingleTaskGP | None = None
        self.last_timings: dict[str, float] = {}

    @property
    def in_initial_design(self) -> bool:
        """Whether the next ``ask`` is uniform random."""
        config: BOConfig = self.config  # type: ignore[assignment]
        told = len(self.history) + len(self._pending)
        return told < config.n_init or self.history.n_feasible < 2

    def ask(self, n: int) -> np.ndarray:
        """Propose ``n`` designs, shape (n, dim), in [0, 1] (see the class docstring)."""
        n = self._check_n(n)
        if self.in_initial_design:
            X = self._rng.random((n, self.dim))
        else:
            X = self._propose(n, seed=int(self._rng.integers(2**31)))
        self._pending = np.concatenate([self._pending, X])
        return X

    def _propose(self, n: int, seed: int) -> np.ndarray:
        """Fit the GP on ``_to_gp`` of the record and maximize q-UCB for ``q = n``."""
        config: BOConfig = self.config  # type: ignore[assignment]
        start = time.perf_counter()
        self._prepare(seed)
        prepared = time.perf_counter()
        Z, y = gp_targets(self._to_gp(self.history.X), self.history.scores, config.rejected)
        self.gp = fit_gp(Z, y, config.kernel, seed)
        fitted = time.perf_counter()
        pending = self._to_gp(self._pending) if len(self._pending) else None
        candidates = propose_ucb(
            self.gp, n, config.beta, config.num_restarts, config.raw_samples, seed, pending
        )
        X = self._from_gp(candidates)
        self.last_timings = {
            "prepare": prepared - start,
            "fit": fitted - prepared,
            "acquisition": time.perf_counter() - fitted,
        }
        return X

    def _prepare(self, seed: int) -> None:
        """Hook run before each GP fit (LABO trains its networks here)."""

    def _to_gp(self, X: np.ndarray) -> np.ndarray:
        """GP inputs of designs: shape (m, dim) -> (m, k); the identity here."""
        return X

    def _from_gp(self, Z: np.ndarray) -> np.ndarray:
        """Designs of GP inputs: shape (m, k) -> (m, dim); the identity here."""
        return Z

    def tell(
        self,
        X: np.ndarray,
        scores: Sequence[float | None] | np.ndarray,
        labels: np.ndarray | None = None,
    ) -> None:
        """Record the designs (see ``Optimizer.tell``); told rows leave the pending set."""
        told = check_tell(self.dim, X, scores, labels, self.history.n_tasks)
        self.history.add(told)
        for row in told.X:
            hits = np.flatnonzero(np.all(self._pending == row, axis=1))
            if len(hits):
                self._pending = np.delete(self._pending, hits[0], axis=0)

    @property
    def pending(self) -> np.ndarray:
        """Designs asked and not yet told back, shape (p, dim)."""
        return self._pending.copy()

    def _extra_state(self) -> dict[str, Any]:
        return {
            "history": self.history.state_dict(),
            "pending": torch.from_numpy(self._pending.copy()),
            "rng": rng_state(self._rng),
        }

    def _load_extra_state(self, state: dict[str, Any]) -> None:
        self.history.load_state_dict(state["history"])
        self._pending = state["pending"].numpy().copy()
        set_rng_state(self._rng, state["rng"])
