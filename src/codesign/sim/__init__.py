"""The grasp world: objects and task sets, grasp trials, and the evaluator F(theta).

Public API: ``load_taskset``, ``Task``, ``TaskSet``, ``get_protocol``, ``Protocol``,
``evaluate``, ``Evaluation``, ``TrialRecord``, ``Simulator``, ``render_hand``,
``record_grasp``, ``WorkerPool``, ``EXECUTORS``.
"""

from codesign.sim.evaluator import EXECUTORS, Evaluation, WorkerPool, evaluate
from codesign.sim.protocol import PROTOCOLS, Protocol, get_protocol
from codesign.sim.render import record_grasp, render_hand
from codesign.sim.tasksets import Task, TaskSet, load_taskset
from codesign.sim.trial import Simulator, TrialRecord

__all__ = [
    "EXECUTORS",
    "PROTOCOLS",
    "Evaluation",
    "Protocol",
    "Simulator",
    "Task",
    "TaskSet",
    "TrialRecord",
    "WorkerPool",
    "evaluate",
    "get_protocol",
    "load_taskset",
    "record_grasp",
    "render_hand",
]
