from __future__ import annotations

import numpy as np
import pytest
import torch
from pytorch_lightning.loggers import Logger

from codesign.optim import LABO_PRESETS, make_optimizer
from codesign.optim.labo import LABOConfig, default_cache_dir
from codesign.optim.synthetic import make_problem, run

PROBLEM = make_problem("hartmann6")
TINY = {
    "preset": "fast",
    "n_init": 6,
    "num_restarts": 2,
    "raw_samples": 32,
    "pretrain_samples": 512,
    "pretrain_steps": 300,
    "train_steps": 100,
}


def _fixed_loss(model, theta, labels=None, mask=None, term="loss") -> float:
    with torch.no_grad(), torch.random.fork_rng():
        torch.manual_seed(0)
        return float(model.losses(theta, labels, mask)[term])


def test_presets_fill_defaults_and_explicit_options_win(tmp_path) -> None:
    paper = make_optimizer("labo", 185, 0).config
    assert (paper.latent_dim, paper.pretrain_steps, paper.train_steps) == (32, 100_000, 2_000)
    assert (paper.batch_size, paper.lr, paper.kl_weight) == (32, 1e-4, 1.0)
    assert (paper.num_restarts, paper.raw_samples, paper.kernel) == (10, 1024, "matern")
    fast = make_optimizer("labo", 185, 0, preset="fast", train_steps=50).config
    assert fast.pretrain_steps == LABO_PRESETS["fast"]["pretrain_steps"]
    assert fast.train_steps == 50
    with pytest.raises(ValueError, match="unknown preset 'quick'; known: paper, fast"):
        make_optimizer("labo", 185, 0, preset="quick")
    with pytest.raises(ValueError, match=r"unknown option\(s\) hidden for LABOConfig"):
        make_optimizer("labo", 185, 0, hidden=50)
    with pytest.raises(ValueError, match="kl_weight must be >= 0"):
        LABOConfig(kl_weight=-1.0)


def test_default_cache_dir_follows_codesign_cache(monkeypatch, tmp_path) -> None:
    monkeypatch.setenv("CODESIGN_CACHE", str(tmp_path))
    assert default_cache_dir() == tmp_path / "labo"
    monkeypatch.delenv("CODESIGN_CACHE")
    assert str(default_cache_dir()).endswith(".cache/codesign/labo")


def test_pretraining_lowers_the_loss_and_is_cached(tmp_path) -> None:
    opt = make_optimizer("labo", 185, 0, cache_dir=str(tmp_path), **TINY)
    held_out = torch.rand(256, 185, generator=torch.Generator().manual_seed(9))
    before = _fixed_loss(opt.model, held_out)
    opt.pretrain()
    assert opt.pretrained_from_cache is False and opt.cache_path.exists()
    assert _fixed_loss(opt.model, held_out) < before - 0.01
    assert set(opt.last_losses) == {"pre/recon", "pre/kl", "pre/loss"}
    twin = make_optimizer("labo", 185, 0, cache_dir=str(tmp_path), **TINY)
    twin.pretrain()
    assert twin.pretrained_from_cache is True
    for p, q in zip(opt.model.parameters(), twin.model.parameters(), strict=True):
        assert torch.equal(p, q)
    other = make_optimizer("labo", 185, 1, cache_dir=str(tmp_path), **TINY)
    assert other.cache_path != opt.cache_path


def test_cache_hit_and_miss_give_the_same_asks(tmp_path) -> None:
    runs = []
    for _ in range(2):
        opt = make_optimizer("labo", 185, 2, cache_dir=str(tmp_path), **TINY)
        run(opt, PROBLEM, budget=9, batch=3)
        runs.append((opt.pretrained_from_cache, opt.ask(2)))
    assert [r[0] for r in runs] == [False, True]
    np.testing.assert_array_equal(runs[0][1], runs[1][1])


def test_labels_train_the_predictor_and_gp_inputs_are_re_encoded(tmp_path) -> None:
    opt = make_optimizer("labo", 185, 0, cache_dir=str(tmp_path), **TINY)
    run(opt, PROBLEM, budget=9, batch=3)  # 6 random, then one LABO batch
    assert opt.model.predict(torch.rand(4, 32)).shape == (4, PROBLEM.n_tasks)
    X = opt.ask(3)
    opt.tell(X, PROBLEM(X), PROBLEM.labels(X))
    theta = torch.as_tensor(opt.history.X, dtype=torch.float32)
    labels = torch.as_tensor(opt.history.labels, dtype=torch.float32)
    mask = torch.ones(len(theta))
    bce_before = _fixed_loss(opt.model, theta, labels, mask, term="bce")
    latents_before = opt._to_gp(opt.history.X)
    opt.ask(2)  # trains on the 12 told designs, then re-encodes all of them
    assert _fixed_loss(opt.model, theta, labels, mask, term="bce") < bce_before
    gp_inputs = opt.gp.train_inputs[0].numpy()
    np.testing.assert_allclose(gp_inputs, opt._to_gp(opt.history.X), rtol=1e-6)
    assert np.abs(gp_inputs - latents_before).max() > 1e-4
    assert {"rep/bce", "rep/recon", "rep/kl", "pre/recon"} <= set(opt.last_losses)


def test_decoder_outputs_lie_in_the_cube_even_at_extreme_latents(tmp_path) -> None:
    opt = make_optimizer("labo", 185, 0, cache_dir=str(tmp_path), **TINY)
    opt.pretrain()
    f = torch.rand(64, 32)
    f[:4] = torch.tensor([0.0, 1.0, 1e-6, 1 - 1e-6])[:, None]
    theta = opt._from_gp(f.double().numpy())
    assert theta.shape == (64, 185) and theta.min() >= 0.0 and theta.max() <= 1.0


class _Recorder(Logger):
    def __init__(self) -> None:
        super().__init__()
        self.records: list[tuple[int, dict]] = []

    @property
    def name(self) -> str:
        return "recorder"

    @property
    def version(self) -> int:
        return 0

    def log_metrics(self, metrics, step=None) -> None:
        self.records.append((step, dict(metrics)))

    def log_hyperparams(self, params, *args, **kwargs) -> None:
        self.records.append((-1, {"hyperparams": params}))

    def finalize(self, status: str) -> None:  # would end the app's MLflow run
        self.records.append((-1, {"finalize": status}))


def test_losses_go_to_a_lightning_logger_at_increasing_steps(tmp_path) -> None:
    logger = _Recorder()
    opt = make_optimizer(
        "labo", 185, 0, cache_dir=str(tmp_path), log_every=50, logger=logger, **TINY
    )
    run(opt, PROBLEM, budget=9, batch=3)
    steps = [step for step, _ in logger.records]
    assert steps == list(range(50, 401, 50))  # 300 pretraining + 100 training steps only
    assert "labo/pre/recon" in logger.records[0][1]
    assert any("labo/rep/bce" in metrics for _, metrics in logger.records)


def test_the_papers_kl_weight_collapses_the_latent_space(tmp_path) -> None:
    # With KL weight 1 the optimal VAE of uniform designs ignores its input (posterior
    # collapse): the decoder maps every latent to nearly the same design. A small weight
    # keeps the latent informative.
    spread = {}
    for kl_weight in (1.0, 1e-4):
        opt = make_optimizer(
            "labo",
            185,
            0,
            cache_dir=str(tmp_path),
            kl_weight=kl_weight,
            **{**TINY, "pretrain_steps": 1000},
        )
        opt.pretrain()
        spread[kl_weight] = opt._from_gp(np.random.default_rng(0).random((256, 32))).std(0).mean()
    assert spread[1.0] < 0.01 < spread[1e-4]


def test_labo_beats_uniform_at_a_small_budget(uniform_hartmann) -> None:
    # Fast preset (2,000 pretraining and 200 training steps, lr 1e-3, 4 restarts, 256 raw
    # samples), 10 random designs, then 4 batches of 5 in 185 dimensions. Two departures
    # from the paper are needed: KL weight 1e-4 (see the collapse test) and BoTorch's
    # current kernel for the latent GP (the paper's Matern priors leave it nearly flat).
    uniform = uniform_hartmann
    labo = [
        run(
            make_optimizer("labo", 185, s, preset="fast", kl_weight=1e-4, kernel="default"),
            PROBLEM,
            30,
            5,
        )
        for s in range(3)
    ]
    assert np.median([y.max() for y in labo]) > np.median([y.max() for y in uniform]) + 0.3
    proposals = np.median([y[10:].mean() for y in labo])
    assert proposals > 3 * np.median([y[10:].mean() for y in uniform])
