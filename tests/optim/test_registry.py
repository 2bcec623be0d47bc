"""The common interface, run for every method with cheap settings on a small cube."""

from __future__ import annotations

import io

import numpy as np
import pytest
import torch

from codesign.optim import OPTIMIZERS, StartFrom, make_optimizer
from codesign.optim.synthetic import make_problem

DIM = 185
CHEAP = {
    "uniform": {},
    "cmaes": {"popsize": 4},
    "bo": {"n_init": 4, "num_restarts": 2, "raw_samples": 32},
    "turbo": {"n_init": 4, "num_restarts": 2, "raw_samples": 32, "failure_tolerance": 1},
    "labo": {
        "n_init": 4,
        "num_restarts": 2,
        "raw_samples": 32,
        "latent_dim": 4,
        "pretrain_samples": 256,
        "pretrain_steps": 100,
        "train_steps": 20,
    },
    "tpe": {"n_init": 4},
    "ngopt": {},
    "structured": {"n_init": 4, "n_candidates": 64, "restart_candidates": 64,
                   "failure_tolerance": 1},
}
PROBLEM = make_problem("hartmann6", dim=DIM)


def _make(method: str, seed: int = 0):
    return make_optimizer(method, DIM, seed, **CHEAP[method])


def _drive(opt, rounds: int, n: int = 3, rng_seed: int = 0) -> list[np.ndarray]:
    """Ask/tell ``rounds`` times, rejecting one design in three; returns the asks."""
    rng = np.random.default_rng(rng_seed)
    asks = []
    for _ in range(rounds):
        X = opt.ask(n)
        scores = [None if rng.random() < 1 / 3 else float(s) for s in PROBLEM(X)]
        opt.tell(X, scores, PROBLEM.labels(X))
        asks.append(X)
    return asks


def test_registry_names_the_methods() -> None:
    assert OPTIMIZERS == ("uniform", "cmaes", "bo", "turbo", "labo", "tpe", "ngopt",
                          "structured")
    assert set(CHEAP) == set(OPTIMIZERS)


@pytest.mark.parametrize("method", OPTIMIZERS)
def test_asks_have_the_right_shape_and_lie_in_the_cube(method: str) -> None:
    opt = _make(method)
    for n in (1, 5, 2, 3, 4):
        X = opt.ask(n)
        assert X.shape == (n, DIM) and X.dtype == np.float64
        assert X.min() >= 0.0 and X.max() <= 1.0
        opt.tell(X, PROBLEM(X), PROBLEM.labels(X))


@pytest.mark.parametrize("method", OPTIMIZERS)
def test_same_seed_and_data_give_the_same_asks(method: str) -> None:
    first, second = _drive(_make(method), 4), _drive(_make(method), 4)
    for a, b in zip(first, second, strict=True):
        np.testing.assert_array_equal(a, b)
    other = _drive(_make(method, seed=1), 4)
    assert not np.array_equal(first[-1], other[-1])


@pytest.mark.parametrize("method", OPTIMIZERS)
def test_state_round_trip_through_torch_save_resumes_the_same_asks(method: str) -> None:
    opt = _make(method)
    _drive(opt, 3)
    X = opt.ask(3)
    opt.tell(X[:2], PROBLEM(X[:2]), PROBLEM.labels(X[:2]))  # one design stays pending
    buffer = io.BytesIO()
    torch.save(opt.state_dict(), buffer)
    buffer.seek(0)
    state = torch.load(buffer, weights_only=True)
    fresh = _make(method)
    fresh.load_state_dict(state)
    for a, b in zip(_drive(opt, 3, rng_seed=5), _drive(fresh, 3, rng_seed=5), strict=True):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("method", OPTIMIZERS)
def test_rejected_designs_are_accepted_even_a_whole_batch(method: str) -> None:
    opt = _make(method)
    X = opt.ask(4)
    opt.tell(X, [None] * 4)
    X = opt.ask(4)
    opt.tell(X, [1.0, None, 0.5, None], PROBLEM.labels(X))
    _drive(opt, 3)
    assert opt.ask(2).shape == (2, DIM)


@pytest.mark.parametrize("method", OPTIMIZERS)
def test_bad_input_raises_clear_errors(method: str) -> None:
    opt = _make(method)
    X = opt.ask(2)
    cases = [
        (lambda: opt.ask(0), "n must be a positive int"),
        (lambda: opt.tell(X[:, :3], [1.0, 2.0]), r"X must have shape \(n, 185\)"),
        (lambda: opt.tell(X, [1.0]), r"scores must have shape \(2,\)"),
        (lambda: opt.tell(X, [1.0, float("nan")]), "NaN"),
        (lambda: opt.tell(X, [1.0, 2.0], np.ones((3, 2))), "labels must have shape"),
    ]
    for call, message in cases:
        with pytest.raises(ValueError, match=message):
            call()
    other = "uniform" if method != "uniform" else "bo"
    with pytest.raises(ValueError, match="state is for"):
        opt.load_state_dict(_make(other).state_dict())
    with pytest.raises(ValueError, match="state is for"):
        make_optimizer(method, DIM + 1, 0, **CHEAP[method]).load_state_dict(opt.state_dict())


def test_state_from_another_config_is_refused() -> None:
    state = make_optimizer("bo", DIM, 0, beta=1.0).state_dict()
    with pytest.raises(ValueError, match=r"another config \(differs in \['beta'\]\)"):
        make_optimizer("bo", DIM, 0, beta=2.0).load_state_dict(state)


def test_unknown_method_or_option_is_named() -> None:
    known = "uniform, cmaes, bo, turbo, labo, tpe, ngopt"
    with pytest.raises(ValueError, match=f"unknown optimizer 'sgd'; known: {known}"):
        make_optimizer("sgd", DIM, 0)
    with pytest.raises(ValueError, match=r"unknown option\(s\) beta.*allowed: popsize"):
        make_optimizer("cmaes", DIM, 0, beta=2.0)
    with pytest.raises(ValueError, match=r"unknown option\(s\) sigma0 for BOConfig"):
        make_optimizer("bo", DIM, 0, sigma0=0.3)
    with pytest.raises(ValueError, match=r"unknown option\(s\) preset for UniformConfig"):
        make_optimizer("uniform", DIM, 0, preset="fast")
    with pytest.raises(ValueError, match="BOConfig.acquisition must be one of qlognei, qucb"):
        make_optimizer("bo", DIM, 0, acquisition="ei")
    with pytest.raises(ValueError, match="TuRBOConfig needs 0 < length_min < length_init"):
        make_optimizer("turbo", DIM, 0, length_min=0.9)
    with pytest.raises(ValueError, match="BOConfig.kernel must be one of default, matern"):
        make_optimizer("bo", DIM, 0, kernel="rbf")
    with pytest.raises(ValueError, match="dim must be a positive int"):
        make_optimizer("uniform", 0, 0)
    with pytest.raises(ValueError, match="seed must be a non-negative int"):
        make_optimizer("uniform", DIM, -1)


@pytest.mark.parametrize("method", OPTIMIZERS)
def test_pending_designs_are_not_proposed_again(method: str) -> None:
    opt = _make(method)
    _drive(opt, 2)
    first, second = opt.ask(2), opt.ask(2)  # two asks without a tell in between
    # LABO's pending set acts in its latent space; its tiny networks here decode distinct
    # latents to nearby designs
    tolerance = 1e-5 if method == "labo" else 1e-3
    assert np.abs(first[:, None] - second[None]).max(-1).min() > tolerance
    opt.tell(np.vstack([first, second]), PROBLEM(np.vstack([first, second])))
    assert opt.ask(1).shape == (1, DIM)


@pytest.mark.parametrize("method", OPTIMIZERS)
def test_a_start_from_given_designs_asks_them_first_and_resumes(method: str) -> None:
    given = np.full((3, DIM), 0.5)
    opt = StartFrom(_make(method), given)
    X = opt.ask(2)
    np.testing.assert_array_equal(X, given[:2])
    opt.tell(X, PROBLEM(X), PROBLEM.labels(X))
    mixed = opt.ask(2)
    np.testing.assert_array_equal(mixed[0], given[2])
    assert not np.array_equal(mixed[1], given[2])
    opt.tell(mixed, PROBLEM(mixed), PROBLEM.labels(mixed))
    fresh = StartFrom(_make(method), given)
    fresh.load_state_dict(opt.state_dict())
    np.testing.assert_array_equal(fresh.ask(2), opt.ask(2))
    with pytest.raises(ValueError, match="other start designs"):
        StartFrom(_make(method), given[:1]).load_state_dict(opt.state_dict())
    with pytest.raises(ValueError, match=r"start designs must have shape \(m, 185\)"):
        StartFrom(_make(method), given[:, :3])
