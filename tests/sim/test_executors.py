"""Executors and the evaluator: serial, process and Ray give the same records; workers
outlive a batch (until their trial limit); crashes and hung trials become infrastructure
errors; no hand file is left behind."""

from __future__ import annotations

import multiprocessing
import os
import signal
import tempfile
import threading
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from codesign.design import DIM, decode, reference_design, reference_theta
from codesign.sim import Evaluator, evaluate, get_protocol, load_taskset, make_executor
from codesign.sim import executors as executors_module
from codesign.sim.executors import ProcessExecutor, SerialExecutor, TrialJob
from codesign.sim.scene import hand_file

FAST = get_protocol("fast")


@pytest.fixture(scope="module")
def smoke():
    return load_taskset("smoke")


def _random_feasible(seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    while True:
        theta = rng.random(DIM)
        if decode(theta).rejection is None:
            return theta


def test_executors_agree(smoke) -> None:
    thetas = [reference_theta(), _random_feasible(2), _random_feasible(3)]
    serial = evaluate(thetas, smoke.train, "fast", executor="serial")
    process = evaluate(thetas, smoke.train, "fast", executor="process", workers=2)
    assert [e.trials for e in serial] == [e.trials for e in process]


def test_ray_executor_agrees_and_cancels_a_trial_past_its_deadline(smoke) -> None:
    """Ray gives the serial records; a paper trial under a 0.5 s deadline is cancelled (its
    worker killed) and recorded as an infrastructure error; Ray then goes on as before.
    (``rapid`` trials: the executors run any protocol the same way.)"""
    thetas = [reference_theta(), _random_feasible(4)]
    serial = evaluate(thetas, smoke.train, "rapid")
    with make_executor("ray", workers=2) as ray_executor:
        remote = evaluate(thetas, smoke.train, "rapid", executor=ray_executor)
        hurried = replace(get_protocol("paper"), trial_deadline=0.5)
        [late] = ray_executor.run([TrialJob(reference_theta(), None, smoke.train[0], hurried, 0)])
        [again] = evaluate(thetas[:1], smoke.train, "rapid", executor=ray_executor)
    assert [e.trials for e in serial] == [e.trials for e in remote]
    assert late.infra_error and late.failure.startswith("trial ran past protocol.trial_deadline")
    assert again.trials == serial[0].trials


def test_one_evaluator_per_run_keeps_its_workers(smoke) -> None:
    """An evaluator built once runs every batch (and the novel tasks) on the same worker
    processes; the results match the serial executor's; closing it stops them."""
    thetas = [reference_theta(), _random_feasible(5)]
    serial = evaluate(thetas, smoke.train, "fast")
    with Evaluator(smoke.train, "fast", "process", workers=2) as evaluator:
        first = evaluator(thetas[:1])
        workers = {p.pid for p in multiprocessing.active_children()}
        second = evaluator(np.stack(thetas[1:]))
        on_test = evaluator(thetas[:1], smoke.test)
        assert workers and workers <= {p.pid for p in multiprocessing.active_children()}
    assert not workers & {p.pid for p in multiprocessing.active_children()}
    assert [e.trials for e in first + second] == [e.trials for e in serial]
    assert on_test[0].trials == serial[0].trials  # smoke's test tasks are its training tasks


def test_an_executor_passed_in_is_left_open(smoke) -> None:
    with SerialExecutor() as executor:
        evaluate([reference_theta()], smoke.train[:1], "fast", executor=executor)
        assert executor._worker is not None  # still usable by its owner
        [again] = evaluate([reference_theta()], smoke.train[:1], "fast", executor=executor)
    assert executor._worker is None and again.trials[0].success


def test_worker_killed_mid_trial_is_recovered(smoke) -> None:
    """SIGKILL a pool worker while it runs: the trial is re-run and nothing is lost."""
    thetas = [reference_theta()] * 2
    expected = evaluate(thetas, smoke.train, "paper")
    results = {}

    def run() -> None:
        results["evals"] = evaluate(thetas, smoke.train, "paper", executor="process", workers=2,
                                    start_method="fork")

    thread = threading.Thread(target=run)
    thread.start()
    deadline = time.time() + 30
    while not multiprocessing.active_children() and time.time() < deadline:
        time.sleep(0.05)
    time.sleep(1.0)  # let the workers get into their first trials
    victim = multiprocessing.active_children()[0]
    os.kill(victim.pid, signal.SIGKILL)
    thread.join(timeout=120)
    assert [e.trials for e in results["evals"]] == [e.trials for e in expected]


def _crash_on_lateral(self, job):  # runs inside a forked worker
    if job.task.grasp_type == "lateral":
        os._exit(3)
    return _ORIGINAL_RUN(self, job)


_ORIGINAL_RUN = executors_module.TrialWorker.run


def test_trial_that_always_kills_its_worker_is_recorded(smoke, monkeypatch) -> None:
    monkeypatch.setattr(executors_module.TrialWorker, "run", _crash_on_lateral)
    jobs = [TrialJob(reference_theta(), None, task, FAST, 0) for task in smoke.train]
    with ProcessExecutor(2, start_method="fork") as executor:
        records = executor.run(jobs)
    assert len(records) == len(jobs)
    for job, rec in zip(jobs, records, strict=True):
        if job.task.grasp_type == "lateral":
            assert not rec.success and rec.failure.startswith("worker process died")
            assert rec.reward == FAST.worst_reward and rec.steps == 0 and rec.infra_error
        else:
            assert rec.failure is None and rec.success and not rec.infra_error


def _hang_on_lateral(self, job):  # runs inside a forked worker
    if job.task.grasp_type == "lateral":
        time.sleep(3600)
    return _ORIGINAL_RUN(self, job)


def test_a_trial_past_its_deadline_is_an_infra_error_and_the_pool_goes_on(smoke,
                                                                           monkeypatch) -> None:
    """A hung trial: its worker is killed at the deadline, the trial recorded as an
    infrastructure error, the others as usual, and the executor keeps working."""
    monkeypatch.setattr(executors_module.TrialWorker, "run", _hang_on_lateral)
    protocol = replace(get_protocol("rapid"), trial_deadline=12.0)
    jobs = [TrialJob(reference_theta(), None, task, protocol, 0) for task in smoke.train]
    with ProcessExecutor(2, start_method="fork") as executor:
        started = time.monotonic()
        records = executor.run(jobs)
        took = time.monotonic() - started
        again = executor.run(jobs[:1])
    assert took < 60, "not stalled by the hung trial"
    for job, rec in zip(jobs, records, strict=True):
        if job.task.grasp_type == "lateral":
            assert rec.infra_error and not rec.success
            assert rec.failure.startswith("trial ran past protocol.trial_deadline (12 s)")
        else:
            assert not rec.infra_error and rec.steps > 0
    assert again == records[:1]


class _Interrupted(Exception):
    pass


def test_a_stop_while_a_trial_hangs_kills_the_workers(smoke, monkeypatch) -> None:
    """SIGTERM or Ctrl-C (here an alarm that raises) during a hung batch: the call ends at
    once and leaves no worker behind, though the trial has no deadline."""
    monkeypatch.setattr(executors_module.TrialWorker, "run", _hang_on_lateral)
    protocol = replace(FAST, trial_deadline=0)
    job = TrialJob(reference_theta(), None, smoke.train[-1], protocol, 0)
    assert job.task.grasp_type == "lateral"

    def interrupt(signum, frame):
        raise _Interrupted

    previous = signal.signal(signal.SIGALRM, interrupt)
    executor = ProcessExecutor(1, start_method="fork")
    try:
        signal.alarm(3)
        with pytest.raises(_Interrupted):
            executor.run([job])
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)
    assert executor._pool is None and not multiprocessing.active_children()


def test_bad_deadline_is_refused() -> None:
    with pytest.raises(ValueError, match="protocol.trial_deadline must be >= 0 s"):
        get_protocol("fast", trial_deadline=-1)


def test_workers_are_replaced_after_their_trials(smoke) -> None:
    """Serial: a fresh PyBullet client after max_trials_per_worker trials; process: a
    fresh worker process; the records do not change."""
    jobs = [TrialJob(reference_theta(), None, task, FAST, 0) for task in smoke.train[:2]]
    with SerialExecutor(max_trials_per_worker=1) as serial:
        expected = serial.run(jobs[:1])
        first = serial._worker
        assert serial.run(jobs[:1]) == expected and serial._worker is not first
    with ProcessExecutor(1, "forkserver", max_trials_per_worker=1) as pool:
        assert pool.run(jobs[:1]) == expected
        before = {p.pid for p in multiprocessing.active_children()}
        assert pool.run(jobs[:1]) == expected
        assert not before & {p.pid for p in multiprocessing.active_children()}
    with pytest.raises(ValueError, match="max_trials_per_worker needs the forkserver or spawn"):
        ProcessExecutor(1, "fork", max_trials_per_worker=1)
    with pytest.raises(ValueError, match="max_trials_per_worker must be >= 0"):
        make_executor("serial", max_trials_per_worker=-1)


def test_a_hand_file_exists_only_while_it_is_loaded() -> None:
    urdf = reference_design().to_urdf()
    with hand_file(urdf) as path:
        assert Path(path).read_text() == urdf and Path(path).name.endswith(".urdf")
    assert not Path(path).exists() and not Path(path).parent.exists()


@pytest.mark.parametrize("executor", ["serial", "process"])
def test_no_hand_file_is_left_behind(smoke, monkeypatch, tmp_path, executor) -> None:
    """Trials in this process and in forked workers leave the temporary folder as it was."""
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    evaluate([reference_theta(), _random_feasible(6)], smoke.train, "rapid", executor=executor,
             workers=2, start_method="fork")
    assert list(tmp_path.iterdir()) == []


def test_bad_executor_arguments() -> None:
    with pytest.raises(ValueError, match="unknown executor 'gpu'"):
        make_executor("gpu")
    with pytest.raises(ValueError, match="workers must be >= 1, got 0"):
        make_executor("process", workers=0)
    with pytest.raises(ValueError, match="unknown start method 'teleport'"):
        make_executor("process", start_method="teleport")
