from __future__ import annotations

import numpy as np
import torch
from botorch.acquisition.analytic import LogExpectedImprovement
from gpytorch.kernels import MaternKernel, RBFKernel, ScaleKernel

from codesign.optim.gp import (
    expected_improvement_shortlist,
    fit_gp,
    gp_targets,
    hyperparameters,
    log_expected_improvement,
    propose,
    seeded_torch,
)


def test_rejected_designs_get_the_worst_score_or_are_excluded() -> None:
    Z = np.arange(8.0).reshape(4, 2)
    scores = np.array([3.0, np.nan, 1.0, np.nan])
    Zw, yw = gp_targets(Z, scores, "worst")
    np.testing.assert_array_equal(Zw, Z)
    assert yw.tolist() == [3.0, 1.0, 1.0, 1.0]
    Ze, ye = gp_targets(Z, scores, "exclude")
    np.testing.assert_array_equal(Ze, Z[[0, 2]])
    assert ye.tolist() == [3.0, 1.0]


def test_kernels_are_the_papers_matern_or_botorchs_default_in_float64() -> None:
    rng = np.random.default_rng(0)
    Z, y = rng.random((12, 3)), rng.random(12)
    matern = fit_gp(Z, y, "matern", seed=0)
    assert isinstance(matern.covar_module, ScaleKernel)
    base = matern.covar_module.base_kernel
    assert isinstance(base, MaternKernel) and base.nu == 2.5
    assert base.lengthscale.shape == (1, 3)  # ARD
    default = fit_gp(Z, y, "default", seed=0)
    assert isinstance(default.covar_module, RBFKernel)
    assert default.covar_module.lengthscale.shape == (1, 3)
    for model in (matern, default):
        assert model.train_inputs[0].dtype == torch.float64
        # Standardize: the model's training targets have zero mean and unit variance
        assert abs(float(model.train_targets.mean())) < 1e-9
        assert abs(float(model.train_targets.std()) - 1.0) < 1e-9


def test_ucb_proposals_follow_the_model_and_spare_the_caller_rng() -> None:
    Z = np.linspace(0, 1, 9)[:, None]
    model = fit_gp(Z, -((Z[:, 0] - 0.7) ** 2), "matern", seed=0)
    torch.manual_seed(123)
    before = torch.rand(1)
    torch.manual_seed(123)
    first = propose(model, 2, "qucb", beta=0.1, num_restarts=2, raw_samples=64, seed=5)
    assert torch.rand(1) == before  # the global generator is untouched
    again = propose(model, 2, "qucb", beta=0.1, num_restarts=2, raw_samples=64, seed=5)
    np.testing.assert_array_equal(first, again)
    assert first.shape == (2, 1) and np.abs(first - 0.7).min() < 0.05  # one exploits
    with seeded_torch(1):
        a = torch.rand(2)
    with seeded_torch(1):
        assert torch.equal(a, torch.rand(2))


def test_qlognei_proposes_near_the_optimum_inside_a_given_box() -> None:
    Z = np.linspace(0, 1, 9)[:, None]
    model = fit_gp(Z, -((Z[:, 0] - 0.7) ** 2), "default", seed=0)
    free = propose(model, 2, "qlognei", 2.0, num_restarts=2, raw_samples=64, seed=0)
    assert free.shape == (2, 1) and np.abs(free - 0.7).min() < 0.1
    box = np.array([[0.0], [0.4]])
    boxed = propose(model, 2, "qlognei", 2.0, num_restarts=2, raw_samples=64, seed=0, bounds=box)
    assert boxed.min() >= 0.0 and boxed.max() <= 0.4


def test_a_warm_start_begins_from_the_given_hyperparameters() -> None:
    rng = np.random.default_rng(0)
    Z, y = rng.random((20, 3)), rng.random(20)
    first = fit_gp(Z, y, "default", seed=0)
    warm = hyperparameters(first)
    assert set(warm) == {name for name, _ in first.named_parameters()}
    again = fit_gp(Z, y, "default", seed=0, warm=warm)
    for name, p in again.named_parameters():  # already at the optimum: it stays there
        torch.testing.assert_close(p.detach(), warm[name], atol=1e-3, rtol=1e-3)


def test_the_ei_shortlist_ranks_and_scores_as_botorchs_log_ei_far_below_the_best() -> None:
    rng = np.random.default_rng(0)
    X = rng.random((30, 4))
    y = -((X - 0.3) ** 2).sum(axis=1)
    model = fit_gp(X, y, "default", 0)
    choices = torch.as_tensor(rng.random((300, 4)))
    for best_f in (float(y.max()), float(y.max()) + 5.0):  # u from about 0 to below -20
        reference = LogExpectedImprovement(model, best_f=best_f)
        with torch.no_grad():
            expected = reference(choices.unsqueeze(1))
            posterior = model.posterior(choices)
            mine = log_expected_improvement(posterior.mean.squeeze(-1),
                                            posterior.variance.squeeze(-1).sqrt(), best_f)
        assert torch.allclose(mine, expected, rtol=1e-6, atol=1e-9)
        top = expected_improvement_shortlist(model, choices, best_f, 10)
        assert torch.equal(top, choices[torch.argsort(expected, descending=True)[:10]])
    assert expected.max() < -210  # the second best_f: in the far tail (log h(-20) = -207)
