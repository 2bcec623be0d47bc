"""Executors: where trial jobs run, behind one interface (after Gymnasium's vector envs).

``SerialExecutor`` runs them in this process, ``ProcessExecutor`` in a local process
pool with an explicit start method (one PyBullet client and one torch thread per
worker), ``RayExecutor`` on a Ray cluster (local, or an existing one by address).
Each trial's perturbations come from ``(seed, task name)`` alone, so every executor
gives the same records. An executor keeps its workers across ``run`` calls (an
optimization loop runs a batch at a time) until ``close``.

A worker that dies mid-trial breaks the process pool: the pool is rebuilt and each
affected trial is re-run alone; one that kills its worker again is recorded as a
failed trial with the reason (so is a trial that kills a Ray worker twice). Such
records, those of trials that raised and those of trials past their deadline
(``Protocol.trial_deadline``: the worker is killed and replaced) are infrastructure
errors (``TrialRecord.infra_error``): they say nothing about the design. The serial
executor enforces the deadline with ``SIGALRM`` (main thread, POSIX) and replaces its
PyBullet client. Every executor can replace its workers after ``max_trials_per_worker``
trials.
"""

from __future__ import annotations

import logging
import multiprocessing as mp
import signal
import threading
import time
from collections import deque
from collections.abc import Iterable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from codesign.design import decode
from codesign.sim.protocol import Protocol
from codesign.sim.tasksets import Task
from codesign.sim.trial import Simulator, TrialRecord

EXECUTORS = ("serial", "process", "ray")

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class TrialJob:
    """Everything a worker needs to run one trial (picklable).

    Attributes:
        theta: the design vector, shape (185,).
        fingers: the fixed finger count it is decoded with, None for free.
        task: grasp type and object.
        protocol: schedule and physics.
        seed: perturbation seed.
    """

    theta: np.ndarray
    fingers: int | None
    task: Task
    protocol: Protocol
    seed: int


class TrialWorker:
    """A simulator that runs jobs; one per process that runs trials."""

    def __init__(self) -> None:
        self.sim = Simulator()

    def run(self, job: TrialJob) -> TrialRecord:
        """The job's record; a trial that raises (a missing or broken object file, a
        PyBullet error) is recorded as an infrastructure error, with the reason."""
        started = time.thread_time()
        design = decode(job.theta, fingers=job.fingers)
        try:
            record = self.sim.run(design, job.task, job.protocol, job.seed)
        except Exception as err:
            record = _infra_record(job, f"trial raised {type(err).__name__}: {err}")
        return replace(record, cpu_seconds=time.thread_time() - started)

    def close(self) -> None:
        self.sim.close()


class ExecutorLost(RuntimeError):
    """The executor itself is gone (a Ray cluster vanished or cannot be reached): no
    trial of the call has a record; the message is one line saying what was lost."""


class Executor:
    """Runs trial jobs; records come back in job order. A context manager."""

    name: str

    def run(self, jobs: Sequence[TrialJob]) -> list[TrialRecord]:
        raise NotImplementedError

    def close(self) -> None:
        """Stop the workers (a later ``run`` starts new ones)."""

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class _Overdue(BaseException):  # noqa: N818 - not an Exception: TrialWorker.run must not catch it
    """Raised by the serial executor's alarm in a trial past its deadline."""


def _raise_overdue(signum: int, frame: object) -> None:
    raise _Overdue


class SerialExecutor(Executor):
    """Every trial in this process, one after another, in one PyBullet client.

    ``protocol.trial_deadline`` is enforced with a ``SIGALRM`` timer where this process can
    have one (POSIX, ``run`` called from the main thread, no timer of the caller's
    running): a trial past it is interrupted (at its next Python bytecode: a single
    PyBullet call that never returns is not), recorded as an infrastructure error, and the
    PyBullet client is replaced. Elsewhere the deadline is not enforced, and a warning
    says so once.

    Args:
        max_trials_per_worker: trials after which the client is replaced by a fresh one
            (PyBullet's caches and leaks grow with a client's age); 0: never.
    """

    name = "serial"

    def __init__(self, max_trials_per_worker: int = 0) -> None:
        self.max_trials_per_worker = _check_max_trials(max_trials_per_worker)
        self._worker: TrialWorker | None = None
        self._trials = 0  # run by the current worker
        self._warned = False

    def run(self, jobs: Sequence[TrialJob]) -> list[TrialRecord]:
        out = []
        for job in jobs:
            if self.max_trials_per_worker and self._trials >= self.max_trials_per_worker:
                self.close()
            if self._worker is None:
                self._worker = TrialWorker()
            out.append(self._run_timed(self._worker, job))
            self._trials += 1
        return out

    def _run_timed(self, worker: TrialWorker, job: TrialJob) -> TrialRecord:
        """``worker.run(job)`` under an alarm at ``job.protocol.trial_deadline``, if one
        can be set; an overdue trial gives its infrastructure record (the client replaced)."""
        deadline = job.protocol.trial_deadline
        if deadline <= 0:
            return worker.run(job)
        why_not = _why_no_alarm()
        if why_not is not None:
            if not self._warned:
                log.warning("protocol.trial_deadline (%g s) is not enforced by the serial "
                            "executor here: %s", deadline, why_not)
                self._warned = True
            return worker.run(job)
        previous = signal.signal(signal.SIGALRM, _raise_overdue)
        try:
            signal.setitimer(signal.ITIMER_REAL, deadline)
            try:
                return worker.run(job)
            finally:
                signal.setitimer(signal.ITIMER_REAL, 0)
        except _Overdue:
            self.close()  # the client was left mid-trial
            return _overdue_record(job, "the trial was interrupted and its PyBullet "
                                        "client replaced")
        finally:
            signal.signal(signal.SIGALRM, previous)

    def close(self) -> None:
        if self._worker is not None:
            self._worker.close()
            self._worker = None
        self._trials = 0


_PROCESS_WORKER: TrialWorker | None = None  # set only inside worker processes
_PRELOAD = (__name__, "torch")  # what a forkserver imports once for all its workers


def _init_worker() -> None:
    global _PROCESS_WORKER
    try:
        import torch

        torch.set_num_threads(1)
    except ImportError:
        pass
    _PROCESS_WORKER = TrialWorker()


def _run_in_worker(job: TrialJob) -> TrialRecord:
    if _PROCESS_WORKER is None:  # a Ray worker's first job
        _init_worker()
    assert _PROCESS_WORKER is not None
    return _PROCESS_WORKER.run(job)


def _check_max_trials(n: int) -> int:
    if n < 0:
        raise ValueError(f"max_trials_per_worker must be >= 0 (0: never replace), got {n}")
    return n


def _infra_record(job: TrialJob, reason: str) -> TrialRecord:
    """The record of a trial that failed for a reason outside its design."""
    return TrialRecord.failed(job.task, job.protocol, reason, infra_error=True)


def _crash_record(job: TrialJob, detail: str) -> TrialRecord:
    return _infra_record(job, f"worker process died during the trial ({detail})")


def _overdue_record(job: TrialJob, what: str = "its worker was killed") -> TrialRecord:
    return _infra_record(job, f"trial ran past protocol.trial_deadline "
                              f"({job.protocol.trial_deadline:g} s); {what}")


def _why_no_alarm() -> str | None:
    """Why the serial executor cannot time a trial with ``SIGALRM`` here; None: it can."""
    if not hasattr(signal, "setitimer"):
        return "this platform has no SIGALRM timer"
    if threading.current_thread() is not threading.main_thread():
        return "evaluations run outside the main thread"
    if signal.getitimer(signal.ITIMER_REAL)[0] > 0:
        return "the caller's own SIGALRM timer is running"
    if signal.getsignal(signal.SIGALRM) is None:
        return "SIGALRM has a handler set outside Python, which could not be put back"
    return None


def _time_left(jobs: Sequence[TrialJob], running: Iterable[tuple[int, float]]) -> float | None:
    """Seconds until the first of the ``running`` (job index, start time) passes its
    deadline; None when none has one."""
    ends = [started + jobs[i].protocol.trial_deadline for i, started in running
            if jobs[i].protocol.trial_deadline > 0]
    return max(0.0, min(ends) - time.monotonic()) if ends else None


def _overdue(jobs: Sequence[TrialJob], i: int, started: float) -> bool:
    deadline = jobs[i].protocol.trial_deadline
    return deadline > 0 and time.monotonic() - started >= deadline


class ProcessExecutor(Executor):
    """A local process pool, started on first use and kept across calls.

    At most ``workers`` trials run at once, so a trial's wall time counts from its
    submission; one past its ``protocol.trial_deadline`` has its worker killed and is
    recorded as an infrastructure error, and the pool is replaced (the other trials
    that were running are run again).

    Args:
        workers: worker processes (>= 1).
        start_method: multiprocessing start method (``forkserver``, ``spawn``, ``fork``).
        max_trials_per_worker: trials after which a worker process is replaced by a fresh
            one (PyBullet leaks); 0: never. Needs ``forkserver`` or ``spawn``.
    """

    name = "process"

    def __init__(self, workers: int, start_method: str = "forkserver",
                 max_trials_per_worker: int = 0) -> None:
        if workers < 1:
            raise ValueError(f"workers must be >= 1, got {workers}")
        if start_method not in mp.get_all_start_methods():
            raise ValueError(f"unknown start method {start_method!r}; "
                             f"allowed: {mp.get_all_start_methods()}")
        if _check_max_trials(max_trials_per_worker) and start_method == "fork":
            raise ValueError("max_trials_per_worker needs the forkserver or spawn start "
                             "method, not fork")
        self.workers = workers
        self.start_method = start_method
        self.max_trials_per_worker = max_trials_per_worker
        self._pool: ProcessPoolExecutor | None = None

    def submit(self, job: TrialJob) -> Future[TrialRecord]:
        if self._pool is None:
            context = mp.get_context(self.start_method)
            if self.start_method == "forkserver":  # a new worker then forks, not re-imports
                context.set_forkserver_preload(list(_PRELOAD))
            self._pool = ProcessPoolExecutor(
                self.workers, mp_context=context, initializer=_init_worker,
                max_tasks_per_child=self.max_trials_per_worker or None)
        return self._pool.submit(_run_in_worker, job)

    def run(self, jobs: Sequence[TrialJob]) -> list[TrialRecord]:
        results: list[TrialRecord | None] = [None] * len(jobs)
        crashed = self._run_into(jobs, range(len(jobs)), results)
        for i in crashed:  # re-run alone, so an innocent trial is not blamed for another's crash
            with ProcessExecutor(1, self.start_method) as alone:
                if alone._run_into(jobs, [i], results):
                    results[i] = _crash_record(jobs[i], "BrokenProcessPool")
        return [r for r in results if r is not None]

    def _run_into(self, jobs: Sequence[TrialJob], indices: Iterable[int],
                  results: list[TrialRecord | None]) -> list[int]:
        """Run ``jobs[i]`` for each of ``indices``, at most ``workers`` at once, into
        ``results[i]``; return those that were running when a worker died (unrecorded)."""
        waiting = deque(indices)
        running: dict[Future[TrialRecord], tuple[int, float]] = {}
        crashed: list[int] = []
        try:
            while waiting or running:
                while waiting and len(running) < self.workers:
                    i = waiting.popleft()
                    running[self.submit(jobs[i])] = (i, time.monotonic())
                done, _ = wait(running, _time_left(jobs, running.values()), FIRST_COMPLETED)
                broken = False
                for future in done:
                    i, _ = running.pop(future)
                    try:
                        results[i] = future.result()
                    except BrokenProcessPool:
                        crashed.append(i)
                        broken = True
                overdue = [f for f, (i, started) in running.items() if _overdue(jobs, i, started)]
                for future in overdue:
                    i, _ = running.pop(future)
                    results[i] = _overdue_record(jobs[i])
                if broken:  # the pool is gone: the others running fail with it
                    crashed += [i for i, _ in running.values()]
                elif overdue:  # the others running are innocent: run them again
                    waiting.extendleft(reversed([i for i, _ in running.values()]))
                if broken or overdue:
                    running.clear()
                    self._discard()
        except BaseException:  # SIGTERM, Ctrl-C: a hung trial must not hang the shutdown
            self._discard()
            raise
        return crashed

    def _discard(self) -> None:
        """Kill the pool's workers (a hung one never returns) and drop the pool."""
        if self._pool is None:
            return
        for process in list((self._pool._processes or {}).values()):  # no public API < 3.14
            process.kill()
        self._pool.shutdown(wait=True, cancel_futures=True)
        self._pool = None

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


class RayExecutor(Executor):
    """Trials as Ray tasks; Ray is started on first use unless it already runs.

    At most ``workers`` trials run at once (so a trial's wall time counts from its
    submission). Every Ray failure of a trial (its worker or node died, out of memory,
    its object lost, cancelled, past its ``protocol.trial_deadline``: then it is
    cancelled, its worker killed) is recorded as an infrastructure error, as a dead
    process worker is. A failure of Ray itself (``ray.init``, submitting or waiting
    raises: the cluster vanished, cannot be reached, or this driver lost it) raises
    ``ExecutorLost`` instead, with no record.

    Args:
        workers: trials at once, and the CPUs of a local Ray started here.
        address: an existing cluster's address (None: a local one).
        max_trials_per_worker: trials after which Ray replaces a worker process
            (``max_calls``); 0: never.
    """

    name = "ray"

    def __init__(self, workers: int, address: str | None = None,
                 max_trials_per_worker: int = 0) -> None:
        if workers < 1:
            raise ValueError(f"workers must be >= 1, got {workers}")
        try:
            import ray
        except ImportError as err:
            raise ValueError(
                "executor 'ray' needs the ray package: pip install 'codesign[ray]'"
            ) from err
        self._ray = ray
        self.workers = workers
        self.address = address
        self.max_trials_per_worker = _check_max_trials(max_trials_per_worker)
        self._started = False

    def run(self, jobs: Sequence[TrialJob]) -> list[TrialRecord]:
        """The jobs' records, in order.

        Raises:
            ExecutorLost: Ray itself failed (not one trial): the cluster is gone.
        """
        ray = self._ray
        try:
            return self._run(jobs)
        except (ConnectionError, ray.exceptions.RayError) as err:  # outside a trial's ray.get
            where = f"at {self.address}" if self.address else "started here"
            first_line = (str(err).splitlines() or [""])[0][:200]
            raise ExecutorLost(f"the Ray cluster {where} is gone or unreachable "
                               f"({type(err).__name__}: {first_line})") from err

    def _run(self, jobs: Sequence[TrialJob]) -> list[TrialRecord]:
        ray = self._ray
        if not ray.is_initialized():
            kwargs = {"address": self.address} if self.address else {"num_cpus": self.workers}
            ray.init(ignore_reinit_error=True, include_dashboard=False, log_to_driver=False,
                     **kwargs)
            self._started = True
        remote = ray.remote(max_retries=1, max_calls=self.max_trials_per_worker)(_run_in_worker)
        results: list[TrialRecord | None] = [None] * len(jobs)
        waiting = deque(range(len(jobs)))
        running: dict[Any, tuple[int, float]] = {}
        try:
            while waiting or running:
                self._check_connected()
                while waiting and len(running) < self.workers:
                    i = waiting.popleft()
                    running[remote.remote(jobs[i])] = (i, time.monotonic())
                done, _ = ray.wait(list(running), num_returns=1,
                                   timeout=_time_left(jobs, running.values()))
                self._check_connected()
                for ref in done:
                    i, _ = running.pop(ref)
                    try:
                        results[i] = ray.get(ref)
                    except ray.exceptions.RayError as err:
                        first_line = (str(err).splitlines() or [""])[0][:200]
                        results[i] = _infra_record(jobs[i], f"Ray failed the trial "
                                                            f"({type(err).__name__}: {first_line})")
                for ref in [r for r, (i, started) in running.items() if _overdue(jobs, i, started)]:
                    i, _ = running.pop(ref)
                    ray.cancel(ref, force=True)
                    results[i] = _overdue_record(jobs[i])
        except BaseException:  # SIGTERM, Ctrl-C: stop what runs, a hung trial included
            if ray.is_initialized():  # not when this driver has lost Ray
                for ref in running:
                    ray.cancel(ref, force=True)
            raise
        return [r for r in results if r is not None]

    def _check_connected(self) -> None:
        """Raise RaySystemError if this driver lost Ray mid-call (Ray's own calls would
        then start a new local Ray of their own and fail on the old session's objects)."""
        if not self._ray.is_initialized():
            raise self._ray.exceptions.RaySystemError("this driver lost its Ray session "
                                                      "while trials ran")

    def close(self) -> None:
        """Shut Ray down if this executor started it."""
        if self._started:
            self._ray.shutdown()
            self._started = False


def make_executor(name: str, workers: int = 1, start_method: str = "forkserver",
                  address: str | None = None, max_trials_per_worker: int = 0) -> Executor:
    """An executor by name: ``serial``, ``process`` (``workers``, ``start_method``) or
    ``ray`` (``workers``, ``address``); each replaces a worker after
    ``max_trials_per_worker`` trials (0: never)."""
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if name == "serial":
        return SerialExecutor(max_trials_per_worker)
    if name == "process":
        return ProcessExecutor(workers, start_method, max_trials_per_worker)
    if name == "ray":
        return RayExecutor(workers, address, max_trials_per_worker)
    raise ValueError(f"unknown executor {name!r}; allowed: {list(EXECUTORS)}")
