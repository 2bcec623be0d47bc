"""The peers from other libraries (``method=tpe``, ``method=ngopt``) end to end: a real run
with the finger count fixed, stopped after its first batch and resumed from its record."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from codesign.design import DIM, decode
from codesign.optim import make_optimizer
from codesign.results.record import read
from codesign.run import job

from .conftest import SMOKE, Store


@pytest.mark.slow
@pytest.mark.parametrize("method", ["tpe", "ngopt"])
def test_a_peer_run_with_three_fingers_stops_and_resumes_where_it_was(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, method: str) -> None:
    store = Store(tmp_path)
    passed = iter([False, True])  # not at the job's start, then after the first batch
    with monkeypatch.context() as patched:
        patched.setattr(job, "_past", lambda deadline: next(passed, True))
        assert store.app(*SMOKE, f"method={method}", "fingers=3", "budget=4", "batch=2",
                         "seed=1", out="first") == 0
    (folder,) = (store.results / "codesign").iterdir()
    stopped = read(folder)
    assert (stopped.meta["status"], len(stopped.records)) == ("KILLED", 2)
    told, state = stopped.optimizer_state()
    assert told == 2 and state["method"] == method and len(state["log"]) == 2

    assert store.app(*SMOKE, f"method={method}", f"resume={folder}", out="again") == 0
    done = read(folder)
    assert done.meta["status"] == "FINISHED" and len(done.records) == 4
    assert done.records[:2] == stopped.records
    # the resumed run asked what the seeded optimizer asks after the first batch
    fresh = make_optimizer(method, DIM, 1, **state["config"])
    first = np.array([r.theta for r in stopped.records])
    np.testing.assert_array_equal(fresh.ask(2), first)
    fresh.tell(first, [r.score for r in stopped.records])
    np.testing.assert_array_equal(fresh.ask(2), [r.theta for r in done.records[2:]])
    assert {decode(np.array(r.theta), fingers=3).n_fingers for r in done.records} == {3}
    assert done.meta["final"]["fingers"] == 3
