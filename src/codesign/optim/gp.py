"""The Gaussian-process pieces shared by ``bo`` and ``labo``: targets, fit and q-UCB.

Everything runs in float64 on inputs in the unit cube with standardized outputs, and every
random choice (hyperparameter restarts, raw samples, quasi-MC base samples) is drawn
under an explicit seed with the global torch generator forked, so the caller's random
state is untouched and the same data and seed give the same proposal.
"""

from __future__ import annotations

import warnings
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np
import torch
from botorch.acquisition import qUpperConfidenceBound
from botorch.exceptions.warnings import InputDataWarning, OptimizationWarning
from botorch.fit import fit_gpytorch_mll
from botorch.models import SingleTaskGP
from botorch.models.transforms import Standardize
from botorch.models.utils.gpytorch_modules import (
    get_gaussian_likelihood_with_gamma_prior,
    get_matern_kernel_with_gamma_prior,
)
from botorch.optim import optimize_acqf
from botorch.sampling import SobolQMCNormalSampler
from gpytorch.mlls import ExactMarginalLogLikelihood

__all__ = ["KERNELS", "REJECTED_RULES", "fit_gp", "gp_targets", "propose_ucb", "seeded_torch"]

#: ``matern``: the paper's (BoTorch 2021 default) Matern-5/2 ARD kernel in a ScaleKernel
#: with Gamma priors and a Gamma noise prior. ``default``: BoTorch 0.18's SingleTaskGP
#: defaults (RBF with dimension-scaled log-normal lengthscale priors, Hvarfner et al. 2024).
KERNELS = ("matern", "default")
#: ``worst``: a rejected design enters the GP with the worst score observed so far.
#: ``exclude``: it is kept in the record but left out of the GP.
REJECTED_RULES = ("worst", "exclude")
#: Quasi-MC base samples for q-UCB.
MC_SAMPLES = 256


@contextmanager
def seeded_torch(seed: int) -> Iterator[None]:
    """Run a block with the global torch generator forked and seeded with ``seed``."""
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        yield


def gp_targets(Z: np.ndarray, scores: np.ndarray, rejected: str) -> tuple[np.ndarray, np.ndarray]:
    """The GP's training data from the record, with rejected designs handled by rule.

    Args:
        Z: GP inputs of all told designs, shape (N, k).
        scores: Their scores, shape (N,); NaN marks rejected designs.
        rejected: One of ``REJECTED_RULES``.

    Returns:
        Inputs (M, k) and targets (M,): with ``worst`` every design, rejected ones scored
        ``nanmin(scores)``; with ``exclude`` only the simulated ones. Needs at least one
        simulated design.
    """
    feasible = ~np.isnan(scores)
    if rejected == "exclude":
        return Z[feasible], scores[feasible]
    return Z, np.where(feasible, scores, np.nanmin(scores))


def fit_gp(Z: np.ndarray, y: np.ndarray, kernel: str, seed: int) -> SingleTaskGP:
    """Fit a SingleTaskGP by maximizing the marginal likelihood.

    Args:
        Z: Inputs, shape (M, k), in [0, 1].
        y: Targets, shape (M,); standardized inside the model.
        kernel: One of ``KERNELS``.
        seed: Seed of botorch's restarts should the first fit fail.

    Returns:
        The fitted model (float64).
    """
    X = torch.as_tensor(Z, dtype=torch.float64)
    Y = torch.as_tensor(y, dtype=torch.float64).unsqueeze(-1)
    extra = {}
    if kernel == "matern":
        extra = {
            "covar_module": get_matern_kernel_with_gamma_prior(ard_num_dims=X.shape[-1]),
            "likelihood": get_gaussian_likelihood_with_gamma_prior(),
        }
    with seeded_torch(seed), warnings.catch_warnings():
        warnings.simplefilter("ignore", InputDataWarning)
        warnings.simplefilter("ignore", OptimizationWarning)
        model = SingleTaskGP(X, Y, outcome_transform=Standardize(m=1), **extra)
        fit_gpytorch_mll(ExactMarginalLogLikelihood(model.likelihood, model))
    return model


def propose_ucb(
    model: SingleTaskGP,
    q: int,
    beta: float,
    num_restarts: int,
    raw_samples: int,
    seed: int,
    pending: np.ndarray | None = None,
) -> np.ndarray:
    """Maximize q-UCB, ``mu + sqrt(beta) * sigma`` for q = 1 (BoTorch's convention), over
    the unit cube.

    Args:
        model: A fitted GP on inputs of dimension k.
        q: Number of points proposed jointly.
        beta: UCB's exploration weight.
        num_restarts: Starting points of the multi-start gradient ascent.
        raw_samples: Random points scored to pick the starting points.
        seed: Seed of the raw samples and of the quasi-MC base samples.
        pending: Points proposed but not yet told, shape (p, k), or None; q-UCB credits
            them as already sampled.

    Returns:
        Proposals, shape (q, k), in [0, 1].
    """
    k = model.train_inputs[0].shape[-1]
    bounds = torch.stack([torch.zeros(k), torch.ones(k)]).to(torch.float64)
    X_pending = None if pending is None or len(pending) == 0 else torch.as_tensor(pending)
    with seeded_torch(seed), warnings.catch_warnings():
        warnings.simplefilter("ignore", OptimizationWarning)
        sampler = SobolQMCNormalSampler(sample_shape=torch.Size([MC_SAMPLES]), seed=seed)
        acquisition = qUpperConfidenceBound(model, beta=beta, sampler=sampler, X_pending=X_pending)
        candidates, _ = optimize_acqf(
            acquisition,
            bounds=bounds,
            q=q,
            num_restarts=num_restarts,
            raw_samples=raw_samples,
            options={"seed": seed},
        )
    return candidates.detach().clamp(0.0, 1.0).numpy()
