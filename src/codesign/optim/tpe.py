"""Optuna's samplers (TPE by default) on ``[0, 1]^dim`` through Optuna's ask-and-tell.

One in-memory study, maximizing, with one ``FloatDistribution(0, 1)`` per coordinate
(``x000``, ``x001``, ...) passed to ``study.ask``, so a multivariate sampler samples each
design jointly. A design Optuna did not ask (a start design) enters as a completed trial
(``study.add_trial``); a rejected design under ``rejected=exclude`` and a dropped pending
one are told as failed trials, which the samplers skip. Bookkeeping, rejected designs and
the replayed state: ``codesign.optim.library``.

Optuna's log lines of every trial are silenced (its logger is set to warnings) and its
experimental-feature warnings (multivariate TPE, constant liar) are not shown.
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
import optuna
from optuna.distributions import FloatDistribution
from optuna.trial import TrialState

from codesign.optim.configs import TPEConfig
from codesign.optim.library import LibraryOptimizer

__all__ = ["TPEConfig", "TPEOptimizer", "make_sampler"]

optuna.logging.set_verbosity(optuna.logging.WARNING)


def make_sampler(config: TPEConfig, seed: int) -> optuna.samplers.BaseSampler:
    """The seeded Optuna sampler ``config.sampler`` names."""
    if config.sampler == "tpe":
        return optuna.samplers.TPESampler(
            seed=seed,
            n_startup_trials=config.n_init,
            multivariate=config.multivariate,
            constant_liar=config.constant_liar,
            n_ei_candidates=config.n_ei_candidates,
        )
    if config.sampler == "gp":
        return optuna.samplers.GPSampler(seed=seed, n_startup_trials=config.n_init)
    if config.sampler == "qmc":
        return optuna.samplers.QMCSampler(seed=seed, scramble=True)
    return optuna.samplers.RandomSampler(seed=seed)


class TPEOptimizer(LibraryOptimizer):
    """An Optuna study driven by ask and tell (maximizing).

    Args:
        dim: Dimension of the design space.
        seed: Seed of the sampler.
        config: Settings.

    Attributes:
        study: The Optuna study (its trials: every design asked or told).
    """

    name = "tpe"
    config_class = TPEConfig

    def __init__(self, dim: int, seed: int, config: TPEConfig | None = None) -> None:
        super().__init__(dim, seed, config or TPEConfig())

    def _new(self) -> None:
        self._names = [f"x{i:03d}" for i in range(self.dim)]
        self._space = {n: FloatDistribution(0.0, 1.0) for n in self._names}
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            sampler = make_sampler(self.config, self.seed)  # type: ignore[arg-type]
        self.study = optuna.create_study(direction="maximize", sampler=sampler)

    def _ask_one(self) -> tuple[np.ndarray, Any]:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            trial = self.study.ask(self._space)
        return np.array([trial.params[n] for n in self._names]), trial.number

    def _tell(self, handle: Any | None, x: np.ndarray, score: float | None) -> None:
        state = TrialState.COMPLETE if score is not None else TrialState.FAIL
        if handle is not None:
            self.study.tell(handle, score, state=state)
            return
        params = {n: float(v) for n, v in zip(self._names, x, strict=True)}
        trial = optuna.trial.create_trial(
            state=state, value=score, params=params, distributions=self._space
        )
        self.study.add_trial(trial)

    def _drop(self, handle: Any) -> None:
        self.study.tell(handle, state=TrialState.FAIL)
