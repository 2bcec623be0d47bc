"""The Gaussian-process pieces shared by ``bo``, ``turbo`` and ``labo``: targets, fit and
the batch acquisitions.

Everything runs in float64 on inputs in a box (the unit cube, or a trust region inside it)
with standardized outputs, and every random choice (hyperparameter restarts, raw samples,
quasi-MC base samples) is drawn under an explicit seed with the global torch generator
forked, so the caller's random state is untouched and the same data and seed give the
same proposal.

Cost (``benchmarks/optim_cost.py``): a fit may start from the hyperparameters of the
previous fit (``warm``) and stops after ``WARM_MAXITER`` (else ``FIT_MAXITER``) L-BFGS iterations
without BoTorch's retries from resampled priors; the acquisition's optimizer is not retried on
warnings either. Both retries multiply the cost by up to 5 at d = 185 and change little:
a warning there means "not converged to tolerance", not "failed".
"""

from __future__ import annotations

import warnings
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np
import torch
from botorch.acquisition import qLogNoisyExpectedImprovement, qUpperConfidenceBound
from botorch.exceptions.warnings import InputDataWarning, OptimizationWarning
from botorch.fit import fit_gpytorch_mll
from botorch.models import SingleTaskGP
from botorch.models.transforms import Standardize
from botorch.models.utils.gpytorch_modules import (
    get_gaussian_likelihood_with_gamma_prior,
    get_matern_kernel_with_gamma_prior,
)
from botorch.optim import optimize_acqf
from botorch.optim.initializers import initialize_q_batch
from botorch.sampling import SobolQMCNormalSampler
from gpytorch.mlls import ExactMarginalLogLikelihood

from codesign.optim.configs import ACQUISITIONS, KERNELS, REJECTED_RULES

__all__ = [
    "ACQUISITIONS",
    "KERNELS",
    "REJECTED_RULES",
    "acquisition_function",
    "fit_gp",
    "expected_improvement_shortlist",
    "gp_targets",
    "hyperparameters",
    "log_expected_improvement",
    "propose",
    "seeded_torch",
]

#: Quasi-MC base samples of the batch acquisitions.
MC_SAMPLES = 128
#: L-BFGS iterations of a marginal-likelihood fit from the priors, and from a warm start
#: (at d = 185 and 200 points either runs to its limit; 50 warm iterations cost about a
#: quarter of 200 and move the next proposal little, docs/optimizers.md).
FIT_MAXITER = 200
WARM_MAXITER = 50
#: L-BFGS iterations of one acquisition optimization.
ACQ_MAXITER = 50
#: Expected number of coordinates a raw sample around a trust region's centre changes
#: (TuRBO's perturbation mask: each coordinate with probability min(1, 20 / k)).
PERTURBED = 20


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


def hyperparameters(model: SingleTaskGP) -> dict[str, torch.Tensor]:
    """The fitted (raw) hyperparameters of a GP, detached: the warm start of the next fit."""
    return {name: p.detach().clone() for name, p in model.named_parameters()}


def fit_gp(
    Z: np.ndarray,
    y: np.ndarray,
    kernel: str,
    seed: int,
    warm: dict[str, torch.Tensor] | None = None,
) -> SingleTaskGP:
    """Fit a SingleTaskGP by maximizing the marginal likelihood (one L-BFGS run).

    Args:
        Z: Inputs, shape (M, k), in [0, 1].
        y: Targets, shape (M,); standardized inside the model.
        kernel: One of ``KERNELS``.
        seed: Seed of anything random in the fit.
        warm: Hyperparameters of an earlier fit of the same kernel and input dimension
            (``hyperparameters(model)``) to start from; None starts from the priors' modes.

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
        if warm is not None:
            with torch.no_grad():
                for name, p in model.named_parameters():
                    if name in warm and warm[name].shape == p.shape:
                        p.copy_(warm[name])
        fit_gpytorch_mll(
            ExactMarginalLogLikelihood(model.likelihood, model),
            optimizer_kwargs={"options": {"maxiter": WARM_MAXITER if warm else FIT_MAXITER}},
            max_attempts=1,
            warning_handler=lambda _: True,
        )
    model.eval()
    return model


def propose(
    model: SingleTaskGP,
    q: int,
    acquisition: str,
    beta: float,
    num_restarts: int,
    raw_samples: int,
    seed: int,
    pending: np.ndarray | None = None,
    bounds: np.ndarray | None = None,
    center: np.ndarray | None = None,
) -> np.ndarray:
    """Maximize a batch acquisition over a box.

    Args:
        model: A fitted GP on inputs of dimension k.
        q: Number of points proposed jointly.
        acquisition: One of ``ACQUISITIONS``. ``qlognei`` takes the GP's training inputs
            as its baseline (pruned to those that could be the best) and, on the whole
            cube, adds raw samples around the best training points; ``qucb`` uses ``beta``.
        beta: UCB's exploration weight (``qucb`` only).
        num_restarts: Starting points of the multi-start gradient ascent.
        raw_samples: Random points scored to pick the starting points.
        seed: Seed of the raw samples and of the quasi-MC base samples.
        pending: Points proposed but not yet told, shape (p, k), or None; the acquisition
            counts them as already sampled.
        bounds: The box, shape (2, k) (lower, upper), inside [0, 1]; None is the unit cube.
        center: With ``bounds``: the trust region's centre, shape (k,). The raw samples
            are then TuRBO's: the centre with about ``PERTURBED`` coordinates redrawn
            uniformly in the box (in high dimensions, points that differ from the best
            in every coordinate all look alike to the GP).

    Returns:
        Proposals, shape (q, k), inside the box.
    """
    k = model.train_inputs[0].shape[-1]
    box = np.stack([np.zeros(k), np.ones(k)]) if bounds is None else np.asarray(bounds)
    box_t = torch.as_tensor(box, dtype=torch.float64)
    X_pending = None if pending is None or len(pending) == 0 else torch.as_tensor(pending)
    options: dict[str, bool | float | int | str] = {"seed": seed, "maxiter": ACQ_MAXITER}
    with seeded_torch(seed), warnings.catch_warnings():
        warnings.simplefilter("ignore", OptimizationWarning)
        warnings.simplefilter("ignore", RuntimeWarning)
        acqf = acquisition_function(model, acquisition, beta, seed, X_pending)
        if acquisition != "qucb":
            # within a trust region the box already lies around the best
            options["sample_around_best"] = bounds is None
        starts = None
        if bounds is not None and center is not None:
            raw = _perturbed(center, box, raw_samples * q, seed).reshape(raw_samples, q, k)
            with torch.no_grad():
                values = acqf(raw)
            starts, _ = initialize_q_batch(raw, values, min(num_restarts, raw_samples))
        candidates, _ = optimize_acqf(
            acqf,
            bounds=box_t,
            q=q,
            num_restarts=num_restarts,
            raw_samples=None if starts is not None else raw_samples,
            options=options,
            batch_initial_conditions=starts,
            retry_on_optimization_warning=False,
        )
    return np.clip(candidates.detach().numpy(), box[0], box[1])


def acquisition_function(
    model: SingleTaskGP, acquisition: str, beta: float, seed: int,
    X_pending: torch.Tensor | None = None,
) -> qUpperConfidenceBound | qLogNoisyExpectedImprovement:
    """The batch acquisition ``acquisition`` (see ``propose``) of a fitted GP, with
    quasi-MC base samples seeded by ``seed`` and pending points ``X_pending`` (p, k)."""
    sampler = SobolQMCNormalSampler(sample_shape=torch.Size([MC_SAMPLES]), seed=seed)
    if acquisition == "qucb":
        return qUpperConfidenceBound(model, beta=beta, sampler=sampler, X_pending=X_pending)
    return qLogNoisyExpectedImprovement(
        model,
        X_baseline=model.train_inputs[0],
        sampler=sampler,
        X_pending=X_pending,
        prune_baseline=True,
        cache_root=True,
    )


def log_expected_improvement(mean: torch.Tensor, sigma: torch.Tensor, best_f: float
                             ) -> torch.Tensor:
    """Analytic log expected improvement over ``best_f`` of Gaussian marginals (any shape),
    accurate far below the incumbent where EI itself underflows:
    ``log sigma + log h(u)``, ``u = (mean - best_f) / sigma``, ``h(u) = phi(u) + u Phi(u)``."""
    u = (mean - best_f) / sigma
    log_phi = -0.5 * u**2 - 0.5 * np.log(2 * np.pi)
    near = torch.log(torch.exp(log_phi) + u * torch.special.ndtr(u))  # u > -1
    # -20 < u <= -1: h = phi (1 + u Phi / phi), the ratio from log-space terms
    mid = log_phi + torch.log1p(u * torch.exp(torch.special.log_ndtr(u) - log_phi))
    # u <= -20: the asymptotic series of 1 + u Phi / phi (relative error below 2e-6)
    v = u.clamp(max=-20.0)
    far = log_phi - 2 * torch.log(-v) + torch.log1p(-3 / v**2 + 15 / v**4)
    log_h = torch.where(u > -1, near, torch.where(u > -20, mid, far))
    return log_h + torch.log(sigma)


def expected_improvement_shortlist(model: SingleTaskGP, choices: torch.Tensor, best_f: float,
                                   size: int) -> torch.Tensor:
    """The ``size`` rows of ``choices`` (n, k) of highest analytic log EI over ``best_f``,
    in decreasing order, shape (min(size, n), k).

    One posterior over all ``n`` points (marginal means and variances): a fraction of
    the cost of scoring them as ``n`` one-point batches, which is what a batch
    acquisition over a discrete set does (the GP's training inputs joined to each).
    """
    with torch.no_grad():
        posterior = model.posterior(choices)
        mean = posterior.mean.squeeze(-1)
        sigma = posterior.variance.squeeze(-1).clamp_min(1e-18).sqrt()
    order = torch.argsort(log_expected_improvement(mean, sigma, best_f), descending=True)
    return choices[order[:size]]


def _perturbed(center: np.ndarray, box: np.ndarray, n: int, seed: int) -> torch.Tensor:
    """``n`` copies of ``center`` (k,) with a random subset of about ``PERTURBED``
    coordinates (at least one) redrawn uniformly in ``box`` (2, k); shape (n, k)."""
    rng = np.random.default_rng(seed)
    k = len(center)
    mask = rng.random((n, k)) < min(1.0, PERTURBED / k)
    mask[np.arange(n), rng.integers(k, size=n)] = True
    uniform = box[0] + (box[1] - box[0]) * rng.random((n, k))
    return torch.as_tensor(np.where(mask, uniform, center), dtype=torch.float64)
