"""The peers from other libraries: Optuna (``tpe``) and Nevergrad (``ngopt``), real ask/tell.

The interface every method shares (shapes, seeding, pending designs, start designs, a
resume after a ``torch.save`` round trip) is tested for them in ``test_registry.py``.
"""

from __future__ import annotations

import json

import nevergrad as ng
import numpy as np
import optuna
import pytest
from optuna.trial import TrialState

from codesign.optim import make_optimizer
from codesign.optim.synthetic import make_problem, run

DIM = 12
PROBLEM = make_problem("hartmann6", dim=DIM)
CHEAP = {"tpe": {"n_init": 4}, "ngopt": {"budget": 40}}
PEERS = tuple(CHEAP)


def _make(method: str, seed: int = 0, **options):
    return make_optimizer(method, DIM, seed, **{**CHEAP[method], **options})


def _scores(X: np.ndarray, rng: np.random.Generator) -> list[float | None]:
    """The problem's scores with one design in four rejected."""
    return [None if rng.random() < 0.25 else float(s) for s in PROBLEM(X)]


@pytest.mark.parametrize("method", PEERS)
def test_a_resume_after_every_batch_asks_what_an_uninterrupted_run_asks(method: str) -> None:
    rng_a, rng_b = np.random.default_rng(3), np.random.default_rng(3)
    alone, resumed = _make(method, seed=2), _make(method, seed=2)
    for size in (2, 3, 1, 2, 2, 4, 2, 2):
        X = alone.ask(size)
        alone.tell(X, _scores(X, rng_a))
        state = json.loads(json.dumps(resumed.state_dict(), default=lambda t: t.tolist()))
        fresh = _make(method, seed=2)
        fresh.load_state_dict(_as_tensors(state))
        resumed = fresh
        Y = resumed.ask(size)
        np.testing.assert_array_equal(X, Y)
        resumed.tell(Y, _scores(Y, rng_b))
    np.testing.assert_array_equal(alone.ask(3), resumed.ask(3))


def _as_tensors(state: dict) -> dict:
    """A JSON-decoded state with its logged arrays back as tensors."""
    import torch

    log = [{k: torch.tensor(v, dtype=torch.float64) for k, v in e.items()} for e in state["log"]]
    return {**state, "log": log}


@pytest.mark.parametrize("method", PEERS)
def test_a_log_that_does_not_replay_is_refused(method: str) -> None:
    opt = _make(method)
    X = opt.ask(2)
    opt.tell(X, PROBLEM(X))
    state = opt.state_dict()
    state["log"][0]["ask"] = state["log"][0]["ask"] * 0.5
    with pytest.raises(ValueError, match=f"the {method} log does not replay"):
        _make(method).load_state_dict(state)


@pytest.mark.parametrize("method", PEERS)
def test_a_log_made_on_another_cpu_replays_to_the_asks_of_an_uninterrupted_run(
    method: str,
) -> None:
    """Another CPU's float kernels move the logged designs in the last digits (injected
    here as a drift of 1e-12); the replay still tells each design through its handle."""
    rng = np.random.default_rng(5)
    alone = _make(method, seed=1)
    for size in (2, 2, 3):
        X = alone.ask(size)
        alone.tell(X, _scores(X, rng))
    state = alone.state_dict()
    drift = np.random.default_rng(6)
    for entry in state["log"]:
        key = "ask" if "ask" in entry else "tell"
        entry[key] = entry[key] + drift.choice([-1e-12, 1e-12], size=entry[key].shape)
    resumed = _make(method, seed=1)
    resumed.load_state_dict(state)
    np.testing.assert_array_equal(alone.ask(3), resumed.ask(3))


def test_tpe_tells_a_design_that_differs_in_the_last_digits_through_its_trial() -> None:
    opt = _make("tpe")
    X = opt.ask(2)
    opt.tell(X + 1e-9, [1.0, 2.0])
    assert [(t.state, t.value) for t in opt.study.trials] == [(TrialState.COMPLETE, 1.0),
                                                              (TrialState.COMPLETE, 2.0)]
    assert len(opt.pending) == 0


@pytest.mark.parametrize("method", PEERS)
def test_numpys_global_generator_neither_steers_nor_is_moved(method: str) -> None:
    asks = []
    for global_seed in (1, 2):
        np.random.seed(global_seed)
        before = np.random.get_state()[1].copy()
        opt = _make(method)
        run(opt, PROBLEM, 12, 2)
        assert np.array_equal(np.random.get_state()[1], before)
        asks.append(opt.ask(2))
    np.testing.assert_array_equal(*asks)


def test_tpe_runs_a_seeded_multivariate_tpe_study() -> None:
    opt = _make("tpe")
    sampler = opt.study.sampler
    assert isinstance(sampler, optuna.samplers.TPESampler)
    assert sampler._multivariate and sampler._n_startup_trials == 4
    X = opt.ask(3)
    opt.tell(X, PROBLEM(X))
    trials = opt.study.trials
    assert [t.state for t in trials] == [TrialState.COMPLETE] * 3
    assert [t.value for t in trials] == pytest.approx(PROBLEM(X).tolist())
    np.testing.assert_array_equal([[t.params[f"x{i:03d}"] for i in range(DIM)] for t in trials], X)


@pytest.mark.parametrize(("sampler", "cls"), [("gp", optuna.samplers.GPSampler),
                                              ("qmc", optuna.samplers.QMCSampler),
                                              ("random", optuna.samplers.RandomSampler)])
def test_tpe_runs_other_optuna_samplers(sampler: str, cls: type) -> None:
    opt = _make("tpe", sampler=sampler, n_init=3)
    assert isinstance(opt.study.sampler, cls)
    scores = run(opt, PROBLEM, 8, 2)
    assert len(scores) == 8 and len(opt.study.trials) == 8


def test_tpe_tells_rejected_designs_as_the_worst_score_or_as_failed_trials() -> None:
    worst = _make("tpe")
    X = worst.ask(4)
    worst.tell(X[:2], [None, 1.5])  # the batch's own simulated score counts
    worst.tell(X[2:], [0.5, None])
    assert [t.value for t in worst.study.trials] == [1.5, 1.5, 0.5, 0.5]
    first = _make("tpe")
    X = first.ask(2)
    first.tell(X, [None, None])  # nothing simulated yet: nothing to be worse than
    assert [t.state for t in first.study.trials] == [TrialState.FAIL] * 2
    excluded = _make("tpe", rejected="exclude")
    X = excluded.ask(2)
    excluded.tell(X, [2.0, None])
    assert [t.state for t in excluded.study.trials] == [TrialState.COMPLETE, TrialState.FAIL]


def test_tpe_records_a_design_it_did_not_ask_and_drops_the_oldest_pending() -> None:
    opt = _make("tpe")
    asked = opt.ask(2)
    given = np.full((1, DIM), 0.25)
    opt.tell(np.vstack([asked[1:], given]), [1.0, 2.0])  # asked[0] is never told
    states = [(t.number, t.state, t.value) for t in opt.study.trials]
    assert states == [(0, TrialState.FAIL, None), (1, TrialState.COMPLETE, 1.0),
                      (2, TrialState.COMPLETE, 2.0)]
    assert opt.study.trials[2].params["x000"] == 0.25 and len(opt.pending) == 0


def test_ngopt_picks_cma_at_the_apps_dimension_budget_and_batch() -> None:
    opt = make_optimizer("ngopt", 185, 0)
    assert isinstance(opt.optimizer, ng.optimizers.NGOpt)
    assert (opt.optimizer.budget, opt.optimizer.num_workers) == (200, 2)
    opt.ask(2)
    assert "CMA" in type(opt.optimizer.optim._optim).__name__  # inside NGOpt's MetaModel


def test_ngopt_sigma_sets_the_spread_of_the_first_population() -> None:
    spread = {}
    for sigma in (0.5, None):  # None: Nevergrad's 1/6, times 0.15 in its CMA-ES
        X = make_optimizer("ngopt", 185, 0, sigma=sigma).ask(19)
        spread[sigma] = X.std(0).mean()
        assert np.abs(X.mean(0) - 0.5).max() < 6 * spread[sigma]  # around the centre
    assert spread[0.5] == pytest.approx(0.075, rel=0.1)
    assert spread[None] == pytest.approx(0.025, rel=0.1)


def test_ngopt_tells_minus_the_score_and_rejected_designs_by_the_rule() -> None:
    opt = _make("ngopt")
    X = opt.ask(3)
    opt.tell(X, [1.0, None, 3.0])
    assert opt.optimizer.num_tell == 3
    losses = sorted(v.mean for v in opt.optimizer.archive.values())
    assert losses == [-3.0, -1.0, -1.0]
    excluded = _make("ngopt", rejected="exclude")
    X = excluded.ask(3)
    excluded.tell(X, [1.0, None, 3.0])
    assert excluded.optimizer.num_tell == 2


def test_ngopt_runs_another_nevergrad_optimizer_and_names_unknown_ones() -> None:
    opt = _make("ngopt", optimizer="TwoPointsDE")
    assert opt.optimizer.name == "TwoPointsDE"
    assert len(run(opt, PROBLEM, 8, 2)) == 8
    with pytest.raises(ValueError, match="'Nope' is not a Nevergrad optimizer"):
        _make("ngopt", optimizer="Nope")


@pytest.mark.parametrize(("method", "options", "message"), [
    ("tpe", {"sampler": "cmaes"}, "TPEConfig.sampler must be one of tpe, gp, qmc, random"),
    ("tpe", {"rejected": "skip"}, "TPEConfig.rejected must be one of worst, exclude"),
    ("tpe", {"n_init": 0}, "TPEConfig.n_init must be > 0"),
    ("ngopt", {"num_workers": 0}, "NGOptConfig.num_workers must be > 0"),
    ("ngopt", {"budget": None}, "NGOptConfig.budget must be int"),
    ("ngopt", {"sigma": 0.0}, "NGOptConfig.sigma must be > 0 or None"),
])
def test_bad_options_are_named(method: str, options: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        make_optimizer(method, DIM, 0, **options)


@pytest.mark.parametrize("method", PEERS)
def test_the_peers_close_in_on_a_maximum(method: str) -> None:
    """On a sphere (maximum 0 at x = 0.3) the later designs beat the first ones and
    uniform search: the score reaches the library with the right sign."""

    def drive(opt) -> np.ndarray:
        scores = []
        for _ in range(40):
            X = opt.ask(2)
            y = -((X - 0.3) ** 2).sum(1)
            opt.tell(X, y)
            scores += y.tolist()
        return np.asarray(scores)

    peer = drive(_make(method, budget=80) if method == "ngopt" else _make(method))
    uniform = drive(make_optimizer("uniform", DIM, 0))
    assert peer[40:].mean() > peer[:20].mean() and peer.max() > uniform.max()
