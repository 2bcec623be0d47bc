"""LABO's variants (weighted retraining, the metric term, the raw surrogate, restarts) and the
reading of states and configs written before they existed."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from codesign.optim import make_optimizer
from codesign.optim.configs import LABO_ADDED, LABOConfig
from codesign.optim.labo import rank_weights
from codesign.optim.synthetic import make_problem
from codesign.optim.vae import RepresentationModel, Source, _Batches
from codesign.results.record import config_digest

PROBLEM = make_problem("hartmann6")
TINY = {"n_init": 6, "num_restarts": 2, "raw_samples": 32, "pretrain_samples": 256,
        "pretrain_steps": 50, "train_steps": 40, "candidates": 64}


def _told(opt, n: int, seed: int = 0) -> None:
    X = np.random.default_rng(seed).random((n, 185))
    opt.tell(X, PROBLEM(X), PROBLEM.labels(X))


def test_rank_weights_favour_the_best_and_rank_rejected_designs_last() -> None:
    w = rank_weights(np.array([1.0, np.nan, 3.0, 2.0]), k=1e-3)
    assert w.sum() == pytest.approx(1.0)
    assert list(np.argsort(-w)) == [2, 3, 0, 1]
    flat = rank_weights(np.array([1.0, 3.0, 2.0]), k=1e6)
    assert np.ptp(flat) < 1e-6


def test_weighted_sources_are_drawn_by_their_weights() -> None:
    theta = torch.arange(4, dtype=torch.float32)[:, None].repeat(1, 3)
    source = Source("rep", theta, weights=torch.tensor([0.0, 0.0, 1.0, 0.0]))
    batches = list(_Batches([source], steps=3, batch_size=8, seed=0))
    assert all(torch.all(b["theta"] == 2.0) for b in batches)


def test_the_metric_term_prefers_latents_that_rank_like_the_scores() -> None:
    scores = torch.tensor([0.0, 1.0, 2.0, float("nan")])
    ordered = torch.tensor([[0.1], [0.5], [0.9], [0.0]])  # latent distance follows score gap
    shuffled = torch.tensor([[0.5], [0.9], [0.1], [0.0]])
    assert (RepresentationModel.metric_loss(ordered, scores)
            < RepresentationModel.metric_loss(shuffled, scores))
    # the NaN row takes no part: moving it changes nothing
    moved = ordered.clone()
    moved[3] = 0.7
    assert torch.equal(RepresentationModel.metric_loss(moved, scores),
                       RepresentationModel.metric_loss(ordered, scores))
    model = RepresentationModel(3, 2, 1e-3, 1e-4, metric_weight=0.5)
    with torch.no_grad():
        terms = {k: float(v) for k, v in model.losses(torch.rand(4, 3), scores=scores).items()}
    assert terms["loss"] == pytest.approx(terms["recon"] + 1e-4 * terms["kl"]
                                          + 0.5 * terms["metric"])


@pytest.mark.parametrize("options", [{"rank_weight_k": 1e-3}, {"metric_weight": 0.1},
                                     {"surrogate": "raw"}, {"surrogate": "raw", "shortlist": 8},
                                     {"surrogate": "raw", "design_share": 0.5},
                                     {"restart": True}])
def test_each_variant_proposes_deterministically_and_resumes(tmp_path, options) -> None:
    def fresh():
        return make_optimizer("labo", 185, 3, cache_dir=str(tmp_path), **TINY, **options)

    opt = fresh()
    _told(opt, 8)
    X = opt.ask(2)
    assert X.shape == (2, 185) and X.min() >= 0.0 and X.max() <= 1.0
    assert len(np.unique(X, axis=0)) == 2
    twin = fresh()
    _told(twin, 8)
    np.testing.assert_array_equal(twin.ask(2), X)
    opt.tell(X, PROBLEM(X), PROBLEM.labels(X))
    resumed = fresh()
    resumed.load_state_dict(opt.state_dict())
    np.testing.assert_array_equal(resumed.ask(2), opt.ask(2))
    inputs = opt.gp.train_inputs[0].shape[-1]
    assert inputs == (185 if options.get("surrogate") == "raw" else 32)


@pytest.mark.parametrize("surrogate", ["latent", "raw"])
def test_a_collapsed_latent_box_restarts_from_uniform_designs_only_with_restart(
        tmp_path, surrogate) -> None:
    collapsing = {"length_init": 0.8, "length_min": 0.5, "failure_tolerance": 1}

    def after_a_failed_batch(restart: bool):
        opt = make_optimizer("labo", 185, 0, cache_dir=str(tmp_path), **TINY, **collapsing,
                             surrogate=surrogate, restart=restart)
        _told(opt, 8)
        X = opt.ask(2)
        opt.tell(X, np.full(2, opt.history.scores.min() - 1.0), PROBLEM.labels(X))
        return opt

    restarted, reset = after_a_failed_batch(True), after_a_failed_batch(False)
    assert (restarted.restarts, reset.restarts) == (1, 0)
    assert restarted.region.length == reset.region.length == 0.8
    assert restarted.in_initial_design and not reset.in_initial_design
    resumed = make_optimizer("labo", 185, 0, cache_dir=str(tmp_path), **TINY, **collapsing,
                             surrogate=surrogate, restart=True)
    resumed.load_state_dict(restarted.state_dict())
    np.testing.assert_array_equal(resumed.ask(2), restarted.ask(2))
    assert resumed.restarts == 1


def test_a_shortlist_of_every_candidate_picks_as_scoring_them_all(tmp_path) -> None:
    """The shortlist only drops candidates: one as long as the candidates reorders them,
    and the batch acquisition picks the same designs."""
    def asked(shortlist: int):
        opt = make_optimizer("labo", 185, 1, cache_dir=str(tmp_path), **TINY,
                             surrogate="raw", shortlist=shortlist)
        _told(opt, 8)
        return opt, opt.ask(2)

    _, every = asked(0)
    _, whole = asked(TINY["candidates"])
    np.testing.assert_array_equal(whole, every)
    _, short = asked(4)
    assert short.shape == (2, 185) and len(np.unique(short, axis=0)) == 2


def test_candidates_drawn_in_the_design_space_perturb_the_best_design(tmp_path) -> None:
    """With every candidate drawn in the design space, each proposal is the best design
    told with a few coordinates redrawn (TuRBO's candidates); decoded ones move them all."""
    def changed_coordinates(design_share: float) -> np.ndarray:
        opt = make_optimizer("labo", 185, 2, cache_dir=str(tmp_path), **TINY,
                             surrogate="raw", design_share=design_share)
        _told(opt, 8)
        best = opt.history.X[int(np.nanargmax(opt.history.scores))]
        return (opt.ask(2) != best).sum(axis=1)

    assert changed_coordinates(1.0).max() <= 60  # about 20 of 185 redrawn
    assert changed_coordinates(0.0).min() > 100  # a decoded design differs everywhere


def test_a_state_from_before_the_variants_loads_and_another_config_does_not(tmp_path) -> None:
    tiny = {k: v for k, v in TINY.items() if k != "candidates"}
    opt = make_optimizer("labo", 185, 0, cache_dir=str(tmp_path), **tiny)
    _told(opt, 8)
    state = opt.state_dict()
    state["config"] = {k: v for k, v in state["config"].items() if k not in LABO_ADDED}
    fresh = make_optimizer("labo", 185, 0, cache_dir=str(tmp_path), **tiny)
    fresh.load_state_dict(state)
    np.testing.assert_array_equal(fresh.ask(2), opt.ask(2))
    other = make_optimizer("labo", 185, 0, cache_dir=str(tmp_path), **tiny, surrogate="raw")
    with pytest.raises(ValueError, match=r"another config \(differs in \['surrogate'\]\)"):
        other.load_state_dict(state)


def test_configs_without_the_new_options_keep_their_digest() -> None:
    old = {"method": {"name": "labo", "options": {"kl_weight": 1e-4}}, "seed": 0}
    new = {"method": {"name": "labo", "options": {"kl_weight": 1e-4, **LABO_ADDED}}, "seed": 0}
    assert config_digest(old) == config_digest(new)
    changed = {"method": {"name": "labo", "options": {**new["method"]["options"],
                                                      "surrogate": "raw"}}, "seed": 0}
    assert config_digest(changed) != config_digest(old)


@pytest.mark.parametrize(("options", "message"), [
    ({"surrogate": "decoder"}, "surrogate must be one of latent, raw, got 'decoder'"),
    ({"rank_weight_k": 0.0}, "rank_weight_k must be > 0 or None"),
    ({"metric_weight": -1.0}, "metric_weight must be >= 0"),
    ({"candidates": 0}, "candidates must be > 0"),
    ({"shortlist": -1}, r"shortlist must be >= 0 \(0: no shortlist\)"),
    ({"design_share": 1.5}, r"design_share must be in \[0, 1\]"),
    ({"restart": True, "trust_region": False}, "restart needs trust_region=true"),
])
def test_bad_variant_options_are_refused_in_one_line(options, message) -> None:
    with pytest.raises(ValueError, match=message):
        LABOConfig(**options)
    assert LABOConfig().to_dict().items() >= LABO_ADDED.items()
