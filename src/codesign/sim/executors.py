"""Executors: where trial jobs run, behind one interface (after Gymnasium's vector envs).

``SerialExecutor`` runs them in this process, ``ProcessExecutor`` in a local process
pool with an explicit start method (one PyBullet client and one torch thread per
worker), ``RayExecutor`` on a Ray cluster (local, or an existing one by address).
Each trial's perturbations come from ``(seed, task name)`` alone, so every executor
gives the same records. An executor keeps its workers across ``run`` calls (an
optimization loop runs a batch at a time) until ``close``.

A worker that dies mid-trial breaks the process pool: the pool is rebuilt and each
affected trial is re-run alone; one that kills its worker again is recorded as a
failed trial with the reason (so is a trial that kills a Ray worker twice).
"""

from __future__ import annotations

import multiprocessing as mp
from collections.abc import Sequence
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass

import numpy as np

from codesign.design import decode
from codesign.sim.protocol import Protocol
from codesign.sim.tasksets import Task
from codesign.sim.trial import Simulator, TrialRecord

EXECUTORS = ("serial", "process", "ray")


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
        """The job's record; a trial that raises (a broken mesh, a PyBullet error) is
        recorded as failed, with the reason."""
        design = decode(job.theta, fingers=job.fingers)
        try:
            return self.sim.run(design, job.task, job.protocol, job.seed)
        except Exception as err:
            return TrialRecord.failed(job.task, job.protocol,
                                      f"trial raised {type(err).__name__}: {err}")

    def close(self) -> None:
        self.sim.close()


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


class SerialExecutor(Executor):
    """Every trial in this process, one after another, in one PyBullet client."""

    name = "serial"

    def __init__(self) -> None:
        self._worker: TrialWorker | None = None

    def run(self, jobs: Sequence[TrialJob]) -> list[TrialRecord]:
        if self._worker is None:
            self._worker = TrialWorker()
        return [self._worker.run(job) for job in jobs]

    def close(self) -> None:
        if self._worker is not None:
            self._worker.close()
            self._worker = None


_PROCESS_WORKER: TrialWorker | None = None  # set only inside worker processes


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


def _crash_record(job: TrialJob, detail: str) -> TrialRecord:
    return TrialRecord.failed(job.task, job.protocol,
                              f"worker process died during the trial ({detail})")


class ProcessExecutor(Executor):
    """A local process pool, started on first use and kept across calls.

    Args:
        workers: worker processes (>= 1).
        start_method: multiprocessing start method (``forkserver``, ``spawn``, ``fork``).
    """

    name = "process"

    def __init__(self, workers: int, start_method: str = "forkserver") -> None:
        if workers < 1:
            raise ValueError(f"workers must be >= 1, got {workers}")
        if start_method not in mp.get_all_start_methods():
            raise ValueError(f"unknown start method {start_method!r}; "
                             f"allowed: {mp.get_all_start_methods()}")
        self.workers = workers
        self.start_method = start_method
        self._pool: ProcessPoolExecutor | None = None

    def submit(self, job: TrialJob) -> Future[TrialRecord]:
        if self._pool is None:
            self._pool = ProcessPoolExecutor(
                self.workers, mp_context=mp.get_context(self.start_method),
                initializer=_init_worker)
        return self._pool.submit(_run_in_worker, job)

    def run(self, jobs: Sequence[TrialJob]) -> list[TrialRecord]:
        results: list[TrialRecord | None] = [None] * len(jobs)
        crashed: list[int] = []
        futures = [self.submit(job) for job in jobs]
        for i, future in enumerate(futures):
            try:
                results[i] = future.result()
            except BrokenProcessPool:
                crashed.append(i)
        if crashed:
            self.close()
        for i in crashed:  # re-run alone, so an innocent trial is not blamed for another's crash
            with ProcessExecutor(1, self.start_method) as alone:
                try:
                    results[i] = alone.submit(jobs[i]).result()
                except BrokenProcessPool as err:
                    results[i] = _crash_record(jobs[i], str(err) or "BrokenProcessPool")
        return [r for r in results if r is not None]

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


class RayExecutor(Executor):
    """Trials as Ray tasks; Ray is started on first use unless it already runs.

    Args:
        workers: CPUs of a local Ray started here.
        address: an existing cluster's address (None: a local one).
    """

    name = "ray"

    def __init__(self, workers: int, address: str | None = None) -> None:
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
        self._started = False

    def run(self, jobs: Sequence[TrialJob]) -> list[TrialRecord]:
        ray = self._ray
        if not ray.is_initialized():
            kwargs = {"address": self.address} if self.address else {"num_cpus": self.workers}
            ray.init(ignore_reinit_error=True, include_dashboard=False, log_to_driver=False,
                     **kwargs)
            self._started = True
        remote = ray.remote(max_retries=1)(_run_in_worker)
        refs = [remote.remote(job) for job in jobs]
        out = []
        for job, ref in zip(jobs, refs, strict=True):
            try:
                out.append(ray.get(ref))
            except (ray.exceptions.WorkerCrashedError, ray.exceptions.RayTaskError) as err:
                out.append(_crash_record(job, type(err).__name__))
        return out

    def close(self) -> None:
        """Shut Ray down if this executor started it."""
        if self._started:
            self._ray.shutdown()
            self._started = False


def make_executor(name: str, workers: int = 1, start_method: str = "forkserver",
                  address: str | None = None) -> Executor:
    """An executor by name: ``serial``, ``process`` (``workers``, ``start_method``) or
    ``ray`` (``workers``, ``address``)."""
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if name == "serial":
        return SerialExecutor()
    if name == "process":
        return ProcessExecutor(workers, start_method)
    if name == "ray":
        return RayExecutor(workers, address)
    raise ValueError(f"unknown executor {name!r}; allowed: {list(EXECUTORS)}")
