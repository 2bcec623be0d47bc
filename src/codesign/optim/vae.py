"""LABO's representation module (encoder, decoder, predictor) as a Lightning module.

Networks (paper, supplementary "Training Details"), ReLU between linear layers:

- encoder ``dim -> 100 -> 100 -> 100 -> 2 * latent_dim``, split into ``(mu, log_sigma)``;
- decoder ``latent_dim -> 100 -> 100 -> dim`` with a sigmoid, so designs lie in (0, 1);
- predictor ``latent_dim -> 100 -> 100 -> n_tasks`` with a sigmoid, added once the
  number of tasks is known (from the first labels).

Loss of one batch (Eq. rep-loss; Eq. loss-pretrain is the same without labels), with
``z = mu + sigma * eps``, ``f = sigmoid(z)``, ``theta_hat = decoder(f)``,
``p_hat = predictor(f)``::

    L = ||theta - theta_hat||^2 / dim            (mean over the batch)
      + BCE(p_hat, p)                            (mean over tasks and labeled rows)
      + kl_weight * KL(N(mu, sigma) || N(0, I))  (sum over latents, mean over the batch)

The paper writes the KL the other way round, ``KL(N(0, I) || N(mu, sigma))``; this uses
the usual VAE direction. ``kl_weight = 1`` is the paper's loss.

Options beyond the paper (off by default): a source's rows can be drawn with given
probabilities (``Source.weights``: weighted retraining, Tripp et al. 2020), and with
``metric_weight > 0`` a batch of scored rows (``Source.scores``) adds a triplet term that
makes latent distances rank like score differences (metric learning, Grosnit et al. 2021)::

    + metric_weight * mean over triplets (a, p, n) with |y_a - y_p| < |y_a - y_n| of
      softplus((||f_a - f_p|| - ||f_a - f_n||) / sqrt(latent_dim) / METRIC_TEMPERATURE)

on the deterministic latents ``f = sigmoid(mu)`` the GP sees (rejected rows left out).

Training is Lightning's: ``training_step`` returns the loss of one mini-batch and Lightning
takes the Adam step ``configure_optimizers`` returns; the loss terms go through
``self.log`` to the Trainer's logger (every ``log_every`` steps, at the module's
cumulative step count) and their means over a phase come back from the Trainer's
``callback_metrics``. One ``Trainer.fit`` per phase (pretraining, or one BO iteration);
the Adam instance lives on the module so that its moments persist across phases.
Mini-batches are drawn in turn from a list of sources (pretraining data only, or labeled
data and pretraining data alternately) by a generator seeded per phase.
"""

from __future__ import annotations

import logging
import warnings
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

import pytorch_lightning as pl
import torch
from pytorch_lightning.loggers import Logger
from pytorch_lightning.utilities.warnings import PossibleUserWarning
from torch import Tensor, nn
from torch.utils.data import DataLoader, IterableDataset

__all__ = ["HIDDEN", "METRIC_TEMPERATURE", "PhaseLogger", "RepresentationModel", "Source",
           "train"]

#: Width of every hidden layer (paper: 100).
HIDDEN = 100
#: Scale of the latent-distance gaps in the metric term (latent distances per coordinate
#: lie around 0.1 to 0.3): a gap of this size costs about a third of the term's ln 2.
METRIC_TEMPERATURE = 0.05
_LIGHTNING_LOGGERS = ("pytorch_lightning", "lightning.pytorch", "lightning_fabric")


def _mlp(widths: Sequence[int]) -> nn.Sequential:
    """Linear layers of the given widths with ReLU between them (not after the last)."""
    layers: list[nn.Module] = []
    for i, (a, b) in enumerate(zip(widths[:-1], widths[1:], strict=True)):
        if i:
            layers.append(nn.ReLU())
        layers.append(nn.Linear(a, b))
    return nn.Sequential(*layers)


@dataclass(frozen=True)
class Source:
    """Training data that mini-batches are drawn from (uniformly, with replacement).

    Attributes:
        name: Prefix of its losses in ``last_losses`` and in the logger ("pre", "rep").
        theta: Designs, shape (N, dim), float32.
        labels: 0/1 labels, shape (N, n_tasks), float32, or None (no prediction loss).
        mask: 1 for rows whose labels count, shape (N,), float32, or None.
        weights: Probabilities of drawing each row, shape (N,), or None for uniform.
        scores: Scores of the rows, shape (N,), float32, NaN for rejected ones, or None
            (no metric term).
    """

    name: str
    theta: Tensor
    labels: Tensor | None = None
    mask: Tensor | None = None
    weights: Tensor | None = None
    scores: Tensor | None = None


class _Batches(IterableDataset):
    """``steps`` mini-batches drawn from the sources in turn."""

    def __init__(self, sources: Sequence[Source], steps: int, batch_size: int, seed: int):
        self.sources, self.steps, self.batch_size, self.seed = sources, steps, batch_size, seed

    def __iter__(self) -> Iterator[dict[str, Any]]:
        generator = torch.Generator().manual_seed(self.seed)
        for step in range(self.steps):
            source = self.sources[step % len(self.sources)]
            if source.weights is None:
                idx = torch.randint(len(source.theta), (self.batch_size,), generator=generator)
            else:
                idx = torch.multinomial(source.weights, self.batch_size, replacement=True,
                                        generator=generator)
            batch: dict[str, Any] = {"source": source.name, "theta": source.theta[idx]}
            if source.labels is not None and source.mask is not None:
                batch["labels"], batch["mask"] = source.labels[idx], source.mask[idx]
            if source.scores is not None:
                batch["scores"] = source.scores[idx]
            yield batch


class PhaseLogger(Logger):
    """A logger that forwards to another and leaves it open when a phase ends.

    Lightning finalizes the Trainer's logger after every ``fit`` (an ``MLFlowLogger``
    then marks its run finished); LABO fits once per BO iteration, so ``train`` hands the
    Trainer this wrapper, whose ``finalize`` only saves.
    """

    def __init__(self, inner: Logger) -> None:
        super().__init__()
        self.inner = inner

    @property
    def name(self) -> str | None:
        return self.inner.name

    @property
    def version(self) -> int | str | None:
        return self.inner.version

    def log_metrics(self, metrics: dict[str, float], step: int | None = None) -> None:
        self.inner.log_metrics(metrics, step)

    def log_hyperparams(self, params: Any, *args: Any, **kwargs: Any) -> None:
        """Hyperparameters are the caller's to log (LABO's config)."""

    def finalize(self, status: str) -> None:
        self.inner.save()


class RepresentationModel(pl.LightningModule):
    """Encoder, decoder and (once ``add_predictor`` ran) predictor, trained by Adam.

    The Adam instance lives on the module so that its moments persist across the
    ``Trainer.fit`` of successive phases (and in the state dict).

    Args:
        dim: Dimension of the designs.
        latent_dim: Dimension of the latent space.
        lr: Adam's learning rate.
        kl_weight: Weight of the KL term (1 is the paper's loss).
        log_every: Steps between two writes to the Trainer's logger.
        metric_weight: Weight of the metric term on scored batches (0: none).

    Attributes:
        total_steps: Adam steps taken over all phases (the step of the logged losses).
    """

    def __init__(
        self, dim: int, latent_dim: int, lr: float, kl_weight: float, log_every: int = 50,
        metric_weight: float = 0.0,
    ) -> None:
        super().__init__()
        self.dim, self.latent_dim, self.kl_weight, self.log_every = (
            dim,
            latent_dim,
            kl_weight,
            log_every,
        )
        self.metric_weight = metric_weight
        self.encoder = _mlp([dim, HIDDEN, HIDDEN, HIDDEN, 2 * latent_dim])
        self.decoder = nn.Sequential(_mlp([latent_dim, HIDDEN, HIDDEN, dim]), nn.Sigmoid())
        self.predictor: nn.Sequential | None = None
        self.adam = torch.optim.Adam(self.parameters(), lr=lr, fused=True)
        self.total_steps = 0

    def add_predictor(self, n_tasks: int) -> None:
        """Create the predictor ``latent_dim -> 100 -> 100 -> n_tasks`` (sigmoid) and give
        its parameters to Adam. Its initial weights come from the global torch generator."""
        self.predictor = nn.Sequential(
            _mlp([self.latent_dim, HIDDEN, HIDDEN, n_tasks]), nn.Sigmoid()
        )
        self.adam.add_param_group({"params": list(self.predictor.parameters())})

    def encode(self, theta: Tensor) -> tuple[Tensor, Tensor]:
        """Encode designs.

        Args:
            theta: Designs, shape (n, dim).

        Returns:
            ``(mu, log_sigma)``, each of shape (n, latent_dim).
        """
        mu, log_sigma = self.encoder(theta).chunk(2, dim=-1)
        return mu, log_sigma

    def latents(self, theta: Tensor) -> Tensor:
        """Deterministic latents ``f = sigmoid(mu)``, shape (n, latent_dim), for the GP."""
        return torch.sigmoid(self.encode(theta)[0])

    def decode(self, f: Tensor) -> Tensor:
        """Designs ``decoder(f)``, shape (n, dim), in (0, 1), of latents (n, latent_dim)."""
        return self.decoder(f)

    def predict(self, f: Tensor) -> Tensor:
        """Success probabilities, shape (n, n_tasks), of latents (n, latent_dim)."""
        if self.predictor is None:
            raise RuntimeError("the predictor is made when the first labels are told")
        return self.predictor(f)

    def losses(
        self, theta: Tensor, labels: Tensor | None = None, mask: Tensor | None = None,
        scores: Tensor | None = None,
    ) -> dict[str, Tensor]:
        """The loss terms of one batch (see the module docstring); samples ``eps``.

        Args:
            theta: Designs, shape (B, dim).
            labels: 0/1 labels, shape (B, n_tasks), or None.
            mask: Which rows' labels count, shape (B,), or None.
            scores: Scores, shape (B,), NaN for rejected rows, or None.

        Returns:
            Scalars ``recon``, ``kl``, ``bce`` (present only with labels), ``metric``
            (only with scores and ``metric_weight > 0``) and ``loss``.
        """
        mu, log_sigma = self.encode(theta)
        f = torch.sigmoid(mu + log_sigma.exp() * torch.randn_like(mu))
        recon = (theta - self.decode(f)).pow(2).mean()
        kl = 0.5 * (mu.pow(2) + (2 * log_sigma).exp() - 1 - 2 * log_sigma).sum(-1).mean()
        out = {"recon": recon, "kl": kl, "loss": recon + self.kl_weight * kl}
        if labels is not None and mask is not None and self.predictor is not None:
            bce = nn.functional.binary_cross_entropy(self.predict(f), labels, reduction="none")
            out["bce"] = (bce.mean(-1) * mask).sum() / mask.sum().clamp(min=1.0)
            out["loss"] = out["loss"] + out["bce"]
        if scores is not None and self.metric_weight > 0:
            out["metric"] = self.metric_loss(torch.sigmoid(mu), scores)
            out["loss"] = out["loss"] + self.metric_weight * out["metric"]
        return out

    @staticmethod
    def metric_loss(f: Tensor, scores: Tensor) -> Tensor:
        """The triplet term (module docstring) of latents (B, k) and scores (B,); 0 when
        no triplet has distinct score gaps among the rows with a finite score."""
        keep = torch.isfinite(scores)
        f, y = f[keep], scores[keep]
        dist = torch.cdist(f, f) / f.shape[-1] ** 0.5
        gap = (y[:, None] - y[None, :]).abs()
        # triplet (a, p, n): p nearer to a in score than n
        valid = gap[:, :, None] < gap[:, None, :]
        margin = (dist[:, :, None] - dist[:, None, :]) / METRIC_TEMPERATURE
        terms = nn.functional.softplus(margin)[valid]
        return terms.mean() if len(terms) else f.sum() * 0.0

    def training_step(self, batch: dict[str, Any], batch_idx: int) -> Tensor:
        """The loss of one mini-batch; its terms go to ``self.log`` as ``source/term``."""
        terms = self.losses(batch["theta"], batch.get("labels"), batch.get("mask"),
                            batch.get("scores"))
        size = len(batch["theta"])
        for key, value in terms.items():
            self.log(f"{batch['source']}/{key}", value.detach(), on_step=True, on_epoch=True,
                     batch_size=size)
        self.total_steps += 1
        self.log("step", float(self.total_steps), on_step=True, on_epoch=False)
        return terms["loss"]

    def configure_optimizers(self) -> torch.optim.Optimizer:
        """The module's one Adam, so that its moments carry over from phase to phase."""
        return self.adam


@contextmanager
def _quiet_lightning() -> Iterator[None]:
    """Silence Lightning's info logs and dataloader hints; restore torch's determinism flag,
    which ``Trainer(deterministic=True)`` sets process-wide."""
    loggers = [logging.getLogger(name) for name in _LIGHTNING_LOGGERS]
    levels = [lg.level for lg in loggers]
    deterministic = torch.are_deterministic_algorithms_enabled()
    for lg in loggers:
        lg.setLevel(logging.WARNING)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", PossibleUserWarning)
            warnings.filterwarnings("ignore", ".*treespec, LeafSpec", FutureWarning)
            yield
    finally:
        for lg, level in zip(loggers, levels, strict=True):
            lg.setLevel(level)
        torch.use_deterministic_algorithms(deterministic)


def train(
    model: RepresentationModel,
    sources: Sequence[Source],
    steps: int,
    batch_size: int,
    seed: int,
    logger: Logger | None = None,
) -> dict[str, float]:
    """One training phase: ``steps`` Adam steps, mini-batches from ``sources`` in turn.

    Args:
        model: The module to train (in place).
        sources: Data to draw from; step ``j`` uses ``sources[j % len(sources)]``.
        steps: Number of optimizer steps.
        batch_size: Rows per mini-batch.
        seed: Seed of the mini-batch indices and of the reparameterization noise.
        logger: A Lightning logger for the Trainer (wrapped in ``PhaseLogger``, so it stays
            open): every ``model.log_every`` steps it receives the loss terms, at the
            module's cumulative step count; or None.

    Returns:
        The mean loss terms of the phase, keyed ``source/term``.
    """
    loader = DataLoader(_Batches(sources, steps, batch_size, seed), batch_size=None)
    with _quiet_lightning(), torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        trainer = pl.Trainer(
            max_epochs=1,
            accelerator="cpu",
            devices=1,
            logger=PhaseLogger(logger) if logger is not None else False,
            log_every_n_steps=model.log_every,
            enable_checkpointing=False,
            enable_progress_bar=False,
            enable_model_summary=False,
            deterministic=True,
            num_sanity_val_steps=0,
        )
        trainer.fit(model, loader)
    model.eval()
    return {
        key.removesuffix("_epoch"): float(value)
        for key, value in sorted(trainer.callback_metrics.items())
        if key.endswith("_epoch")
    }
