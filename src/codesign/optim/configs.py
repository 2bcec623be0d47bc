"""The settings of every method: frozen dataclasses, the one source of their defaults.

The plain defaults are the settings that work best here (docs/optimizers.md); the
``*_PAPER`` dicts are the paper's supplementary values that differ from them. This module
imports neither torch nor BoTorch nor Lightning, so the app can register these classes as
Hydra schemas (``codesign.app.config``) without loading them.

Fields are plain ``int``, ``float``, ``str``, ``bool`` or ``X | None``; ``Config`` checks
their types, each class its ranges and choices, with a one-line ``ValueError``.
"""

from __future__ import annotations

import dataclasses
import typing
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

__all__ = [
    "ACQUISITIONS",
    "BOConfig",
    "BO_PAPER",
    "CMAESConfig",
    "CMAES_PAPER",
    "Config",
    "KERNELS",
    "LABOConfig",
    "LABO_ADDED",
    "LABO_PAPER",
    "NGOptConfig",
    "OPTUNA_SAMPLERS",
    "REJECTED_RULES",
    "TPEConfig",
    "SURROGATES",
    "StructuredConfig",
    "TuRBOConfig",
    "UniformConfig",
    "initial_design_size",
    "require_choice",
    "require_positive",
]

#: ``default``: BoTorch 0.18's SingleTaskGP defaults (RBF with dimension-scaled log-normal
#: lengthscale priors, Hvarfner et al. 2024). ``matern``: the paper's (BoTorch 2021
#: default) Matern-5/2 ARD kernel in a ScaleKernel with Gamma priors and a Gamma noise prior.
KERNELS = ("default", "matern")
#: ``qlognei``: q-log noisy expected improvement with a pruned baseline (Ament et al. 2023).
#: ``qucb``: the paper's q-UCB, ``mu + sqrt(beta) sigma`` for q = 1.
ACQUISITIONS = ("qlognei", "qucb")
#: ``worst``: a rejected design enters the GP with the worst score observed so far.
#: ``exclude``: it is kept in the record but left out of the GP.
REJECTED_RULES = ("worst", "exclude")
#: What LABO's GP models: ``latent``: the score over the latents of the told designs (the
#: paper's); ``raw``: the score over the designs themselves, its acquisition maximized over
#: decoded latents of the trust region.
SURROGATES = ("latent", "raw")
#: Share of a run's budget spent on the uniform initial design of the GP methods.
INITIAL_SHARE = 0.05


def initial_design_size(budget: int, batch: int) -> int:
    """Uniform designs before the first GP fit for a run of ``budget`` evaluations asked
    ``batch`` at a time: 5% of the budget, at least two batches (10 at the paper's 200
    and 2, the ``n_init`` default; the app sets ``n_init`` to this, docs/optimizers.md)."""
    return max(2 * batch, round(INITIAL_SHARE * budget))


class Config:
    """Mixin for the frozen dataclass configs: checks the type of every field.

    Fields are plain ``int``, ``float``, ``str``, ``bool`` or ``X | None``. An ``int`` is
    accepted (and stored as ``float``) for a ``float`` field; a ``bool`` is never taken for
    a number. Subclasses call ``super().__post_init__()`` and then check their ranges.
    """

    def __post_init__(self) -> None:
        hints = typing.get_type_hints(type(self))
        for field in dataclasses.fields(self):  # type: ignore[arg-type]
            value = getattr(self, field.name)
            allowed = typing.get_args(hints[field.name]) or (hints[field.name],)
            if value is None and type(None) in allowed:
                continue
            if float in allowed and isinstance(value, int) and not isinstance(value, bool):
                object.__setattr__(self, field.name, float(value))
                continue
            ok = any(
                isinstance(value, t) and not (t is not bool and isinstance(value, bool))
                for t in allowed
                if t is not type(None)
            )
            if not ok:
                names = " | ".join("None" if t is type(None) else t.__name__ for t in allowed)
                raise ValueError(
                    f"{type(self).__name__}.{field.name} must be {names}, got {value!r}"
                )

    @classmethod
    def from_options(cls, options: dict[str, Any]) -> Config:
        """Build the config from keyword options, naming any unknown one.

        Args:
            options: Field names and values.

        Returns:
            The validated config.

        Raises:
            ValueError: For an unknown option or an invalid value.
        """
        names = [f.name for f in dataclasses.fields(cls)]  # type: ignore[arg-type]
        unknown = sorted(set(options) - set(names))
        if unknown:
            raise ValueError(
                f"unknown option(s) {', '.join(unknown)} for {cls.__name__}; "
                f"allowed: {', '.join(names)}"
            )
        return cls(**options)

    def to_dict(self) -> dict[str, Any]:
        """The fields as a plain dict."""
        return dataclasses.asdict(self)  # type: ignore[call-overload]


def require_positive(config: Config, *names: str) -> None:
    """Raise ValueError unless each named field of ``config`` is > 0."""
    for name in names:
        if getattr(config, name) <= 0:
            raise ValueError(f"{type(config).__name__}.{name} must be > 0")


def require_choice(config: Config, name: str, allowed: Sequence[str]) -> None:
    """Raise ValueError unless the named field of ``config`` is one of ``allowed``."""
    if getattr(config, name) not in allowed:
        raise ValueError(
            f"{type(config).__name__}.{name} must be one of {', '.join(allowed)}, "
            f"got {getattr(config, name)!r}"
        )


@dataclass(frozen=True)
class UniformConfig(Config):
    """Uniform random search has no settings."""


@dataclass(frozen=True)
class CMAESConfig(Config):
    """Settings of CMA-ES.

    Attributes:
        popsize: Population size; None takes pycma's default ``4 + floor(3 ln dim)``
            (19 for 185 dimensions).
        sigma0: Initial step size, relative to the unit cube's side.
        x0: Initial mean, the same for every coordinate (the cube's centre by default).
        separable: Learn only a diagonal covariance (pycma's ``CMA_diagonal``): full
            CMA-ES learns almost no covariance in the ~10 generations of a 200-evaluation
            budget at d = 185, and the diagonal adapts each coordinate's step size faster.
    """

    popsize: int | None = None
    sigma0: float = 0.25
    x0: float = 0.5
    separable: bool = True

    def __post_init__(self) -> None:
        super().__post_init__()
        require_positive(self, "sigma0")
        if self.popsize is not None and self.popsize < 2:
            raise ValueError("CMAESConfig.popsize must be >= 2 or None")
        if not 0.0 <= self.x0 <= 1.0:
            raise ValueError("CMAESConfig.x0 must lie in [0, 1]")


#: The paper's CMA-ES: pycma's defaults, full covariance.
CMAES_PAPER: dict[str, Any] = {"separable": False}


@dataclass(frozen=True)
class BOConfig(Config):
    """Settings of BO (defaults: the best measured, docs/optimizers.md).

    Attributes:
        kernel: ``default`` (BoTorch's current SingleTaskGP: RBF, dimension-scaled
            lengthscale prior) or ``matern`` (the paper's Matern-5/2 ARD with Gamma priors).
        acquisition: ``qlognei`` (q-log noisy EI, pruned baseline) or ``qucb`` (the paper's).
        beta: q-UCB's exploration weight (``mu + sqrt(beta) sigma``); unused by qLogNEI.
        n_init: Number of uniform random designs before the first GP fit; the default
            is ``initial_design_size(200, 2)`` (the paper's budget and batch), and the
            app sizes it to the run's budget the same way.
        num_restarts: Starting points of the acquisition's gradient ascent (paper: 10).
        raw_samples: Random points scored to choose those starts (paper: 1024).
        rejected: ``worst`` or ``exclude``: what the GP makes of a rejected design.
        warm_start: Start each GP fit from the previous fit's hyperparameters.
    """

    kernel: str = "default"
    acquisition: str = "qlognei"
    beta: float = 2.0
    n_init: int = initial_design_size(budget=200, batch=2)
    num_restarts: int = 4
    raw_samples: int = 256
    rejected: str = "worst"
    warm_start: bool = True

    def __post_init__(self) -> None:
        super().__post_init__()
        require_choice(self, "kernel", KERNELS)
        require_choice(self, "acquisition", ACQUISITIONS)
        require_choice(self, "rejected", REJECTED_RULES)
        require_positive(self, "beta", "n_init", "num_restarts", "raw_samples")


#: The paper's BO (supplementary): Matern-5/2 with Gamma priors, q-UCB, 10 restarts and
#: 1,024 raw samples, each fit from the priors.
BO_PAPER: dict[str, Any] = {
    "kernel": "matern",
    "acquisition": "qucb",
    "num_restarts": 10,
    "raw_samples": 1024,
    "warm_start": False,
}


@dataclass(frozen=True)
class TuRBOConfig(BOConfig):
    """Settings of TuRBO-1: those of ``bo`` plus the trust region's.

    Attributes:
        length_init: Side of a new region, relative to the cube's side.
        length_min: Side below which the region has collapsed and the method restarts.
        length_max: The largest side.
        success_tolerance: Improving batches in a row that double the side.
        failure_tolerance: Batches in a row without improvement that halve the side.
    """

    length_init: float = 0.8
    length_min: float = 0.5**5
    length_max: float = 1.6
    success_tolerance: int = 3
    failure_tolerance: int = 3

    def __post_init__(self) -> None:
        super().__post_init__()
        if not 0.0 < self.length_min < self.length_init <= self.length_max:
            raise ValueError(
                "TuRBOConfig needs 0 < length_min < length_init <= length_max, got "
                f"{self.length_min}, {self.length_init}, {self.length_max}"
            )
        if self.success_tolerance < 1 or self.failure_tolerance < 1:
            raise ValueError("TuRBOConfig.success_tolerance and failure_tolerance must be >= 1")


@dataclass(frozen=True)
class LABOConfig(TuRBOConfig):
    """Settings of LABO: those of ``bo`` (for the latent GP), the latent trust region's
    (as ``turbo``'s) and the networks'. Defaults: the best variant measured; the paper's
    values are ``LABO_PAPER``.

    Attributes:
        trust_region: Propose in a TuRBO box around the best design's latent instead of
            the whole latent cube; a collapsed box is reset around the same best design
            (or restarted, with ``restart``).
        anchored: In the trust region, shift the decoded proposals by the best design's
            round-trip error (``best - decoder(encoder(best))``), so that the region's
            centre decodes to the best design itself, not to a worse design near it.
        latent_dim: Dimension of the latent space (paper: 32).
        pretrain_samples: Uniform designs in the pretraining set (N_pre; the paper does not
            give it).
        pretrain_steps: Adam steps of pretraining (paper: 100,000).
        train_steps: Adam steps per BO iteration, alternating labeled and pretraining
            mini-batches (paper: 2,000).
        batch_size: Rows per mini-batch (paper: 32).
        lr: Adam's learning rate (paper: 1e-4).
        kl_weight: Weight of the KL term; 1 is the paper's loss.
        cache: Whether to read and write the pretrained networks in ``cache_dir``.
        cache_dir: Folder of the cache; None for ``default_cache_dir()``.
        log_every: Steps between two loss records sent to a logger.
        rank_weight_k: Weighted retraining (Tripp et al. 2020): told designs are drawn
            for training with probability proportional to ``1 / (k N + rank)`` (rank 0 the
            best of N, rejected designs last); None draws them uniformly.
        metric_weight: Weight of a triplet term that makes the told designs' latent
            distances rank like their score differences (Grosnit et al. 2021); 0: none.
        surrogate: ``latent`` (the GP models the score over latents) or ``raw`` (over
            designs; the acquisition picks among ``candidates`` decoded latents of the
            region, so the GP's inputs never move when the networks retrain).
        candidates: Decoded latents scored by the acquisition per proposal (``raw``).
        design_share: With ``raw``: the share of the ``candidates`` drawn around the best
            design in the design space (about 20 of its coordinates redrawn in the
            region's box, sides scaled by the GP's lengthscales, as ``turbo``'s) instead of
            decoded from latents; 0: all decoded, 1: none.
        shortlist: With ``raw``: the batch acquisition scores only the ``shortlist``
            candidates of highest analytic expected improvement (one posterior over all of
            them); 0 lets it score every candidate.
        restart: When the latent box collapses, restart as ``turbo`` does: a new uniform
            initial design and a GP on the designs told since (the networks keep
            training on every told design); False resets the box around the same best.
    """

    trust_region: bool = True
    anchored: bool = True
    latent_dim: int = 32
    pretrain_samples: int = 2_000
    pretrain_steps: int = 2_000
    train_steps: int = 200
    batch_size: int = 32
    lr: float = 1e-3
    kl_weight: float = 1e-4
    cache: bool = True
    cache_dir: str | None = None
    log_every: int = 50
    rank_weight_k: float | None = None
    metric_weight: float = 0.0
    surrogate: str = "latent"
    candidates: int = 2048
    design_share: float = 0.0
    shortlist: int = 0
    restart: bool = False

    def __post_init__(self) -> None:
        super().__post_init__()
        require_positive(self, "latent_dim", "pretrain_samples", "batch_size", "lr", "log_every",
                         "candidates")
        require_choice(self, "surrogate", SURROGATES)
        if self.rank_weight_k is not None and self.rank_weight_k <= 0:
            raise ValueError("LABOConfig.rank_weight_k must be > 0 or None")
        if self.metric_weight < 0:
            raise ValueError("LABOConfig.metric_weight must be >= 0")
        if not 0.0 <= self.design_share <= 1.0:
            raise ValueError("LABOConfig.design_share must be in [0, 1] (the share of the "
                             "candidates drawn in the design space)")
        if self.shortlist < 0:
            raise ValueError("LABOConfig.shortlist must be >= 0 (0: no shortlist)")
        if self.restart and not self.trust_region:
            raise ValueError("LABOConfig.restart needs trust_region=true (the whole latent "
                             "cube has no region to restart)")
        if self.pretrain_steps < 0 or self.train_steps < 0:
            raise ValueError("LABOConfig.pretrain_steps and train_steps must be >= 0")
        if self.kl_weight < 0:
            raise ValueError("LABOConfig.kl_weight must be >= 0")


#: LABO's options added after runs were recorded, with the values that compute what a
#: state or a config without them did (``LABOOptimizer.load_state_dict`` and the record
#: digests, ``codesign.results.record.LATER_KEYS``, fill them in).
LABO_ADDED: dict[str, Any] = {
    "rank_weight_k": None, "metric_weight": 0.0, "surrogate": "latent", "candidates": 2048,
    "design_share": 0.0, "shortlist": 0, "restart": False,
}


#: The supplementary's LABO: its schedules, learning rate and plain KL, the paper's GP and
#: q-UCB (``BO_PAPER``) on the whole latent cube.
LABO_PAPER: dict[str, Any] = {
    **BO_PAPER,
    "trust_region": False,
    "anchored": False,
    "pretrain_samples": 10_000,
    "pretrain_steps": 100_000,
    "train_steps": 2_000,
    "lr": 1e-4,
    "kl_weight": 1.0,
}


#: Optuna samplers ``method=tpe`` runs (``TPEConfig.sampler``): ``tpe`` (TPESampler),
#: ``gp`` (GPSampler), ``qmc`` (QMCSampler, scrambled Sobol) and ``random`` (RandomSampler).
OPTUNA_SAMPLERS = ("tpe", "gp", "qmc", "random")


@dataclass(frozen=True)
class TPEConfig(Config):
    """Settings of ``tpe``: an Optuna sampler behind the ask/tell interface.

    Attributes:
        sampler: One of ``OPTUNA_SAMPLERS``.
        n_init: Random designs before the model (the sampler's ``n_startup_trials``;
            ``tpe`` and ``gp`` only); sized like BO's by the app.
        multivariate: TPE models the joint density (Optuna's ``multivariate=True``)
            instead of one density per coordinate.
        constant_liar: TPE counts asked, untold designs as bad ones so that a batch's
            designs spread.
        n_ei_candidates: Designs TPE draws from its good density to pick each ask from.
        rejected: ``worst`` (told as the worst score told so far) or ``exclude`` (told as
            a failed trial, which the samplers ignore).
    """

    sampler: str = "tpe"
    n_init: int = initial_design_size(budget=200, batch=2)
    multivariate: bool = True
    constant_liar: bool = True
    n_ei_candidates: int = 24
    rejected: str = "worst"

    def __post_init__(self) -> None:
        super().__post_init__()
        require_choice(self, "sampler", OPTUNA_SAMPLERS)
        require_choice(self, "rejected", REJECTED_RULES)
        require_positive(self, "n_init", "n_ei_candidates")


@dataclass(frozen=True)
class NGOptConfig(Config):
    """Settings of ``ngopt``: a Nevergrad optimizer behind the ask/tell interface.

    Attributes:
        optimizer: A name of ``nevergrad.optimizers.registry`` (``NGOpt``, the
            meta-optimizer that picks an algorithm from the dimension, budget and workers;
            ``CMA``, ``TwoPointsDE``, ``PSO``, ...).
        budget: Evaluations the optimizer plans for (NGOpt needs it); the app sets the run's.
        num_workers: Designs evaluated at once; the app sets the run's batch.
        sigma: The parametrization's step (``ng.p.Array.set_mutation(sigma=...)``), in
            units of the cube's side; None keeps Nevergrad's 1/6, which its CMA-ES scales
            by 0.15 in a bounded space of 18 or more dimensions (a first population of
            spread 0.025 around the centre). 0.5 (spread 0.075) did best measured.
        rejected: ``worst`` (told as the worst score told so far) or ``exclude`` (never
            told to Nevergrad).
    """

    optimizer: str = "NGOpt"
    budget: int = 200
    num_workers: int = 2
    sigma: float | None = 0.5
    rejected: str = "worst"

    def __post_init__(self) -> None:
        super().__post_init__()
        require_choice(self, "rejected", REJECTED_RULES)
        require_positive(self, "budget", "num_workers")
        if self.sigma is not None and self.sigma <= 0:
            raise ValueError("NGOptConfig.sigma must be > 0 or None")
        if not self.optimizer:
            raise ValueError("NGOptConfig.optimizer must name a Nevergrad optimizer")


@dataclass(frozen=True)
class StructuredConfig(Config):
    """Settings of ``structured`` (``codesign.optim.structured``).

    Attributes:
        n_init: Random feasible designs before the first fit (the app sets it as ``bo``'s).
        kernel: The blocks' GP kernel, one of ``KERNELS``.
        n_candidates: Designs around the region's centre per proposal.
        perturbed: Expected number of live coordinates a candidate moves.
        restart_candidates: Random feasible designs a restart chooses its centre among.
        length_init: Side of a new region, relative to the cube's side (as ``turbo``'s).
        length_min: Side below which the region has collapsed and the method restarts.
        length_max: The largest side.
        success_tolerance: Improving batches in a row that double the side.
        failure_tolerance: Batches in a row without improvement that halve the side.
        warm_start: Start each block's GP fit from its previous fit's hyperparameters.
    """

    n_init: int = initial_design_size(budget=200, batch=2)
    kernel: str = "default"
    n_candidates: int = 1000
    perturbed: int = 20
    restart_candidates: int = 2000
    length_init: float = 0.8
    length_min: float = 0.5**5
    length_max: float = 1.6
    success_tolerance: int = 3
    failure_tolerance: int = 3
    warm_start: bool = True

    def __post_init__(self) -> None:
        super().__post_init__()
        require_choice(self, "kernel", KERNELS)
        require_positive(self, "n_init", "n_candidates", "perturbed", "restart_candidates",
                         "success_tolerance", "failure_tolerance")
        if not 0.0 < self.length_min < self.length_init <= self.length_max:
            raise ValueError(
                "StructuredConfig needs 0 < length_min < length_init <= length_max, got "
                f"{self.length_min}, {self.length_init}, {self.length_max}"
            )
