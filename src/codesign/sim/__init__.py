"""The grasp world: objects and task sets, grasp tasks, trials, and the evaluator F(theta).

Public API: ``load_taskset``, ``Task``, ``TaskSet``, ``GraspTask`` (and ``GRASPS``,
``get_grasp``), ``get_protocol``, ``Protocol``, ``Evaluator``, ``evaluate``,
``Evaluation``, ``TrialRecord``, ``Simulator``, ``make_executor``, ``Executor``,
``EXECUTORS``, ``ExecutorLost``, ``render_hand``, ``record_grasp``, ``film_grasp``
(``GraspFilm``), ``picture_tasks``.
"""

from codesign.sim.evaluator import Evaluation, Evaluator, evaluate
from codesign.sim.executors import EXECUTORS, Executor, ExecutorLost, make_executor
from codesign.sim.grasps import GRASPS, GraspTask, get_grasp
from codesign.sim.protocol import PROTOCOLS, Protocol, get_protocol
from codesign.sim.render import GraspFilm, film_grasp, picture_tasks, record_grasp, render_hand
from codesign.sim.tasksets import WORLD_FIELDS, Task, TaskSet, load_taskset, retuned_taskset
from codesign.sim.trial import Simulator, TrialRecord

__all__ = [
    "WORLD_FIELDS",
    "retuned_taskset",
    "EXECUTORS",
    "GRASPS",
    "PROTOCOLS",
    "Evaluation",
    "Evaluator",
    "Executor",
    "ExecutorLost",
    "GraspFilm",
    "GraspTask",
    "Protocol",
    "Simulator",
    "Task",
    "TaskSet",
    "TrialRecord",
    "evaluate",
    "film_grasp",
    "get_grasp",
    "get_protocol",
    "load_taskset",
    "make_executor",
    "picture_tasks",
    "record_grasp",
    "render_hand",
]
