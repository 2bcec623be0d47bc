"""One grasp trial: build the scene, roll it out, record the outcome and why it failed.

``Simulator`` owns one PyBullet DIRECT client and runs trials one after another
in it; nothing about the simulator lives at module level.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass, field

import numpy as np
import pybullet as pb

from codesign.design import Design
from codesign.sim.protocol import Protocol
from codesign.sim.rollout import Blowup, Observer, Rollout
from codesign.sim.scene import build_scene
from codesign.sim.tasksets import Task
from codesign.sim.termination import Termination


@dataclass(frozen=True)
class TrialRecord:
    """The outcome of one trial.

    Attributes:
        task: task name (``grasp_type/object``).
        grasp_type: power, pinch or lateral.
        object_name: the object's name.
        reward: episodic reward: the sum of the per-step rewards over the schedule,
            counted in paper steps (``Protocol.step_weight``).
        success: the object stayed in the vicinity through every perturbation step.
        failure: why the trial failed (None on success).
        steps: simulation steps actually run.
        infra_error: the trial failed for a reason outside the design (it raised: a
            missing or broken object file, a PyBullet error; its worker died or ran past
            the protocol's ``trial_deadline``). Such a trial says nothing about the hand:
            the app stops the run rather than score it. A blowup of the simulation
            (``rollout.Blowup``) is the design's doing: a grasp failure, not this.
        cpu_seconds: CPU seconds the trial took in the thread that ran it (0 where it
            was not measured); not part of a record's equality.
    """

    task: str
    grasp_type: str
    object_name: str
    reward: float
    success: bool
    failure: str | None = None
    steps: int = 0
    infra_error: bool = False
    cpu_seconds: float = field(default=0.0, compare=False)

    @classmethod
    def failed(cls, task: Task, protocol: Protocol, reason: str, steps: int = 0,
               infra_error: bool = False) -> TrialRecord:
        """A trial that produced no reward (it blew up, raised or killed its worker):
        ``protocol.worst_reward``, no success, ``reason`` as its failure; ``infra_error``
        for a failure that is not the design's (it raised, its worker died or hung)."""
        return cls(task.name, task.grasp_type, task.object_name, protocol.worst_reward, False,
                   reason, steps, infra_error)


def trial_seed(seed: int, task_name: str) -> np.random.Generator:
    """The perturbation RNG of a task: the same for every design (common random numbers)."""
    return np.random.default_rng([seed, zlib.crc32(task_name.encode())])


class Simulator:
    """A PyBullet DIRECT client that runs grasp trials.

    Use as a context manager, or call ``close``.
    """

    def __init__(self) -> None:
        self.client = pb.connect(pb.DIRECT)

    def close(self) -> None:
        if self.client >= 0 and pb.isConnected(self.client):
            pb.disconnect(self.client)
        self.client = -1

    def __enter__(self) -> Simulator:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def run(self, design: Design, task: Task, protocol: Protocol, seed: int,
            observer: Observer | None = None, observe_every: int = 0, visual: bool = False,
            termination: Termination | None = None,
            on_held: Observer | None = None) -> TrialRecord:
        """Run one trial and return its record; never raises for a physics failure.

        Args:
            design: the hand.
            task: grasp type and object.
            protocol: schedule and physics.
            seed: perturbation seed (with the task's name, see ``trial_seed``).
            observer: called as ``observer(client, scene)`` before the first step and
                every ``observe_every`` steps (to record frames).
            visual: load the object's display mesh (for pictures).
            termination: when to end early (default: the protocol's rule).
            on_held: called as ``on_held(client, scene)`` at the end of the grasp schedule.
        """
        scene = build_scene(self.client, design, task, protocol, visual)
        rollout = Rollout(self.client, scene, task.grasp, protocol, termination, observer,
                          observe_every, on_held)
        try:
            reward, success, failure = rollout.run(trial_seed(seed, task.name))
        except Blowup as err:
            return TrialRecord.failed(task, protocol, f"simulation blew up: {err}", rollout.steps)
        return TrialRecord(task.name, task.grasp_type, task.object_name,
                           float(reward * protocol.step_weight), success, failure, rollout.steps)
