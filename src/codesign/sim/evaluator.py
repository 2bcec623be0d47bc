"""The black box F(theta): every design tried on every task, in parallel.

A design is simulated once per task (one ``TrialJob`` each); its score is the
mean task reward minus ``cost_weight`` times its morphology cost. Designs that
``Design.rejection`` rules out are never simulated: their score is None.

Executors: ``serial`` (in this process), ``process`` (a local process pool
with an explicit start method; one PyBullet client and one torch thread per
worker) and ``ray`` (a Ray cluster: local, or an existing one by address).
Each trial's perturbations come from ``(seed, task name)`` alone, so every
executor gives the same results. A worker that dies mid-trial breaks the
pool: the pool is rebuilt and each affected trial is re-run alone; one that
kills its worker again is recorded as a failed trial with the reason.
A ``WorkerPool`` keeps the process executor's workers alive across calls
(an optimization loop evaluates a batch at a time); without one, each call
starts and stops its own.
"""

from __future__ import annotations

import hashlib
import multiprocessing as mp
import tempfile
from collections.abc import Iterable, Sequence
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from codesign.design import GRASP_TYPES, check_fingers, check_theta, decode, morphology_cost
from codesign.design.hand import CostForm
from codesign.sim.protocol import Protocol, get_protocol
from codesign.sim.tasksets import Task, TaskSet
from codesign.sim.trial import Simulator, TrialRecord

EXECUTORS = ("serial", "process", "ray")
COST_WEIGHT = 0.1  # supplementary: F = mean task reward - 0.1 C


@dataclass(frozen=True)
class Evaluation:
    """One design's evaluation.

    Attributes:
        theta: the design vector, shape (185,).
        score: F = mean task reward - cost_weight * cost; None when rejected.
        cost: morphology cost C.
        n_fingers, segments: the decoded morphology.
        rejection: why the design was not simulated, or None.
        trials: one record per task, in task order (empty when rejected).
    """

    theta: np.ndarray
    score: float | None
    cost: float
    n_fingers: int
    segments: tuple[int, ...]
    rejection: str | None
    trials: tuple[TrialRecord, ...]

    @property
    def successes(self) -> np.ndarray:
        """0/1 success per task, shape (n_tasks,); empty, shape (0,), when rejected."""
        return np.array([float(t.success) for t in self.trials])

    def success_rate(self, grasp_type: str | None = None) -> float:
        """Share of successful trials, over all tasks or one grasp type (0 when none)."""
        picked = [t.success for t in self.trials if grasp_type in (None, t.grasp_type)]
        return float(np.mean(picked)) if picked else 0.0

    def success_by_type(self) -> dict[str, float]:
        """Success rate per grasp type present, plus ``overall``."""
        present = [g for g in GRASP_TYPES if any(t.grasp_type == g for t in self.trials)]
        return {**{g: self.success_rate(g) for g in present}, "overall": self.success_rate()}


@dataclass(frozen=True)
class TrialJob:
    """Everything a worker needs to run one trial (picklable)."""

    theta: np.ndarray
    fingers: int | None
    task: Task
    protocol: Protocol
    seed: int


class HandFiles:
    """URDF files of designs, written once per process into a private temp dir."""

    def __init__(self) -> None:
        self._dir = Path(tempfile.mkdtemp(prefix="codesign-hands-"))

    def path(self, urdf: str) -> str:
        path = self._dir / f"{hashlib.sha1(urdf.encode()).hexdigest()[:16]}.urdf"
        if not path.exists():
            path.write_text(urdf)
        return str(path)


class _Worker:
    """A simulator and its hand files; one per process that runs trials."""

    def __init__(self) -> None:
        self.sim = Simulator()
        self.hands = HandFiles()

    def run(self, job: TrialJob) -> TrialRecord:
        design = decode(job.theta, fingers=job.fingers)
        task = job.task
        try:
            return self.sim.run(design, self.hands.path(design.to_urdf()), task, job.protocol,
                                job.seed)
        except Exception as err:  # a broken mesh or a PyBullet error: record it, carry on
            return TrialRecord(task.name, task.grasp_type, task.object_name,
                               job.protocol.worst_reward, False,
                               f"trial raised {type(err).__name__}: {err}")


_PROCESS_WORKER: _Worker | None = None  # set only inside pool worker processes


def _init_pool_worker() -> None:
    global _PROCESS_WORKER
    try:
        import torch

        torch.set_num_threads(1)
    except ImportError:
        pass
    _PROCESS_WORKER = _Worker()


def _run_in_pool(job: TrialJob) -> TrialRecord:
    assert _PROCESS_WORKER is not None, "pool worker not initialised"
    return _PROCESS_WORKER.run(job)


def _crash_record(job: TrialJob, detail: str) -> TrialRecord:
    task = job.task
    return TrialRecord(task.name, task.grasp_type, task.object_name, job.protocol.worst_reward,
                       False, f"worker process died during the trial ({detail})")


def _run_serial(jobs: Sequence[TrialJob]) -> list[TrialRecord]:
    worker = _Worker()
    try:
        return [worker.run(job) for job in jobs]
    finally:
        worker.sim.close()


class WorkerPool:
    """Trial worker processes kept alive across ``evaluate`` calls.

    ``with WorkerPool(2) as pool: evaluate(..., executor="process", pool=pool)``.
    The workers start on first use; a pool that a dying worker broke is
    replaced on the next call.
    """

    def __init__(self, workers: int, start_method: str = "forkserver") -> None:
        if workers < 1:
            raise ValueError(f"workers must be >= 1, got {workers}")
        self.workers = workers
        self.start_method = start_method
        self._executor: ProcessPoolExecutor | None = None

    def submit(self, job: TrialJob) -> Future[TrialRecord]:
        if self._executor is None:
            self._executor = ProcessPoolExecutor(
                self.workers, mp_context=mp.get_context(self.start_method),
                initializer=_init_pool_worker)
        return self._executor.submit(_run_in_pool, job)

    def close(self) -> None:
        """Stop the workers (a later call starts new ones)."""
        if self._executor is not None:
            self._executor.shutdown(wait=True, cancel_futures=True)
            self._executor = None

    def __enter__(self) -> WorkerPool:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _run_process(jobs: Sequence[TrialJob], pool: WorkerPool) -> list[TrialRecord]:
    results: list[TrialRecord | None] = [None] * len(jobs)
    crashed: list[int] = []
    futures = [pool.submit(job) for job in jobs]
    for i, future in enumerate(futures):
        try:
            results[i] = future.result()
        except BrokenProcessPool:
            crashed.append(i)
    if crashed:
        pool.close()
    for i in crashed:  # re-run alone, so an innocent trial is not blamed for another's crash
        with WorkerPool(1, pool.start_method) as alone:
            try:
                results[i] = alone.submit(jobs[i]).result()
            except BrokenProcessPool as err:
                results[i] = _crash_record(jobs[i], str(err) or "BrokenProcessPool")
    return [r for r in results if r is not None]


def _run_ray(jobs: Sequence[TrialJob], workers: int, address: str | None) -> list[TrialRecord]:
    try:
        import ray
    except ImportError as err:
        raise ValueError(
            "executor 'ray' needs the ray package: pip install 'codesign[ray]'"
        ) from err
    if not ray.is_initialized():
        kwargs = {"address": address} if address else {"num_cpus": workers}
        ray.init(ignore_reinit_error=True, include_dashboard=False, log_to_driver=False, **kwargs)
    remote = ray.remote(max_retries=1)(_run_in_ray_worker)
    refs = [remote.remote(job) for job in jobs]
    out = []
    for job, ref in zip(jobs, refs, strict=True):
        try:
            out.append(ray.get(ref))
        except (ray.exceptions.WorkerCrashedError, ray.exceptions.RayTaskError) as err:
            out.append(_crash_record(job, type(err).__name__))
    return out


def _run_in_ray_worker(job: TrialJob) -> TrialRecord:
    global _PROCESS_WORKER
    if _PROCESS_WORKER is None:
        _init_pool_worker()
    return _run_in_pool(job)


def run_jobs(jobs: Sequence[TrialJob], executor: str = "serial", workers: int = 1,
             start_method: str = "forkserver", address: str | None = None,
             pool: WorkerPool | None = None) -> list[TrialRecord]:
    """Run trial jobs on an executor; records come back in job order.

    ``pool`` (process executor) runs them on kept workers instead of new ones.
    """
    if executor not in EXECUTORS:
        raise ValueError(f"unknown executor {executor!r}; allowed: {list(EXECUTORS)}")
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if not jobs:
        return []
    if executor == "serial":
        return _run_serial(jobs)
    if executor == "process":
        if pool is not None:
            return _run_process(jobs, pool)
        with WorkerPool(workers, start_method) as own:
            return _run_process(jobs, own)
    return _run_ray(jobs, workers, address)


def _tasks_of(tasks: TaskSet | Iterable[Task]) -> tuple[Task, ...]:
    return tuple(tasks.train) if isinstance(tasks, TaskSet) else tuple(tasks)


def evaluate(
    thetas: Sequence[np.ndarray] | np.ndarray,
    tasks: TaskSet | Sequence[Task],
    protocol: Protocol | str = "fast",
    workers: int = 1,
    executor: str = "serial",
    seed: int = 0,
    fingers: int | None = None,
    cost_form: CostForm = "total",
    cost_weight: float = COST_WEIGHT,
    start_method: str = "forkserver",
    address: str | None = None,
    pool: WorkerPool | None = None,
) -> list[Evaluation]:
    """Evaluate designs on tasks.

    Args:
        thetas: designs, shape (n, 185) or a sequence of (185,) arrays.
        tasks: a TaskSet (its training tasks are used) or a sequence of tasks.
        protocol: a Protocol or its name (``fast``, ``paper``).
        workers: parallel workers for ``process`` and ``ray``.
        executor: ``serial``, ``process`` or ``ray``.
        seed: perturbation seed; the same seed gives the same outcomes.
        fingers: fix the finger count of every design (2..6), None for free.
        cost_form: ``total`` (supplementary) or ``per_finger`` (main text).
        cost_weight: weight of the cost in the score.
        start_method: multiprocessing start method of the ``process`` executor.
        address: Ray cluster address (None starts a local one).
        pool: kept worker processes for the ``process`` executor (``WorkerPool``).

    Returns:
        One Evaluation per design, in input order.
    """
    check_fingers(fingers)
    checked = [check_theta(t) for t in thetas]
    task_list = _tasks_of(tasks)
    if not task_list:
        raise ValueError("evaluate needs at least one task")
    proto = get_protocol(protocol) if isinstance(protocol, str) else protocol
    designs = [decode(t, fingers=fingers) for t in checked]
    jobs = [TrialJob(t, fingers, task, proto, seed)
            for t, d in zip(checked, designs, strict=True) if d.rejection is None
            for task in task_list]
    records = iter(run_jobs(jobs, executor, workers, start_method, address, pool))
    out = []
    for theta, design in zip(checked, designs, strict=True):
        cost = morphology_cost(design, cost_form)
        trials: tuple[TrialRecord, ...] = ()
        score = None
        if design.rejection is None:
            trials = tuple(next(records) for _ in task_list)
            score = float(np.mean([t.reward for t in trials]) - cost_weight * cost)
        out.append(Evaluation(theta, score, cost, design.n_fingers, design.segments,
                              design.rejection, trials))
    return out

