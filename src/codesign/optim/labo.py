"""LABO: Bayesian optimization in a learned latent space (Pan et al. 2021, Algorithm 1).

A VAE with a success predictor (``codesign.optim.vae``) maps designs ``theta`` in
``[0, 1]^dim`` to latents ``f = sigmoid(z)`` in ``[0, 1]^latent_dim``; the GP and q-UCB
of ``bo`` run on ``f`` and a proposal is ``decoder(f)``.

Schedule:

1. The first ``n_init`` designs are uniform random in the design space (as for ``bo``);
   no network is needed for them.
2. At the first GP proposal the networks are pretrained for ``pretrain_steps`` on
   ``pretrain_samples`` uniform designs with L_pre, or loaded from the on-disk cache
   (keyed by every setting that shapes the pretrained weights, seed included).
3. Before each GP fit, if designs were told since the last training: ``train_steps``
   Adam steps that alternate one mini-batch of the told designs with L_rep and one of the
   pretraining data with L_pre (paper: 2,000 steps, 1,000 of each; Algorithm 1 sums the
   two gradients, the supplement counts them as separate steps; alternating does the
   latter). Told designs without labels, and rejected ones, count in the reconstruction
   and KL terms only. The predictor is created when the first labels have been told.
4. Re-encode *every* told design with the current encoder (``f = sigmoid(mu)``, no
   sampling) so that the GP's inputs agree with the latent space it proposes in, fit the
   GP and maximize the acquisition over ``[0, 1]^latent_dim``, or (``trust_region``,
   the default) over a TuRBO box around the best design's latent; decode. With
   ``anchored`` (the default) the decoded proposals are shifted by the best design's
   round-trip error, ``best - decoder(encoder(best))``, so the box's centre is the best
   design itself (docs/optimizers.md, "the local optimum").

Variants (options, off by default; docs/labo.md measures them): ``rank_weight_k``
(weighted retraining, Tripp et al. 2020), ``metric_weight`` (a metric-learning term,
Grosnit et al. 2021), ``surrogate="raw"`` (the GP models the score over the designs
themselves and the acquisition chooses among decoded latents of the region, with
``design_share`` also among perturbations of the best design in the design space, and
with ``shortlist`` among the few of them of highest analytic EI) and ``restart`` (a
collapsed latent box restarts from new uniform designs, as ``turbo``'s).

By composition: ``LatentSpace`` is an input space (``codesign.optim.space``) that owns
the networks, their pretraining, training and state; LABO is ``bo`` over it.

Defaults (``LABOConfig()``, ``method=labo``) are the variant that works best here (short
schedules, KL weight 1e-4, BoTorch's current GP, qLogNEI in a latent trust region);
``LABO_PAPER`` (``method=labo_paper``) is the supplementary's (docs/optimizers.md).

Rejected designs follow ``rejected`` as in ``bo``. The pretraining data are drawn from the
seed, so the state dict stores the seed rather than the array.
"""

from __future__ import annotations

import copy
import io
import logging
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
from botorch.optim import optimize_acqf_discrete
from pytorch_lightning.loggers import Logger

from codesign import cache
from codesign.optim.base import History
from codesign.optim.bo import BOOptimizer, lengthscales
from codesign.optim.configs import LABO_ADDED, LABO_PAPER, LABOConfig
from codesign.optim.gp import (
    _perturbed,
    acquisition_function,
    expected_improvement_shortlist,
    fit_gp,
    gp_targets,
    hyperparameters,
    seeded_torch,
)
from codesign.optim.space import TrustRegion
from codesign.optim.vae import HIDDEN, RepresentationModel, Source, train

__all__ = ["LABOConfig", "LABOOptimizer", "LABO_PAPER", "LatentSpace", "default_cache_dir",
           "rank_weights"]

log = logging.getLogger(__name__)
_CACHE_KEYS = frozenset({"encoder", "decoder", "adam", "total_steps", "losses"})
#: Bumped whenever the networks, the loss or the pretraining recipe change.
_CACHE_VERSION = 3  # 3: the file starts with its content's digest (cache.write_verified)
_STREAMS = {"init": 0, "pretrain_data": 1, "pretrain": 2, "predictor": 3}


def default_cache_dir() -> Path:
    """``$CODESIGN_CACHE/labo`` if that variable is set, else ``~/.cache/codesign/labo``."""
    return cache.cache_dir("labo")


class LatentSpace:
    """LABO's learned input space: designs -> ``sigmoid(mu(theta))`` in [0, 1]^latent_dim.

    Owns the representation module, its pretraining (or the cache), its training on the
    told designs before each GP fit, and its state.

    Args:
        dim: Dimension of the design space.
        seed: Seed of the networks' initialization, the pretraining data and pretraining.
        config: LABO's settings (the network fields).
        logger: Optional Lightning logger (e.g. ``MLFlowLogger``) that receives the losses.

    Attributes:
        model: The representation module.
        last_losses: Mean loss terms of the last training phase, keyed ``source/term``
            (``pre/...`` on pretraining data, ``rep/...`` on told designs).
        pretrained_from_cache: Whether pretraining was read from the cache (None before).
    """

    def __init__(self, dim: int, seed: int, config: LABOConfig, logger: Logger | None = None):
        self.design_dim, self.seed, self.config, self.logger = dim, seed, config, logger
        self.dim = config.latent_dim
        with seeded_torch(self._stream("init")):
            self.model = RepresentationModel(
                dim, config.latent_dim, config.lr, config.kl_weight, config.log_every,
                config.metric_weight,
            )
        self.model.eval()
        self.last_losses: dict[str, float] = {}
        self.pretrained_from_cache: bool | None = None
        self._pretrained = False
        self._trained_on = 0
        self._pretrain_theta: torch.Tensor | None = None

    def _stream(self, name: str) -> int:
        """A seed for one purpose, independent of the others and of the ask sequence."""
        return int(np.random.SeedSequence([self.seed, _STREAMS[name]]).generate_state(1)[0])

    @property
    def cache_path(self) -> Path:
        """The cache file of this space's pretrained networks."""
        cfg = self.config
        key = {
            "version": _CACHE_VERSION,
            "torch": torch.__version__,
            "dim": self.design_dim,
            "hidden": HIDDEN,
            "seed": self.seed,
            "latent_dim": cfg.latent_dim,
            "pretrain_samples": cfg.pretrain_samples,
            "pretrain_steps": cfg.pretrain_steps,
            "batch_size": cfg.batch_size,
            "lr": cfg.lr,
            "kl_weight": cfg.kl_weight,
        }
        digest = cache.key_digest(key)
        folder = Path(cfg.cache_dir) if cfg.cache_dir is not None else default_cache_dir()
        return folder / f"vae-{digest}.pt"

    @property
    def pretrain_theta(self) -> torch.Tensor:
        """The pretraining designs, shape (pretrain_samples, dim), float32, from the seed."""
        if self._pretrain_theta is None:
            rng = np.random.default_rng(self._stream("pretrain_data"))
            self._pretrain_theta = torch.from_numpy(
                rng.random((self.config.pretrain_samples, self.design_dim), dtype=np.float32)
            )
        return self._pretrain_theta

    def pretrain(self) -> None:
        """Pretrain the encoder and decoder with L_pre, or load them from the cache."""
        cfg = self.config
        path = self.cache_path
        cached = self._read_cache(path) if cfg.cache else None
        if cached is not None:
            self.model.encoder.load_state_dict(cached["encoder"])
            self.model.decoder.load_state_dict(cached["decoder"])
            self.model.adam.load_state_dict(cached["adam"])
            self.model.total_steps = cached["total_steps"]
            self.last_losses = cached["losses"]
            self.pretrained_from_cache = True
        else:
            if cfg.pretrain_steps:
                self.last_losses = train(
                    self.model,
                    [Source("pre", self.pretrain_theta)],
                    cfg.pretrain_steps,
                    cfg.batch_size,
                    self._stream("pretrain"),
                    self.logger,
                )
            self.pretrained_from_cache = False
            if cfg.cache:
                self._write_cache(path)
        self._pretrained = True

    @staticmethod
    def _read_cache(path: Path) -> dict[str, Any] | None:
        """The cached pretraining at ``path``; None when there is none, or when it fails
        its digest or does not load (then it is deleted, with a warning, to be rebuilt).
        Temporary files of killed writers beside it are removed."""
        cache.remove_stale(path.parent, ".vae-*.tmp")
        if not path.exists():
            return None
        try:
            payload = cache.read_verified(path)
            cached = torch.load(io.BytesIO(payload), weights_only=True)
            if not isinstance(cached, dict) or not _CACHE_KEYS <= cached.keys():
                raise cache.CorruptEntry(f"it lacks {sorted(_CACHE_KEYS)}")
        except Exception as err:  # torch.load raises many types on a damaged file
            log.warning("LABO pretraining cache %s is unusable (%s); pretraining again",
                        path, err)
            path.unlink(missing_ok=True)
            return None
        return cached

    def _write_cache(self, path: Path) -> None:
        """Save the pretrained networks atomically (concurrent runs may race)."""
        payload = {
            "encoder": self.model.encoder.state_dict(),
            "decoder": self.model.decoder.state_dict(),
            "adam": self.model.adam.state_dict(),
            "total_steps": self.model.total_steps,
            "losses": self.last_losses,
        }
        buffer = io.BytesIO()
        torch.save(payload, buffer)
        cache.write_verified(path, buffer.getvalue())

    def _told_source(self, history: History) -> Source:
        """The told designs as training data; labels count for simulated, labeled rows;
        with ``rank_weight_k`` rows are drawn by rank, with ``metric_weight`` they carry
        their scores."""
        cfg = self.config
        theta = torch.as_tensor(history.X, dtype=torch.float32)
        weights = scores = None
        if cfg.rank_weight_k is not None:
            weights = torch.as_tensor(rank_weights(history.scores, cfg.rank_weight_k))
        if cfg.metric_weight > 0:
            scores = torch.as_tensor(history.scores, dtype=torch.float32)
        if history.labels is None:
            return Source("rep", theta, weights=weights, scores=scores)
        labels = history.labels
        mask = ~np.isnan(history.scores) & ~np.isnan(labels).any(axis=1)
        return Source(
            "rep",
            theta,
            torch.as_tensor(np.nan_to_num(labels), dtype=torch.float32),
            torch.as_tensor(mask, dtype=torch.float32),
            weights,
            scores,
        )

    def fit(self, history: History, seed: int) -> None:
        """Pretrain once; then train on the told designs if any arrived since last time."""
        cfg = self.config
        if not self._pretrained:
            self.pretrain()
        if history.n_tasks is not None and self.model.predictor is None:
            with seeded_torch(self._stream("predictor")):
                self.model.add_predictor(history.n_tasks)
        if len(history) > self._trained_on and cfg.train_steps:
            sources = [self._told_source(history), Source("pre", self.pretrain_theta)]
            self.last_losses = train(
                self.model, sources, cfg.train_steps, cfg.batch_size, seed, self.logger
            )
        self._trained_on = len(history)

    @torch.no_grad()
    def encode(self, X: np.ndarray) -> np.ndarray:
        """Latents ``sigmoid(mu(theta))``, shape (m, latent_dim), of designs (m, dim)."""
        return self.model.latents(torch.as_tensor(X, dtype=torch.float32)).double().numpy()

    @torch.no_grad()
    def decode(self, Z: np.ndarray, anchor: tuple[np.ndarray, np.ndarray] | None = None
               ) -> np.ndarray:
        """Designs ``decoder(f)``, shape (m, dim), of latents (m, latent_dim); with
        ``anchor = (f0, theta0)`` and ``config.anchored``, every design is shifted by
        ``theta0 - decoder(f0)``, so that ``f0`` decodes to ``theta0`` exactly."""
        theta = self.model.decode(torch.as_tensor(Z, dtype=torch.float32)).double()
        if anchor is not None and self.config.anchored:
            f0, theta0 = anchor
            miss = self.model.decode(torch.as_tensor(f0[None], dtype=torch.float32)).double()
            theta = theta + (torch.as_tensor(theta0[None], dtype=torch.float64) - miss)
        return theta.clamp(0.0, 1.0).numpy()

    def state_dict(self) -> dict[str, Any]:
        predictor = self.model.predictor
        return {
            "model": {k: v.clone() for k, v in self.model.state_dict().items()},
            "adam": copy.deepcopy(self.model.adam.state_dict()),
            "n_tasks": None if predictor is None else predictor[0][-1].out_features,
            "total_steps": self.model.total_steps,
            "pretrained": self._pretrained,
            "trained_on": self._trained_on,
            "last_losses": dict(self.last_losses),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if state["n_tasks"] is not None and self.model.predictor is None:
            with seeded_torch(self._stream("predictor")):  # weights are overwritten below
                self.model.add_predictor(state["n_tasks"])
        self.model.load_state_dict(state["model"])
        self.model.adam.load_state_dict(state["adam"])
        self.model.total_steps = state["total_steps"]
        self._pretrained = state["pretrained"]
        self._trained_on = state["trained_on"]
        self.last_losses = dict(state["last_losses"])


def rank_weights(scores: np.ndarray, k: float) -> np.ndarray:
    """Weighted retraining's sampling probabilities (Tripp et al. 2020), shape (N,):
    ``1 / (k N + rank)`` normalized, rank 0 the best score, NaN (rejected) ranked last."""
    order = np.argsort(-np.where(np.isnan(scores), -np.inf, scores), kind="stable")
    rank = np.empty(len(scores))
    rank[order] = np.arange(len(scores))
    w = 1.0 / (k * len(scores) + rank)
    return w / w.sum()


class LABOOptimizer(BOOptimizer):
    """``bo`` over a ``LatentSpace`` (see the module docstring).

    Args:
        dim: Dimension of the design space.
        seed: Seed of the networks' initialization, the pretraining data and every
            training phase, fit and acquisition.
        config: Settings.
        logger: Optional Lightning logger (e.g. ``MLFlowLogger``) that receives the losses.
    """

    name = "labo"
    config_class = LABOConfig
    runtime_fields = ("cache", "cache_dir", "log_every")

    def __init__(
        self, dim: int, seed: int, config: LABOConfig | None = None, logger: Logger | None = None
    ) -> None:
        config = config or LABOConfig()
        region = TrustRegion.from_config(config) if config.trust_region else None
        super().__init__(dim, seed, config, LatentSpace(dim, seed, config, logger), region,
                         restart=config.restart)

    @classmethod
    def from_options(cls, dim: int, seed: int, options: dict[str, Any]) -> LABOOptimizer:
        """Make LABO from options: config fields, plus ``logger``.

        Raises:
            ValueError: For an unknown option or an invalid value.
        """
        options = dict(options)
        logger = options.pop("logger", None)
        return cls(dim, seed, LABOConfig.from_options(options), logger)  # type: ignore[arg-type]

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Resume from ``state_dict()``; a state written before the ``LABO_ADDED`` options
        existed is read as holding their neutral values."""
        super().load_state_dict({**state, "config": {**LABO_ADDED, **state["config"]}})

    def _propose(self, n: int, seed: int) -> np.ndarray:
        """``bo``'s proposal over the latents, or with ``surrogate="raw"``: train the
        networks, fit the GP on the designs, decode ``candidates`` latents of the region
        around the best design's (anchored, TuRBO's perturbation of the centre) and, for
        ``design_share``, perturb the best design itself in the region's box in the design
        space (TuRBO's candidates); keep the ``shortlist`` of highest analytic EI (if set)
        and pick ``n`` of them by the acquisition, greedily with the pending designs."""
        config: LABOConfig = self.config  # type: ignore[assignment]
        if config.surrogate == "latent":
            return super()._propose(n, seed)
        start = time.perf_counter()
        self.space.fit(self.history, seed)
        prepared = time.perf_counter()
        X, scores = self.history.X[self._since :], self.history.scores[self._since :]
        Xg, y = gp_targets(X, scores, config.rejected)
        self.gp = fit_gp(Xg, y, config.kernel, seed, self._warm if config.warm_start else None)
        self._warm = hyperparameters(self.gp)
        fitted = time.perf_counter()
        best = int(np.nanargmax(scores))
        center = self.space.encode(X[best : best + 1])[0]
        k = len(center)
        box = (np.stack([np.zeros(k), np.ones(k)]) if self.region is None
               else self.region.bounds(center, None))
        direct = round(config.design_share * config.candidates)
        latents = _perturbed(center, box, config.candidates - direct, seed).numpy()
        decoded = (self.space.decode(latents, (center, X[best])) if len(latents)
                   else np.empty((0, self.dim)))
        around = (np.stack([np.zeros(self.dim), np.ones(self.dim)]) if self.region is None
                  else self.region.bounds(X[best], lengthscales(self.gp)))
        designs = _perturbed(X[best], around, direct, seed + 1).numpy()
        choices = torch.as_tensor(np.concatenate([decoded, designs]))
        if config.shortlist:
            choices = expected_improvement_shortlist(self.gp, choices, float(np.max(y)),
                                                     config.shortlist)
        pending = torch.as_tensor(self._pending) if len(self._pending) else None
        with seeded_torch(seed):
            acqf = acquisition_function(self.gp, config.acquisition, config.beta, seed, pending)
            chosen, _ = optimize_acqf_discrete(acqf, q=n, choices=choices, unique=True)
        self.last_timings = {
            "prepare": prepared - start,
            "fit": fitted - prepared,
            "acquisition": time.perf_counter() - fitted,
        }
        return np.clip(chosen.detach().numpy(), 0.0, 1.0)
