"""Infrastructure errors are not grasp failures: a trial that cannot run stops the run
(FAILED, resumable, one line) instead of being scored, and a resume redoes its batch."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from codesign.app import loop
from codesign.app.ledger import Ledger, Record
from codesign.sim import load_taskset

from .conftest import CHEAP_TRIALS, Store

SEEDED = ("taskset=smoke", *CHEAP_TRIALS, "executor=serial", "method=uniform", "budget=2",
          "batch=1", "seed=3", "tracking.experiment=infra",
          "executor.max_trials_per_worker=3")  # a fresh PyBullet client (file cache) per batch


@pytest.mark.slow
def test_a_missing_object_file_stops_the_run_and_a_resume_finishes_it(
        store: Store, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture) -> None:
    """The object's URDF vanishes after the first batch: the second is not recorded or told,
    the run is FAILED with a one-line message naming the task; put back, a resume evaluates
    the second batch and finishes with the first kept as it was."""
    task = load_taskset("smoke").train[0]
    urdf, aside = Path(task.sim_urdf_path), Path(task.sim_urdf_path + ".aside")
    tell = loop._tell

    def tell_then_lose_the_file(*args: object) -> None:
        tell(*args)
        urdf.rename(aside)

    monkeypatch.setattr(loop, "_tell", tell_then_lose_the_file)
    try:
        assert store.app(*SEEDED, out="infra") == 3
    finally:
        if aside.exists():
            aside.rename(urdf)
    monkeypatch.setattr(loop, "_tell", tell)
    (line,) = [t for t in capsys.readouterr().err.splitlines() if t.startswith("codesign:")]
    run_id = store.run_id("infra")
    assert line.startswith(f"codesign: error: run {run_id} stopped: evaluations 2-2 had 1 "
                           f"infrastructure error(s), first task {task.name}: trial raised")
    assert line.endswith(f"continue it with: python -m codesign resume={run_id}")
    run = store.client.get_run(run_id)
    assert run.info.status == "FAILED"
    history = store.client.get_metric_history(run_id, loop.INFRA_METRIC)
    assert sorted((m.step, m.value) for m in history) == [(1, 0.0), (2, 1.0)]
    first = Ledger.load(store.run_folder("infra") / "ledger", run_id).records
    assert [r.evaluation for r in first] == [1]

    assert store.app(*SEEDED, f"resume={run_id}", out="infra-resumed") == 0
    assert store.client.get_run(run_id).info.status == "FINISHED"
    done = Ledger.load(store.run_folder("infra-resumed") / "ledger", run_id).records
    assert [r.evaluation for r in done] == [1, 2] and done[0] == first[0]
    assert len(done[1].failures) == len(done[1].successes)
    assert all(f is None or "raised" not in f for r in done for f in r.failures)
    assert all((f is None) == bool(s) for r in done for f, s in zip(r.failures, r.successes,
                                                                      strict=True))


def test_old_batch_files_without_failures_are_read() -> None:
    data = {"evaluation": 1, "theta": [0.5], "score": 0.1, "cost": 1.0, "rejection": None,
            "successes": [1, 0], "success": {"overall": 0.5}}
    record = Record.from_json(json.loads(json.dumps(data)))
    assert record.failures == () and record.successes == (1, 0)
    assert Record.from_json({**data, "failures": [None, "dropped"]}).failures == (None, "dropped")
