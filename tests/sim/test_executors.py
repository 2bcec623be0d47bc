"""Executors and the evaluator: serial, process and Ray give the same records; workers
outlive a batch (until their trial limit); crashes and hung trials become infrastructure
errors; no hand file is left behind."""

from __future__ import annotations

import multiprocessing
import os
import signal
import sys
import tempfile
import threading
import time
import types
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from codesign.design import random_feasible, reference_design, reference_theta
from codesign.sim import Evaluator, evaluate, get_protocol, make_executor
from codesign.sim import executors as executors_module
from codesign.sim.executors import ProcessExecutor, SerialExecutor, TrialJob
from codesign.sim.scene import hand_file

FAST = get_protocol("fast")
#: Seconds after which a test waiting on a worker or a thread counts it as hung: a guard far
#: above any real duration, never a verdict on speed (slowness is injected: a trial that
#: blocks until it is killed).
HANG_S = 900.0


def _children() -> set[int]:
    """The pids of this process's live child processes."""
    return {p.pid for p in multiprocessing.active_children()}


def test_executors_agree(smoke) -> None:
    thetas = [reference_theta(), random_feasible(1, 2)[0], random_feasible(1, 3)[0]]
    serial = evaluate(thetas, smoke.train, "fast", executor="serial")
    process = evaluate(thetas, smoke.train, "fast", executor="process", workers=2)
    assert [e.trials for e in serial] == [e.trials for e in process]


def _blocked(task, folder: Path):
    """``task`` with its object files replaced by a named pipe that nobody writes: loading
    the object blocks in PyBullet until the trial's worker is killed, on any machine."""
    pipe = folder / "blocked.urdf"
    os.mkfifo(pipe)
    return replace(task, urdf_path=str(pipe), sim_urdf_path=str(pipe))


@pytest.mark.xdist_group("ray")  # one local Ray at a time under pytest -n
def test_ray_executor_agrees_and_cancels_a_trial_past_its_deadline(smoke, tmp_path) -> None:
    """Ray gives the serial records; a trial that blocks (its object file a pipe nobody
    writes) is cancelled at its 1 s deadline (its worker killed) and recorded as an
    infrastructure error; Ray then goes on as before. (``rapid`` trials: the executors run
    any protocol the same way.)"""
    thetas = [reference_theta(), random_feasible(1, 4)[0]]
    serial = evaluate(thetas, smoke.train, "rapid")
    hurried = replace(get_protocol("rapid"), trial_deadline=1.0)
    blocked = TrialJob(reference_theta(), None, _blocked(smoke.train[0], tmp_path), hurried, 0)
    with make_executor("ray", workers=2) as ray_executor:
        remote = evaluate(thetas, smoke.train, "rapid", executor=ray_executor)
        [late] = ray_executor.run([blocked])
        [again] = evaluate(thetas[:1], smoke.train, "rapid", executor=ray_executor)
    assert [e.trials for e in serial] == [e.trials for e in remote]
    assert late.infra_error and late.failure == ("trial ran past protocol.trial_deadline "
                                                 "(1 s); its worker was killed")
    assert again.trials == serial[0].trials


@pytest.mark.parametrize("failure", ["init", "wait"])
def test_ray_itself_failing_is_executor_lost(smoke, failure) -> None:
    """In isolation (a stand-in for the ray module with Ray's own exception classes): a
    cluster that cannot be reached (``ray.init`` raises ConnectionError) or that the
    driver lost while trials run (``ray.wait`` raises RaySystemError) raises
    ExecutorLost with one line, not a Ray traceback. tests/app/test_infra_errors.py
    makes a real local Ray vanish mid-batch."""
    import ray

    def refuse(*args, **kwargs):
        if failure == "init":
            raise ConnectionError("Could not find any running Ray instance.\nmore")
        raise ray.exceptions.RaySystemError("Ray has not been started yet.")

    lost = types.SimpleNamespace(
        exceptions=ray.exceptions, is_initialized=lambda: failure == "wait", init=refuse,
        remote=lambda **options: lambda f: types.SimpleNamespace(remote=lambda job: object()),
        wait=refuse, cancel=refuse)
    executor = make_executor("ray", workers=1, address="127.0.0.1:6390")
    executor._ray = lost
    job = TrialJob(reference_theta(), None, smoke.train[0], FAST, 0)
    with pytest.raises(executors_module.ExecutorLost) as err:
        executor.run([job])
    assert str(err.value).startswith("the Ray cluster at 127.0.0.1:6390 is gone or unreachable (")
    assert ("ConnectionError: Could not find any running Ray instance.)" if failure == "init"
            else "RaySystemError: System error: Ray has not been started yet.)") in str(err.value)
    assert "\n" not in str(err.value)


def test_one_evaluator_per_run_keeps_its_workers(smoke) -> None:
    """An evaluator built once runs every batch (and the novel tasks) on the same worker
    processes; the results match the serial executor's; closing it stops them."""
    thetas = [reference_theta(), random_feasible(1, 5)[0]]
    serial = evaluate(thetas, smoke.train, "fast")
    others = _children()  # earlier tests' (pytest -n)
    with Evaluator(smoke.train, "fast", "process", workers=2) as evaluator:
        first = evaluator(thetas[:1])
        workers = _children() - others
        second = evaluator(np.stack(thetas[1:]))
        on_test = evaluator(thetas[:1], smoke.test)
        assert workers and workers <= _children()
    assert not workers & _children()
    assert [e.trials for e in first + second] == [e.trials for e in serial]
    assert on_test[0].trials == serial[0].trials  # smoke's test tasks are its training tasks


def test_an_executor_passed_in_is_left_open(smoke) -> None:
    with SerialExecutor() as executor:
        evaluate([reference_theta()], smoke.train[:1], "fast", executor=executor)
        assert executor._worker is not None  # still usable by its owner
        [again] = evaluate([reference_theta()], smoke.train[:1], "fast", executor=executor)
    assert executor._worker is None and again.trials[0].success


def _block_first_trial(self, job):  # runs inside a forked worker
    """The first trial of the pool writes its worker's pid to ``_KILL_PLAN["started"]`` and
    blocks until that worker is killed; every later trial runs as usual."""
    started = Path(_KILL_PLAN["started"])
    try:
        with started.open("x") as f:
            f.write(str(os.getpid()))
    except FileExistsError:
        return _ORIGINAL_RUN(self, job)
    time.sleep(HANG_S)  # killed by the test long before this ends
    return _ORIGINAL_RUN(self, job)


def test_worker_killed_mid_trial_is_recovered(smoke, monkeypatch, tmp_path) -> None:
    """SIGKILL a pool worker while it runs a trial: the trial is re-run and nothing is lost."""
    thetas = [reference_theta()] * 2
    expected = evaluate(thetas, smoke.train, "paper")
    started = tmp_path / "started"
    monkeypatch.setattr(sys.modules[__name__], "_KILL_PLAN", {"started": str(started)})
    monkeypatch.setattr(executors_module.TrialWorker, "run", _block_first_trial)
    results = {}

    def run() -> None:
        results["evals"] = evaluate(thetas, smoke.train, "paper", executor="process", workers=2,
                                    start_method="fork")

    thread = threading.Thread(target=run)
    thread.start()
    guard = time.monotonic() + HANG_S
    while not (started.exists() and started.read_text()) and time.monotonic() < guard:
        time.sleep(0.05)
    os.kill(int(started.read_text()), signal.SIGKILL)
    thread.join(timeout=HANG_S)
    assert [e.trials for e in results["evals"]] == [e.trials for e in expected]


_KILL_PLAN: dict[str, object] = {}  # set by the test below, read in its forked workers


def _kill_one_beside_another(self, job):  # runs inside a forked worker
    """Log each trial's start and end (with the pid); the victim's first attempt waits
    until the innocent trial has started, then SIGKILLs its own worker; the innocent's
    first attempt lingers, so it is in flight when the pool breaks."""
    log, killed = Path(_KILL_PLAN["log"]), Path(_KILL_PLAN["killed"])
    key = job.task.name
    with log.open("a") as f:
        f.write(f"start {key} {os.getpid()}\n")
    if not killed.exists():
        if key == _KILL_PLAN["victim"]:
            guard = time.monotonic() + HANG_S
            while f"start {_KILL_PLAN['innocent']} " not in log.read_text():
                assert time.monotonic() < guard
                time.sleep(0.02)
            killed.touch()
            os.kill(os.getpid(), signal.SIGKILL)
        if key == _KILL_PLAN["innocent"]:
            time.sleep(HANG_S)  # killed with the broken pool long before this ends
    record = _ORIGINAL_RUN(self, job)
    with log.open("a") as f:
        f.write(f"end {key} {os.getpid()}\n")
    return record


def test_innocent_trials_beside_a_killed_worker_are_rerun_exactly(smoke, monkeypatch,
                                                                     tmp_path) -> None:
    """One worker is SIGKILLed mid-batch while another runs an innocent trial: every
    trial of the batch gets the record the serial executor gives, each from exactly one
    trial that ran to its end; the innocent one was rerun in another process, none is an
    infrastructure error or scored from a dead worker."""
    jobs = [TrialJob(reference_theta(), None, task, get_protocol("rapid"), 0)
            for task in smoke.train]
    with SerialExecutor() as serial:
        expected = serial.run(jobs)
    victim, innocent = jobs[0].task.name, jobs[1].task.name
    monkeypatch.setattr(sys.modules[__name__], "_KILL_PLAN", {
        "log": str(tmp_path / "trials.log"), "killed": str(tmp_path / "killed"),
        "victim": victim, "innocent": innocent})
    monkeypatch.setattr(executors_module.TrialWorker, "run", _kill_one_beside_another)
    with ProcessExecutor(2, start_method="fork") as executor:
        records = executor.run(jobs)
    assert (tmp_path / "killed").exists()
    assert records == expected and not any(r.infra_error for r in records)
    lines = [line.split() for line in (tmp_path / "trials.log").read_text().splitlines()]
    ends = [key for event, key, _ in lines if event == "end"]
    assert sorted(ends) == sorted(j.task.name for j in jobs)  # each once: none lost or twice
    starts = {key: [pid for event, k, pid in lines if event == "start" and k == key]
              for key in (victim, innocent)}
    assert len(starts[innocent]) == 2 and starts[innocent][0] != starts[innocent][1]
    assert len(starts[victim]) == 2
    ended_in = {pid for event, key, pid in lines if event == "end" and key == innocent}
    assert ended_in == {starts[innocent][1]}  # its record is from the rerun, not the dead pool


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
    """A lateral trial blocks until its deadline stops it (a hung trial); the others run."""
    if job.task.grasp_type == "lateral":
        time.sleep(HANG_S)
    return _ORIGINAL_RUN(self, job)


def test_a_trial_past_its_deadline_is_an_infra_error_and_the_pool_goes_on(smoke,
                                                                           monkeypatch) -> None:
    """A hung trial: its worker is killed at its 2 s deadline, the trial recorded as an
    infrastructure error, the others (under the default deadline, so a loaded machine
    cannot make them late) as usual, and the executor keeps working. Had the deadline not
    stopped it, the hung trial would have ended with a real record."""
    monkeypatch.setattr(executors_module.TrialWorker, "run", _hang_on_lateral)
    rapid = get_protocol("rapid")
    hurried = replace(rapid, trial_deadline=2.0)
    jobs = [TrialJob(reference_theta(), None, task,
                     hurried if task.grasp_type == "lateral" else rapid, 0)
            for task in smoke.train]
    with ProcessExecutor(2, start_method="fork") as executor:
        records = executor.run(jobs)
        again = executor.run(jobs[:1])
    for job, rec in zip(jobs, records, strict=True):
        if job.task.grasp_type == "lateral":
            assert rec.infra_error and not rec.success
            assert rec.failure == ("trial ran past protocol.trial_deadline (2 s); its worker "
                                   "was killed")
        else:
            assert not rec.infra_error and rec.steps > 0
    assert again == records[:1]


def test_serial_enforces_the_deadline_with_an_alarm(smoke, monkeypatch) -> None:
    """Serial: the hung trial is interrupted at its 1 s deadline and recorded as an
    infrastructure error, its PyBullet client replaced; the others (under the default
    deadline, so a loaded machine cannot make them late) are real results, equal to a
    run without the hang; the caller's SIGALRM handler is put back."""
    rapid = get_protocol("rapid")
    hurried = replace(rapid, trial_deadline=1.0)
    jobs = [TrialJob(reference_theta(), None, task,
                     hurried if task.grasp_type == "lateral" else rapid, 0)
            for task in smoke.train]
    with SerialExecutor() as executor:
        expected = executor.run([replace(job, protocol=rapid) for job in jobs])
    workers = []

    def hang_on_lateral(worker, job):
        workers.append(worker)
        return _hang_on_lateral(worker, job)

    monkeypatch.setattr(executors_module.TrialWorker, "run", hang_on_lateral)
    handler = signal.getsignal(signal.SIGALRM)
    with SerialExecutor() as executor:
        records = executor.run(jobs)
        again = executor.run(jobs[:1])
    assert workers[-1] is not workers[0] and again == expected[:1]
    assert signal.getsignal(signal.SIGALRM) is handler
    assert signal.getitimer(signal.ITIMER_REAL) == (0.0, 0.0)
    for job, rec, want in zip(jobs, records, expected, strict=True):
        if job.task.grasp_type == "lateral":
            assert rec.infra_error and not rec.success and rec.steps == 0
            assert rec.failure == ("trial ran past protocol.trial_deadline (1 s); the trial "
                                   "was interrupted and its PyBullet client replaced")
        else:
            assert rec == want


def test_serial_outside_the_main_thread_warns_that_the_deadline_is_not_enforced(
        smoke, caplog) -> None:
    protocol = replace(get_protocol("rapid"), trial_deadline=600.0)
    job = TrialJob(reference_theta(), None, smoke.train[0], protocol, 0)
    out = []
    with SerialExecutor() as executor, caplog.at_level("WARNING", logger=executors_module.__name__):
        thread = threading.Thread(target=lambda: out.extend(executor.run([job, job])))
        thread.start()
        thread.join(timeout=HANG_S)
    assert len(out) == 2 and out[0] == out[1] and not out[0].infra_error
    warnings = [r.getMessage() for r in caplog.records]
    assert warnings == ["protocol.trial_deadline (600 s) is not enforced by the serial "
                        "executor here: evaluations run outside the main thread"]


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

    others = _children()  # earlier tests' (loky's)
    previous = signal.signal(signal.SIGALRM, interrupt)
    executor = ProcessExecutor(1, start_method="fork")
    try:
        signal.alarm(3)
        with pytest.raises(_Interrupted):
            executor.run([job])
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)
    assert executor._pool is None
    assert not _children() - others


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
    others = _children()  # earlier tests' (pytest -n)
    with ProcessExecutor(1, "forkserver", max_trials_per_worker=1) as pool:
        assert pool.run(jobs[:1]) == expected
        before = _children() - others
        assert pool.run(jobs[:1]) == expected
        assert not before & _children()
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
    evaluate([reference_theta(), random_feasible(1, 6)[0]], smoke.train, "rapid", executor=executor,
             workers=2, start_method="fork")
    assert list(tmp_path.iterdir()) == []


def test_bad_executor_arguments() -> None:
    with pytest.raises(ValueError, match="unknown executor 'gpu'"):
        make_executor("gpu")
    with pytest.raises(ValueError, match="workers must be >= 1, got 0"):
        make_executor("process", workers=0)
    with pytest.raises(ValueError, match="unknown start method 'teleport'"):
        make_executor("process", start_method="teleport")
