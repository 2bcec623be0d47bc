"""Resume state as strict JSON: every optimizer round-trips, and nothing else is accepted."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from codesign.app import state
from codesign.optim import make_optimizer

from .conftest import TINY_LABO

OPTIONS = {"uniform": {}, "cmaes": {}, "bo": {"n_init": 2, "num_restarts": 2, "raw_samples": 64},
           "labo": {o.split("=")[0].removeprefix("method.options."): int(o.split("=")[1])
                    for o in TINY_LABO[1:]}}


@pytest.mark.parametrize("method", list(OPTIONS))
def test_every_optimizer_resumes_from_json_state(method: str) -> None:
    """A fresh optimizer loaded from the JSON state asks exactly what the original asks."""
    original = make_optimizer(method, 185, 1, **OPTIONS[method])
    rng = np.random.default_rng(0)
    for _ in range(3):
        X = original.ask(2)
        original.tell(X, list(rng.random(2)), (rng.random((2, 3)) > 0.5).astype(float))
    text = state.dumps("run-a", 6, original.state_dict())
    json.loads(text, parse_constant=lambda c: pytest.fail(f"non-standard JSON {c}"))
    told, saved = state.loads(text, "run-a")
    fresh = make_optimizer(method, 185, 1, **OPTIONS[method])
    fresh.load_state_dict(saved)
    assert told == 6 and np.array_equal(fresh.ask(2), original.ask(2))


def test_values_json_lacks_round_trip_exactly() -> None:
    matrix = torch.arange(6, dtype=torch.float32).reshape(2, 3)
    value = {0: {"step": torch.tensor(3.0), "m": matrix},
             "betas": (0.9, 0.999), "nan": float("nan"), "inf": -float("inf"),
             "__tensor__": "a key that looks like a marker", "empty": torch.zeros(0, 4),
             "array": np.array([[1, 2]], dtype=np.int64),
             "bf16": torch.ones(2, dtype=torch.bfloat16),
             "np": np.float32(0.5), "nested": [None, True, "x", (1, [2.5])]}
    back = state.decode(json.loads(json.dumps(state.encode(value), allow_nan=False)))
    assert set(back) == set(value) and back["betas"] == (0.9, 0.999)
    assert torch.equal(back[0]["m"], value[0]["m"]) and back[0]["step"].shape == ()
    assert back["empty"].shape == (0, 4) and back["bf16"].dtype == torch.bfloat16
    assert np.isnan(back["nan"]) and back["inf"] == -np.inf
    assert back["__tensor__"] == value["__tensor__"] and back["np"] == 0.5
    assert back["nested"] == [None, True, "x", (1, [2.5])]
    assert back["array"].dtype == np.int64 and back["array"].tolist() == [[1, 2]]


@pytest.mark.parametrize(("text", "reason"), [
    ('{"format": "codesign-state/1", "run_id": "run-a", "evaluations": 2, "state": {"x": {"__te',
     "not complete JSON"),
    ('{"format": "codesign-state/1", "run_id": "run-b", "evaluations": 2, "state": {}}',
     "state of run 'run-b'"),
    ('{"format": "other", "run_id": "run-a", "evaluations": 2, "state": {}}', "not a codesign"),
    ('{"format": "codesign-state/1", "run_id": "run-a", "evaluations": 2, "state": '
     '{"w": {"__tensor__": {"dtype": "object", "shape": [1], "data": ""}}}}', "not allowed"),
    ('{"format": "codesign-state/1", "run_id": "run-a", "evaluations": 2, "state": '
     '{"w": {"__tensor__": {"dtype": "float32", "shape": [3], "data": "AAAAAA=="}}}}',
     "holds 4 bytes"),
    ('{"format": "codesign-state/1", "run_id": "run-a", "evaluations": NaN, "state": {}}',
     "non-standard"),
])
def test_anything_else_is_refused(text: str, reason: str) -> None:
    with pytest.raises(state.StateError, match=reason):
        state.loads(text, "run-a")


def test_what_cannot_be_written_is_named() -> None:
    with pytest.raises(TypeError, match=r"state\.model\[1\]: a set"):
        state.encode({"model": [1, {2}]})
