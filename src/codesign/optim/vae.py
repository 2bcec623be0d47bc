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

Training is headless on the CPU: one ``Trainer.fit`` per phase; each Lightning batch is a
*chunk* of ``CHUNK`` mini-batches on which ``training_step`` takes that many Adam steps by
manual optimization, which cuts what Lightning's bookkeeping (hooks, loops) adds to a
step of about 2 ms from about 0.5 ms to 0.1 to 0.3 ms (``benchmarks/optimizers.py``).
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

__all__ = ["CHUNK", "HIDDEN", "RepresentationModel", "Source", "train"]

#: Width of every hidden layer (paper: 100).
HIDDEN = 100
#: Optimizer steps per Lightning batch.
CHUNK = 50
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
    """

    name: str
    theta: Tensor
    labels: Tensor | None = None
    mask: Tensor | None = None


class _Chunks(IterableDataset):
    """``steps`` mini-batches, grouped in chunks of ``CHUNK``, from sources in turn."""

    def __init__(self, sources: Sequence[Source], steps: int, batch_size: int, seed: int):
        self.sources, self.steps, self.batch_size, self.seed = sources, steps, batch_size, seed

    def __iter__(self) -> Iterator[list[dict[str, Any]]]:
        generator = torch.Generator().manual_seed(self.seed)
        for start in range(0, self.steps, CHUNK):
            chunk = []
            for step in range(start, min(start + CHUNK, self.steps)):
                source = self.sources[step % len(self.sources)]
                idx = torch.randint(len(source.theta), (self.batch_size,), generator=generator)
                batch: dict[str, Any] = {"source": source.name, "theta": source.theta[idx]}
                if source.labels is not None and source.mask is not None:
                    batch["labels"], batch["mask"] = source.labels[idx], source.mask[idx]
                chunk.append(batch)
            yield chunk


class RepresentationModel(pl.LightningModule):
    """Encoder, decoder and (once ``add_predictor`` ran) predictor, trained by Adam.

    The Adam instance lives on the module so that its moments persist across the
    ``Trainer.fit`` of successive phases (and in the state dict).

    Args:
        dim: Dimension of the designs.
        latent_dim: Dimension of the latent space.
        lr: Adam's learning rate.
        kl_weight: Weight of the KL term (1 is the paper's loss).
        log_every: Steps between two writes to ``metrics_logger``.

    Attributes:
        metrics_logger: The Lightning logger the losses go to during ``train`` (or None).
            It is called directly, not handed to the Trainer, whose end-of-fit
            ``finalize`` would mark an MLflow run as finished after every phase.
    """

    def __init__(
        self, dim: int, latent_dim: int, lr: float, kl_weight: float, log_every: int = 50
    ) -> None:
        super().__init__()
        self.automatic_optimization = False
        self.dim, self.latent_dim, self.kl_weight, self.log_every = (
            dim,
            latent_dim,
            kl_weight,
            log_every,
        )
        self.encoder = _mlp([dim, HIDDEN, HIDDEN, HIDDEN, 2 * latent_dim])
        self.decoder = nn.Sequential(_mlp([latent_dim, HIDDEN, HIDDEN, dim]), nn.Sigmoid())
        self.predictor: nn.Sequential | None = None
        self.adam = torch.optim.Adam(self.parameters(), lr=lr, fused=True)
        self.total_steps = 0
        self.metrics_logger: Logger | None = None
        # loss sums and counts over the phase, and since the last logger write
        self._sums: dict[str, Tensor] = {}
        self._counts: dict[str, int] = {}
        self._window: dict[str, Tensor] = {}
        self._seen: dict[str, int] = {}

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
        self, theta: Tensor, labels: Tensor | None = None, mask: Tensor | None = None
    ) -> dict[str, Tensor]:
        """The loss terms of one batch (see the module docstring); samples ``eps``.

        Args:
            theta: Designs, shape (B, dim).
            labels: 0/1 labels, shape (B, n_tasks), or None.
            mask: Which rows' labels count, shape (B,), or None.

        Returns:
            Scalars ``recon``, ``kl``, ``bce`` (present only with labels) and ``loss``.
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
        return out

    def training_step(self, chunk: list[dict[str, Any]], batch_idx: int) -> None:
        """Take one Adam step per mini-batch of the chunk."""
        optimizer = self.optimizers()
        for batch in chunk:
            terms = self.losses(batch["theta"], batch.get("labels"), batch.get("mask"))
            optimizer.zero_grad()
            self.manual_backward(terms["loss"])
            optimizer.step()
            self.total_steps += 1
            for key, value in terms.items():
                name = f"{batch['source']}/{key}"
                for sums, counts in ((self._sums, self._counts), (self._window, self._seen)):
                    sums[name] = sums.get(name, 0.0) + value.detach()
                    counts[name] = counts.get(name, 0) + 1
            if self.metrics_logger is not None and self.total_steps % self.log_every == 0:
                self.metrics_logger.log_metrics(
                    {f"labo/{k}": float(v) / self._seen[k] for k, v in self._window.items()},
                    step=self.total_steps,
                )
                self._window, self._seen = {}, {}

    def on_train_start(self) -> None:
        self._sums, self._counts, self._window, self._seen = {}, {}, {}, {}

    def phase_losses(self) -> dict[str, float]:
        """Mean of each loss term over the last phase, keyed ``source/term``."""
        return {k: float(v) / self._counts[k] for k, v in sorted(self._sums.items())}

    def configure_optimizers(self) -> torch.optim.Optimizer:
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
        logger: A Lightning logger that receives, every ``model.log_every`` steps, the
            mean loss terms since its last write (at the module's cumulative step count),
            or None.

    Returns:
        The mean loss terms of the phase, keyed ``source/term``.
    """
    loader = DataLoader(_Chunks(sources, steps, batch_size, seed), batch_size=None)
    model.metrics_logger = logger
    try:
        with _quiet_lightning(), torch.random.fork_rng(devices=[]):
            torch.manual_seed(seed)
            trainer = pl.Trainer(
                max_epochs=1,
                accelerator="cpu",
                devices=1,
                logger=False,
                enable_checkpointing=False,
                enable_progress_bar=False,
                enable_model_summary=False,
                deterministic=True,
                num_sanity_val_steps=0,
            )
            trainer.fit(model, loader)
    finally:
        model.metrics_logger = None
    model.eval()
    return model.phase_losses()
