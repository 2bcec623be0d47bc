"""The black box F(theta): every design tried on every task, on an executor.

A design is simulated once per task (one ``TrialJob`` each); its score is the
mean task reward minus ``cost_weight`` times its morphology cost. Designs that
``Design.rejection`` rules out are never simulated: their score is None.

An ``Evaluator`` is built once per run (its tasks, protocol, seed and executor) and
called per batch; ``evaluate`` is a one-off call that builds one and closes it.
Where the trials run is the executor's business (:mod:`codesign.sim.executors`):
each trial's perturbations come from ``(seed, task name)`` alone, so every
executor gives the same results.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from codesign.design import GRASP_TYPES, check_fingers, check_theta, decode, morphology_cost
from codesign.design.hand import CostForm
from codesign.sim.executors import Executor, TrialJob, make_executor
from codesign.sim.protocol import Protocol, get_protocol
from codesign.sim.tasksets import Task, TaskSet
from codesign.sim.trial import TrialRecord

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

    @property
    def cpu_seconds(self) -> float:
        """CPU seconds of its trials, summed over the processes that ran them (0 when
        rejected)."""
        return float(sum(t.cpu_seconds for t in self.trials))

    @property
    def infra_errors(self) -> tuple[TrialRecord, ...]:
        """Its trials that failed for a reason outside the design (``TrialRecord.infra_error``)."""
        return tuple(t for t in self.trials if t.infra_error)

    def success_by_type(self) -> dict[str, float]:
        """Success rate per grasp type present, plus ``overall``."""
        present = [g for g in GRASP_TYPES if any(t.grasp_type == g for t in self.trials)]
        return {**{g: self.success_rate(g) for g in present}, "overall": self.success_rate()}


def _tasks_of(tasks: TaskSet | Iterable[Task]) -> tuple[Task, ...]:
    return tuple(tasks.train) if isinstance(tasks, TaskSet) else tuple(tasks)


class Evaluator:
    """F(theta) for one run: its tasks, protocol, seed and executor, fixed once.

    Args:
        tasks: a TaskSet (its training tasks are used) or a sequence of tasks.
        protocol: a Protocol or its name (``fast``, ``paper``, ``rapid``).
        executor: ``serial``, ``process``, ``ray`` or an ``Executor`` (kept open by its
            owner: ``close`` leaves it be).
        workers: parallel workers of a ``process`` or ``ray`` executor made here.
        seed: perturbation seed; the same seed gives the same outcomes.
        fingers: fix the finger count of every design (2..6), None for free.
        cost_form: ``total`` (supplementary) or ``per_finger`` (main text).
        cost_weight: weight of the cost in the score.
        start_method: multiprocessing start method of a ``process`` executor made here.
        address: Ray cluster address (None starts a local one).
        max_trials_per_worker: trials after which an executor made here replaces a
            worker (0: never).

    Use as a context manager, or call ``close`` (it stops the executor's workers).
    """

    def __init__(
        self,
        tasks: TaskSet | Sequence[Task],
        protocol: Protocol | str = "fast",
        executor: str | Executor = "serial",
        workers: int = 1,
        seed: int = 0,
        fingers: int | None = None,
        cost_form: CostForm = "total",
        cost_weight: float = COST_WEIGHT,
        start_method: str = "forkserver",
        address: str | None = None,
        max_trials_per_worker: int = 0,
    ) -> None:
        check_fingers(fingers)
        self.tasks = _tasks_of(tasks)
        if not self.tasks:
            raise ValueError("an evaluator needs at least one task")
        self.protocol = get_protocol(protocol) if isinstance(protocol, str) else protocol
        self._owns_executor = isinstance(executor, str)
        self.executor = (make_executor(executor, workers, start_method, address,
                                       max_trials_per_worker)
                         if isinstance(executor, str) else executor)
        self.seed = seed
        self.fingers = fingers
        self.cost_form = cost_form
        self.cost_weight = cost_weight

    def __call__(self, thetas: Sequence[np.ndarray] | np.ndarray,
                 tasks: TaskSet | Sequence[Task] | None = None) -> list[Evaluation]:
        """Evaluate designs, shape (n, 185) or a sequence of (185,) arrays, on the run's
        tasks (or on ``tasks``: the novel ones, say); one Evaluation each, in order."""
        checked = [check_theta(t) for t in thetas]
        task_list = self.tasks if tasks is None else _tasks_of(tasks)
        if not task_list:
            raise ValueError("evaluate needs at least one task")
        designs = [decode(t, fingers=self.fingers) for t in checked]
        jobs = [TrialJob(t, self.fingers, task, self.protocol, self.seed)
                for t, d in zip(checked, designs, strict=True) if d.rejection is None
                for task in task_list]
        records = iter(self.executor.run(jobs) if jobs else [])
        out = []
        for theta, design in zip(checked, designs, strict=True):
            cost = morphology_cost(design, self.cost_form)
            trials: tuple[TrialRecord, ...] = ()
            score = None
            if design.rejection is None:
                trials = tuple(next(records) for _ in task_list)
                score = float(np.mean([t.reward for t in trials]) - self.cost_weight * cost)
            out.append(Evaluation(theta, score, cost, design.n_fingers, design.segments,
                                  design.rejection, trials))
        return out

    def close(self) -> None:
        """Stop the executor's workers, if this evaluator made the executor."""
        if self._owns_executor:
            self.executor.close()

    def __enter__(self) -> Evaluator:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def evaluate(
    thetas: Sequence[np.ndarray] | np.ndarray,
    tasks: TaskSet | Sequence[Task],
    protocol: Protocol | str = "fast",
    workers: int = 1,
    executor: str | Executor = "serial",
    seed: int = 0,
    fingers: int | None = None,
    cost_form: CostForm = "total",
    cost_weight: float = COST_WEIGHT,
    start_method: str = "forkserver",
    address: str | None = None,
) -> list[Evaluation]:
    """Evaluate designs once: an ``Evaluator`` built for this call (see its arguments).

    Returns:
        One Evaluation per design, in input order.
    """
    with Evaluator(tasks, protocol, executor, workers, seed, fingers, cost_form, cost_weight,
                   start_method, address) as evaluator:
        return evaluator(thetas)
