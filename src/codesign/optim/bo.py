"""Bayesian optimization: a GP over an input space and a batch acquisition.

An initial random design, then per ``ask(n)``: let the input space learn from the record
(nothing for the raw parameters; LABO trains its networks), fit a SingleTaskGP (float64,
inputs in [0, 1]^k, ``Standardize`` outputs, warm-started from the previous fit) to the
encoded record and maximize the acquisition for ``q = n`` over the input cube, or over a
trust region in it; decode.

Defaults (``BOConfig()``, ``method=bo``): BoTorch's current GP (dimension-scaled
lengthscale prior) and qLogNEI with a pruned baseline and starts sampled around the best.
``BO_PAPER`` (``method=bo_paper``) is the paper's: Matern-5/2 with Gamma priors and q-UCB
with 10 restarts and 1,024 raw samples.

UCB sign: the paper writes ``mu - beta * sigma`` (a typo for a maximization); ``qucb``
uses BoTorch's ``mu + sqrt(beta) * sigma`` (for q = 1; q-UCB is its Monte-Carlo form).

Rejected designs (score ``None``) are handled by ``rejected``: ``worst`` (default) puts
them in the GP with the worst score observed so far, recomputed at each fit, so the model
learns to avoid the regions that get rejected; ``exclude`` keeps them in the record only.

Pending designs: points asked and not yet told are passed to the acquisition as
``X_pending``. A told design leaves the pending set when it equals a pending design; a
told design that equals none (a replayed batch whose re-asked designs differ from the
recorded ones, a design the caller chose) takes the place of the oldest pending design,
so a tell of n designs always leaves at most ``max(0, p - n)`` pending.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch
from botorch.models import SingleTaskGP

from codesign.optim.base import History, Optimizer, check_tell, rng_state, set_rng_state
from codesign.optim.configs import BO_PAPER, BOConfig
from codesign.optim.gp import fit_gp, gp_targets, hyperparameters, propose
from codesign.optim.space import IdentitySpace, InputSpace, TrustRegion

__all__ = ["BOConfig", "BOOptimizer", "BO_PAPER", "lengthscales"]


def lengthscales(model: SingleTaskGP) -> np.ndarray:
    """The ARD lengthscales of a fitted GP, shape (k,), in units of its inputs."""
    kernel = model.covar_module
    kernel = getattr(kernel, "base_kernel", kernel)
    return kernel.lengthscale.detach().reshape(-1).numpy().copy()


class BOOptimizer(Optimizer):
    """A GP over an input space (the raw parameters by default), optionally in a trust region.

    ``ask`` returns uniform random designs while fewer than ``n_init`` designs have been
    told or are pending (since the last restart), or fewer than two simulated ones were
    told (a batch that starts in that phase is random as a whole). Afterwards it proposes
    by the acquisition on ``space.encode`` of the record, mapped back by ``space.decode``.

    Args:
        dim: Dimension of the design space.
        seed: Seed of the random design and of every fit and acquisition.
        config: Settings.
        space: The GP's input space; None is the raw parameters (``IdentitySpace``).
        region: A trust region to propose in (around the best design's input), or None
            for the whole input cube.
        restart: With a region: on its collapse, start afresh (a new initial design and a
            GP on the designs told since, as TuRBO does) instead of only resetting its size.

    Attributes:
        history: Every design told, with scores and labels.
        gp: The GP fitted for the last proposal (None before the first), for inspection.
        last_timings: Seconds the last proposal spent in ``prepare`` (the space's training),
            ``fit`` (encoding and GP fit) and ``acquisition`` (and decoding).
        restarts: Number of restarts so far (with a region and ``restart``).
    """

    name = "bo"
    config_class = BOConfig

    def __init__(
        self,
        dim: int,
        seed: int,
        config: BOConfig | None = None,
        space: InputSpace | None = None,
        region: TrustRegion | None = None,
        restart: bool = False,
    ) -> None:
        super().__init__(dim, seed, config or self.config_class())
        self.space: InputSpace = space or IdentitySpace(self.dim)
        self.region = region
        self._restart = restart
        self._rng = np.random.default_rng(self.seed)
        self.history = History(self.dim)
        self._pending = np.zeros((0, self.dim))
        self._since = 0  # first record the GP sees (moves at a restart)
        self._warm: dict[str, torch.Tensor] | None = None
        self.gp: SingleTaskGP | None = None
        self.last_timings: dict[str, float] = {}
        self.restarts = 0

    @property
    def last_losses(self) -> dict[str, float]:
        """The input space's mean training losses of the last proposal (LABO's)."""
        return self.space.last_losses

    @property
    def in_initial_design(self) -> bool:
        """Whether the next ``ask`` is uniform random."""
        config: BOConfig = self.config  # type: ignore[assignment]
        told = len(self.history) - self._since + len(self._pending)
        feasible = int((~np.isnan(self.history.scores[self._since :])).sum())
        return told < config.n_init or feasible < 2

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
        """Fit the GP on the encoded record and maximize the acquisition for ``q = n``."""
        config: BOConfig = self.config  # type: ignore[assignment]
        start = time.perf_counter()
        self.space.fit(self.history, seed)
        prepared = time.perf_counter()
        X, scores = self.history.X[self._since :], self.history.scores[self._since :]
        Z, y = gp_targets(self.space.encode(X), scores, config.rejected)
        warm = self._warm if config.warm_start else None
        self.gp = fit_gp(Z, y, config.kernel, seed, warm)
        self._warm = hyperparameters(self.gp)
        fitted = time.perf_counter()
        bounds = center = anchor = None
        if self.region is not None:
            best = int(np.nanargmax(scores))
            center = self.space.encode(X[best : best + 1])[0]
            bounds = self.region.bounds(center, lengthscales(self.gp))
            anchor = (center, X[best])
        pending = self.space.encode(self._pending) if len(self._pending) else None
        candidates = propose(
            self.gp,
            n,
            config.acquisition,
            config.beta,
            config.num_restarts,
            config.raw_samples,
            seed,
            pending,
            bounds,
            center,
        )
        X = np.clip(self.space.decode(candidates, anchor), 0.0, 1.0)
        self.last_timings = {
            "prepare": prepared - start,
            "fit": fitted - prepared,
            "acquisition": time.perf_counter() - fitted,
        }
        return X

    def tell(
        self,
        X: np.ndarray,
        scores: Sequence[float | None] | np.ndarray,
        labels: np.ndarray | None = None,
    ) -> None:
        """Record the designs (see ``Optimizer.tell``); told rows leave the pending set
        (see the module docstring); a trust region counts the batch."""
        told = check_tell(self.dim, X, scores, labels, self.history.n_tasks)
        config: BOConfig = self.config  # type: ignore[assignment]
        modelled = len(self.history) - self._since >= config.n_init
        before = self.history.scores[self._since :]
        best_before = np.nanmax(before) if np.isfinite(before).any() else None
        self.history.add(told)
        self._drop_pending(told.X)
        if self.region is not None and modelled and best_before is not None:
            self._count_batch(best_before, told.scores)

    def _drop_pending(self, X: np.ndarray) -> None:
        """Remove told designs from the pending set: equal rows first, then the oldest."""
        unmatched = 0
        for row in X:
            hits = np.flatnonzero(np.all(self._pending == row, axis=1))
            if len(hits):
                self._pending = np.delete(self._pending, hits[0], axis=0)
            else:
                unmatched += 1
        self._pending = self._pending[unmatched:]

    def _count_batch(self, best_before: float, scores: np.ndarray) -> None:
        """Resize the trust region by the batch's best; restart it when it collapsed."""
        assert self.region is not None
        feasible = scores[~np.isnan(scores)]
        improved = bool(len(feasible)) and feasible.max() > best_before + 1e-3 * abs(best_before)
        self.region.update(improved)
        if self.region.collapsed:
            self.region.reset()
            if self._restart:
                self._since = len(self.history)
                self._warm = None
                self.restarts += 1

    @property
    def pending(self) -> np.ndarray:
        """Designs asked and not yet told back, shape (p, dim)."""
        return self._pending.copy()

    def _extra_state(self) -> dict[str, Any]:
        return {
            "history": self.history.state_dict(),
            "pending": torch.from_numpy(self._pending.copy()),
            "rng": rng_state(self._rng),
            "since": self._since,
            "restarts": self.restarts,
            "warm": None if self._warm is None else {k: v.clone() for k, v in self._warm.items()},
            "region": None if self.region is None else self.region.state_dict(),
            "space": self.space.state_dict(),
        }

    def _load_extra_state(self, state: dict[str, Any]) -> None:
        self.history.load_state_dict(state["history"])
        self._pending = state["pending"].numpy().copy()
        set_rng_state(self._rng, state["rng"])
        self._since, self.restarts = int(state["since"]), int(state["restarts"])
        self._warm = state["warm"]
        if self.region is not None:
            self.region.load_state_dict(state["region"])
        self.space.load_state_dict(state["space"])
