from __future__ import annotations

import logging

import numpy as np
import torch
from torch import nn

from codesign.optim.vae import RepresentationModel, Source, train


def _linear_widths(module: nn.Module) -> list[tuple[int, int]]:
    return [(m.in_features, m.out_features) for m in module.modules() if isinstance(m, nn.Linear)]


def test_networks_have_the_papers_shapes() -> None:
    model = RepresentationModel(185, 32, lr=1e-4, kl_weight=1.0)
    assert _linear_widths(model.encoder) == [(185, 100), (100, 100), (100, 100), (100, 64)]
    assert _linear_widths(model.decoder) == [(32, 100), (100, 100), (100, 185)]
    assert sum(isinstance(m, nn.ReLU) for m in model.encoder.modules()) == 3
    assert isinstance(model.decoder[-1], nn.Sigmoid)
    model.add_predictor(160)
    assert _linear_widths(model.predictor) == [(32, 100), (100, 100), (100, 160)]
    assert isinstance(model.predictor[-1], nn.Sigmoid)
    assert len(model.adam.param_groups) == 2


def test_loss_terms_match_their_definitions() -> None:
    torch.manual_seed(0)
    model = RepresentationModel(6, 3, lr=1e-3, kl_weight=0.5)
    model.add_predictor(2)
    theta, labels = torch.rand(5, 6), torch.tensor([[1.0, 0.0]] * 5)
    mask = torch.tensor([1.0, 1.0, 0.0, 0.0, 0.0])
    torch.manual_seed(1)
    terms = model.losses(theta, labels, mask)
    mu, log_sigma = model.encode(theta)
    torch.manual_seed(1)
    f = torch.sigmoid(mu + log_sigma.exp() * torch.randn_like(mu))
    expected_recon = ((theta - model.decode(f)) ** 2).sum(1).mean() / 6
    posterior = torch.distributions.Normal(mu, log_sigma.exp())
    prior = torch.distributions.Normal(torch.zeros_like(mu), torch.ones_like(mu))
    expected_kl = torch.distributions.kl_divergence(posterior, prior).sum(1).mean()
    p = model.predict(f)
    bce = -(labels * p.log() + (1 - labels) * (1 - p).log()).mean(1)
    expected_bce = bce[:2].mean()  # only the masked-in rows
    torch.testing.assert_close(terms["recon"], expected_recon)
    torch.testing.assert_close(terms["kl"], expected_kl)
    torch.testing.assert_close(terms["bce"], expected_bce)
    torch.testing.assert_close(terms["loss"], expected_recon + 0.5 * expected_kl + expected_bce)
    assert "bce" not in model.losses(theta)


def test_training_alternates_sources_is_seeded_and_quiet(capfd, caplog) -> None:
    caplog.set_level(logging.INFO)

    def fresh() -> RepresentationModel:
        torch.manual_seed(0)
        return RepresentationModel(8, 2, lr=1e-3, kl_weight=1.0)

    a, b = Source("rep", torch.rand(10, 8)), Source("pre", torch.rand(50, 8))
    torch.manual_seed(42)
    expected_next = torch.rand(1)
    torch.manual_seed(42)
    model = fresh()
    torch.manual_seed(42)
    losses = train(model, [a, b], steps=121, batch_size=4, seed=3)
    assert torch.rand(1) == expected_next  # the caller's generator is untouched
    assert not torch.are_deterministic_algorithms_enabled()
    assert model.total_steps == 121
    assert set(losses) == {f"{s}/{t}" for s in ("rep", "pre") for t in ("recon", "kl", "loss")}
    assert all(np.isfinite(v) for v in losses.values())
    twin = fresh()
    train(twin, [a, b], steps=121, batch_size=4, seed=3)
    for p, q in zip(model.parameters(), twin.parameters(), strict=True):
        assert torch.equal(p, q)
    out, err = capfd.readouterr()
    assert out == "" and err == ""  # no progress bar, summary or info logs
    assert not [r for r in caplog.records if "lightning" in r.name]


def test_adam_moments_persist_across_phases() -> None:
    model = RepresentationModel(4, 2, lr=1e-3, kl_weight=1.0)
    data = [Source("pre", torch.rand(20, 4))]
    train(model, data, steps=10, batch_size=4, seed=0)
    train(model, data, steps=7, batch_size=4, seed=1)
    state = next(iter(model.adam.state.values()))
    assert int(state["step"]) == 17 and model.total_steps == 17


def test_losses_reach_the_trainers_logger_at_cumulative_steps_and_it_stays_open(
        recorder) -> None:
    model = RepresentationModel(4, 2, lr=1e-3, kl_weight=1.0, log_every=5)
    data = [Source("pre", torch.rand(20, 4))]
    train(model, data, steps=10, batch_size=4, seed=0, logger=recorder)
    train(model, data, steps=10, batch_size=4, seed=1, logger=recorder)
    steps = [step for step, metrics in recorder.rows if "pre/recon_step" in metrics]
    assert steps == [5, 10, 15, 20]  # the module's step count, not the Trainer's
    assert not recorder.finalized  # a run logged into stays open between phases

