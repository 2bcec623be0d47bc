"""Infrastructure errors are not grasp failures: a trial that cannot run stops the run
(FAILED, resumable, one line) instead of being scored, and a resume redoes its batch."""

from __future__ import annotations

import json
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from codesign.app import loop
from codesign.app.ledger import Ledger, Record
from codesign.design import Design, reference_design, reference_theta
from codesign.results.record import read as read_record
from codesign.run.job import ATTEMPTS_KEY
from codesign.sim import Simulator, Task, executors, load_taskset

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


SMALL = ("taskset=smoke", "protocol=rapid", "method=uniform", "batch=1", "seed=3",
         "method.start=[reference]")  # evaluation 1: the reference design
_RUN_TRIAL = executors.TrialWorker.run
_SIMULATE = Simulator.run


def _error_line(capsys: pytest.CaptureFixture) -> str:
    (line,) = [t for t in capsys.readouterr().err.splitlines() if t.startswith("codesign:")]
    return line


@pytest.mark.slow
def test_a_design_that_always_breaks_a_trial_is_scored_after_its_retries(
        store: Store, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture) -> None:
    """Every design but the reference makes the first task's trial raise: evaluation 2
    stops the run (FAILED, resumable); resumed with executor.max_infra_retries=1 it raises
    again and is scored as a failed trial (reason kept, flagged, counted), and the run goes
    on instead of stopping there on every resume, to evaluation 3, a new design, whose
    first error stops it again."""
    task = load_taskset("smoke").train[0]
    reference = reference_design().to_urdf()

    def poisoned(sim: Simulator, design: Design, on: Task, *args: object, **kwargs: object):
        if on.name == task.name and design.to_urdf() != reference:
            raise RuntimeError("poisoned design")
        return _SIMULATE(sim, design, on, *args, **kwargs)

    monkeypatch.setattr(Simulator, "run", poisoned)
    retry = (*SMALL, "executor=serial", "budget=3", "tracking.experiment=retries",
             "executor.max_infra_retries=1")
    assert store.app(*retry, out="retries") == 3
    run_id = store.run_id("retries")
    assert _error_line(capsys).startswith(
        f"codesign: error: run {run_id} stopped: evaluations 2-2 had 1 infrastructure "
        f"error(s), first task {task.name}: trial raised RuntimeError: poisoned design (a "
        "trial failing so 2 times is scored as failed: executor.max_infra_retries=1); nothing "
        "of that batch was recorded (the run is FAILED); ")
    assert store.client.get_run(run_id).info.status == "FAILED"

    assert store.app(*retry, f"resume={run_id}", out="retries-resumed") == 3
    assert "stopped: evaluations 3-3 had 1 infrastructure error(s)" in _error_line(capsys)
    first, second = Ledger.load(store.run_folder("retries-resumed") / "ledger", run_id).records
    assert first.infra_errors == () and np.allclose(first.theta, reference_theta())
    assert second.infra_errors == (0,) and second.successes[0] == 0
    assert second.failures[0] == "trial raised RuntimeError: poisoned design"
    history = store.client.get_metric_history(run_id, loop.INFRA_METRIC)
    assert sorted((m.step, m.value) for m in history) == [(1, 0.0), (2, 1.0), (2, 1.0),
                                                           (3, 1.0)]
    attempts = read_record(store.results / "retries" / run_id).meta[ATTEMPTS_KEY]
    assert [(a["task"], a["where"]) for a in attempts] == [
        (task.name, f"evaluations {n}-{n}") for n in (2, 2, 3)]
    assert attempts[0]["design"] == attempts[1]["design"] != attempts[2]["design"]


@pytest.mark.slow
def test_a_hung_trial_on_the_serial_executor_stops_the_run_at_its_deadline(
        store: Store, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture) -> None:
    """Serial executor, the lateral trial hangs: at protocol.trial_deadline it is an
    infrastructure error and the run stops FAILED and resumable, with one line. (The
    deadline is applied to the hung trial alone, so that no real trial of a loaded machine
    can pass it.)"""
    def hang_on_lateral(worker: executors.TrialWorker, job: executors.TrialJob):
        if job.task.grasp_type == "lateral":
            time.sleep(3600)  # interrupted at the deadline
        return _RUN_TRIAL(worker, job)

    timed = executors.SerialExecutor._run_timed

    def deadline_on_lateral_only(executor: executors.SerialExecutor,
                                 worker: executors.TrialWorker, job: executors.TrialJob):
        if job.task.grasp_type != "lateral":
            job = replace(job, protocol=replace(job.protocol, trial_deadline=0.0))
        return timed(executor, worker, job)

    monkeypatch.setattr(executors.TrialWorker, "run", hang_on_lateral)
    monkeypatch.setattr(executors.SerialExecutor, "_run_timed", deadline_on_lateral_only)
    assert store.app(*SMALL, "executor=serial", "budget=1", "+protocol.overrides.trial_deadline=8",
                     "tracking.experiment=serial-deadline", out="serial-deadline") == 3
    run_id = store.run_id("serial-deadline")
    line = _error_line(capsys)
    assert "evaluations 1-1 had 1 infrastructure error(s), first task lateral/" in line
    assert ": trial ran past protocol.trial_deadline (8 s); the trial was interrupted" in line
    assert line.endswith(f"continue it with: python -m codesign resume={run_id}")
    assert store.client.get_run(run_id).info.status == "FAILED"
    assert Ledger.load(store.run_folder("serial-deadline") / "ledger", run_id).records == []


@pytest.mark.slow
@pytest.mark.xdist_group("ray")  # one local Ray at a time under pytest -n
def test_a_ray_cluster_vanishing_mid_batch_stops_the_run_in_one_line(
        store: Store, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture) -> None:
    """A real local Ray (started by the executor) shut down after the first trial of the
    second batch came back, two more to run: the driver has lost its cluster, and the run
    ends FAILED with one line (exit status 3), the first batch kept (a resume of a run
    stopped so is tested above)."""
    import ray

    get, tell, vanish = ray.get, loop._tell, []

    def tell_then_arm(*args: object) -> None:
        tell(*args)
        vanish.append(True)

    def get_then_vanish(*args: object, **kwargs: object):
        result = get(*args, **kwargs)
        if vanish and ray.is_initialized():
            ray.shutdown()
        return result

    monkeypatch.setattr(loop, "_tell", tell_then_arm)
    monkeypatch.setattr(ray, "get", get_then_vanish)
    assert store.app(*SMALL, "budget=2", "tracking.experiment=ray-vanish", "executor=ray",
                     "executor.workers=1", out="ray-vanish") == 3
    monkeypatch.setattr(loop, "_tell", tell)
    run_id = store.run_id("ray-vanish")
    line = _error_line(capsys)
    assert line.startswith(f"codesign: error: run {run_id} stopped: evaluations 2-2 lost its "
                           "executor: the Ray cluster started here is gone or unreachable "
                           "(RaySystemError: System error: this driver lost its Ray session "
                           "while trials ran); nothing of that batch was recorded")
    assert line.endswith(f"continue it with: python -m codesign resume={run_id}")
    assert store.client.get_run(run_id).info.status == "FAILED"
    (kept,) = Ledger.load(store.run_folder("ray-vanish") / "ledger", run_id).records
    assert kept.evaluation == 1 and np.allclose(kept.theta, reference_theta())


def test_old_batch_files_without_failures_are_read() -> None:
    data = {"evaluation": 1, "theta": [0.5], "score": 0.1, "cost": 1.0, "rejection": None,
            "successes": [1, 0], "success": {"overall": 0.5}}
    record = Record.from_json(json.loads(json.dumps(data)))
    assert record.failures == () and record.successes == (1, 0)
    assert Record.from_json({**data, "failures": [None, "dropped"]}).failures == (None, "dropped")
