from __future__ import annotations

import os
from dataclasses import replace

import numpy as np
import pytest
import torch

from codesign.optim import LABO_PAPER, PRESETS, make_optimizer
from codesign.optim.labo import LABOConfig, default_cache_dir
from codesign.optim.synthetic import make_problem, run

PROBLEM = make_problem("hartmann6")
TINY = {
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


def test_defaults_are_the_tuned_variant_and_labo_paper_the_supplementary() -> None:
    tuned = make_optimizer("labo", 185, 0).config
    assert (tuned.pretrain_steps, tuned.train_steps, tuned.lr) == (2_000, 200, 1e-3)
    assert (tuned.kl_weight, tuned.kernel, tuned.acquisition) == (1e-4, "default", "qlognei")
    assert tuned.trust_region and tuned.anchored
    assert make_optimizer("labo", 185, 0).region is not None
    method, options = PRESETS["labo_paper"]
    paper = make_optimizer(method, 185, 0, **options)
    cfg = paper.config
    assert options == LABO_PAPER and paper.region is None and not cfg.anchored
    assert (cfg.latent_dim, cfg.pretrain_steps, cfg.train_steps) == (32, 100_000, 2_000)
    assert (cfg.batch_size, cfg.lr, cfg.kl_weight) == (32, 1e-4, 1.0)
    assert (cfg.num_restarts, cfg.raw_samples, cfg.kernel, cfg.acquisition) == (
        10, 1024, "matern", "qucb")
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
    # with the paper's KL weight, whose term drops fast (at 1e-4, 300 steps leave the
    # reconstruction at the designs' variance)
    opt = make_optimizer("labo", 185, 0, cache_dir=str(tmp_path), **TINY, kl_weight=1.0)
    held_out = torch.rand(256, 185, generator=torch.Generator().manual_seed(9))
    before = _fixed_loss(opt.space.model, held_out)
    opt.space.pretrain()
    assert opt.space.pretrained_from_cache is False and opt.space.cache_path.exists()
    assert _fixed_loss(opt.space.model, held_out) < before - 0.01
    assert set(opt.last_losses) == {"pre/recon", "pre/kl", "pre/loss"}
    twin = make_optimizer("labo", 185, 0, cache_dir=str(tmp_path), **TINY, kl_weight=1.0)
    twin.space.pretrain()
    assert twin.space.pretrained_from_cache is True
    for p, q in zip(opt.space.model.parameters(), twin.space.model.parameters(), strict=True):
        assert torch.equal(p, q)
    other = make_optimizer("labo", 185, 1, cache_dir=str(tmp_path), **TINY, kl_weight=1.0)
    assert other.space.cache_path != opt.space.cache_path


def test_a_truncated_cache_entry_is_rebuilt_not_trusted(tmp_path, caplog) -> None:
    """Half an entry (a copy cut short): detected by its digest, rebuilt with a warning,
    the networks those of a fresh pretraining; a killed writer's old temporary is removed."""
    opt = make_optimizer("labo", 185, 0, cache_dir=str(tmp_path), **TINY)
    opt.space.pretrain()
    path = opt.space.cache_path
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    stale = tmp_path / f".{path.name}.k1ll3d.tmp"
    stale.write_bytes(b"half")
    os.utime(stale, (0, 0))
    twin = make_optimizer("labo", 185, 0, cache_dir=str(tmp_path), **TINY)
    with caplog.at_level("WARNING", logger="codesign.optim.labo"):
        twin.space.pretrain()
    assert twin.space.pretrained_from_cache is False and "is unusable" in caplog.text
    assert "does not match its digest" in caplog.text and not stale.exists()
    for p, q in zip(opt.space.model.parameters(), twin.space.model.parameters(), strict=True):
        assert torch.equal(p, q)
    third = make_optimizer("labo", 185, 0, cache_dir=str(tmp_path), **TINY)
    third.space.pretrain()
    assert third.space.pretrained_from_cache is True


def test_cache_hit_and_miss_give_the_same_asks(tmp_path) -> None:
    runs = []
    for _ in range(2):
        opt = make_optimizer("labo", 185, 2, cache_dir=str(tmp_path), **TINY)
        run(opt, PROBLEM, budget=9, batch=3)
        runs.append((opt.space.pretrained_from_cache, opt.ask(2)))
    assert [r[0] for r in runs] == [False, True]
    np.testing.assert_array_equal(runs[0][1], runs[1][1])


def test_labels_train_the_predictor_and_gp_inputs_are_re_encoded(tmp_path) -> None:
    opt = make_optimizer("labo", 185, 0, cache_dir=str(tmp_path), **TINY)
    run(opt, PROBLEM, budget=9, batch=3)  # 6 random, then one LABO batch
    assert opt.space.model.predict(torch.rand(4, 32)).shape == (4, PROBLEM.n_tasks)
    X = opt.ask(3)
    opt.tell(X, PROBLEM(X), PROBLEM.labels(X))
    theta = torch.as_tensor(opt.history.X, dtype=torch.float32)
    labels = torch.as_tensor(opt.history.labels, dtype=torch.float32)
    mask = torch.ones(len(theta))
    bce_before = _fixed_loss(opt.space.model, theta, labels, mask, term="bce")
    latents_before = opt.space.encode(opt.history.X)
    opt.ask(2)  # trains on the 12 told designs, then re-encodes all of them
    assert _fixed_loss(opt.space.model, theta, labels, mask, term="bce") < bce_before
    gp_inputs = opt.gp.train_inputs[0].numpy()
    np.testing.assert_allclose(gp_inputs, opt.space.encode(opt.history.X), rtol=1e-6)
    assert np.abs(gp_inputs - latents_before).max() > 1e-4
    assert {"rep/bce", "rep/recon", "rep/kl", "pre/recon"} <= set(opt.last_losses)


def test_decoder_outputs_lie_in_the_cube_even_at_extreme_latents(tmp_path) -> None:
    opt = make_optimizer("labo", 185, 0, cache_dir=str(tmp_path), **TINY)
    opt.space.pretrain()
    f = torch.rand(64, 32)
    f[:4] = torch.tensor([0.0, 1.0, 1e-6, 1 - 1e-6])[:, None]
    theta = opt.space.decode(f.double().numpy())
    assert theta.shape == (64, 185) and theta.min() >= 0.0 and theta.max() <= 1.0


def test_an_anchored_region_decodes_its_centre_to_the_best_design(tmp_path) -> None:
    """With ``anchored``, the latent of the best design decodes to the best design itself
    (the plain decoder misses it), and every proposal gets the same shift."""
    opt = make_optimizer("labo", 185, 0, cache_dir=str(tmp_path), **TINY)
    run(opt, PROBLEM, budget=9, batch=3)
    best = opt.history.X[int(np.nanargmax(opt.history.scores))]
    center = opt.space.encode(best[None])[0]
    plain = opt.space.decode(center[None])[0]
    assert np.abs(plain - best).max() > 1e-2, "the round trip is not exact"
    anchored = opt.space.decode(np.stack([center, np.full(32, 0.5)]), (center, best))
    np.testing.assert_allclose(anchored[0], best, atol=1e-6)
    shifted = np.clip(opt.space.decode(np.full((1, 32), 0.5))[0] + best - plain, 0, 1)
    np.testing.assert_allclose(anchored[1], shifted, atol=1e-5)
    opt.space.config = replace(opt.space.config, anchored=False)
    np.testing.assert_array_equal(opt.space.decode(center[None], (center, best))[0], plain)


def test_losses_go_to_a_lightning_logger_at_increasing_steps(tmp_path, recorder) -> None:
    opt = make_optimizer(
        "labo", 185, 0, cache_dir=str(tmp_path), log_every=50, logger=recorder, **TINY
    )
    run(opt, PROBLEM, budget=9, batch=3)
    steps = [step for step, metrics in recorder.rows if "pre/recon_step" in metrics]
    assert steps == list(range(50, 401, 50))  # 300 pretraining + 100 training steps only
    assert any("rep/bce_step" in metrics for _, metrics in recorder.rows)
    assert not recorder.finalized  # the run's logger is left open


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
        opt.space.pretrain()
        decoded = opt.space.decode(np.random.default_rng(0).random((256, 32)))
        spread[kl_weight] = decoded.std(0).mean()
    assert spread[1.0] < 0.01 < spread[1e-4]


def test_labo_beats_uniform_at_a_small_budget(uniform_hartmann) -> None:
    # The defaults (2,000 pretraining and 200 training steps, KL weight 1e-4, BoTorch's
    # kernel, qLogNEI in a latent trust region), 10 random designs, then 4 batches of 5
    # in 185 dimensions.
    uniform = uniform_hartmann
    labo = [run(make_optimizer("labo", 185, s), PROBLEM, 30, 5) for s in range(3)]
    assert np.median([y.max() for y in labo]) > np.median([y.max() for y in uniform]) + 0.3
    proposals = np.median([y[10:].mean() for y in labo])
    assert proposals > 3 * np.median([y[10:].mean() for y in uniform])
