"""One grasp trial: close, transfer, perturb; score it and say why it failed.

``Simulator`` owns one PyBullet DIRECT client and runs trials one after another
in it; nothing about the simulator lives at module level.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pybullet as pb

from codesign.design import Design
from codesign.sim import rewards
from codesign.sim.protocol import Protocol
from codesign.sim.scene import CONSTRAINT_FORCE, Scene, build_scene
from codesign.sim.tasksets import Task

Observer = Callable[[int, Scene], None]  # (client, scene) -> None, e.g. a frame recorder


@dataclass(frozen=True)
class TrialRecord:
    """The outcome of one trial.

    Attributes:
        task: task name (``grasp_type/object``).
        grasp_type: power, pinch or lateral.
        object_name: the object's name.
        reward: episodic reward (sum of the per-step rewards over the paper's schedule).
        success: the object stayed in the vicinity through every perturbation step.
        failure: why the trial failed (None on success).
        steps: simulation steps actually run.
    """

    task: str
    grasp_type: str
    object_name: str
    reward: float
    success: bool
    failure: str | None = None
    steps: int = 0


def trial_seed(seed: int, task_name: str) -> np.random.Generator:
    """The perturbation RNG of a task: the same for every design (common random numbers)."""
    return np.random.default_rng([seed, zlib.crc32(task_name.encode())])


class _Blowup(Exception):
    """The simulation produced NaN or runaway speeds."""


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

    # ------------------------------------------------------------------
    def run(self, design: Design, hand_urdf: str, task: Task, protocol: Protocol, seed: int,
            observer: Observer | None = None, observe_every: int = 0,
            visual: bool = False) -> TrialRecord:
        """Run one trial and return its record; never raises for a physics failure.

        ``observer(client, scene)``, when given, is called before the first step
        and every ``observe_every`` steps (to record frames).
        """
        rollout = _Rollout(self.client, design, task.grasp_type, protocol, observer, observe_every)

        def record(reward: float, success: bool, failure: str | None) -> TrialRecord:
            return TrialRecord(task.name, task.grasp_type, task.object_name, float(reward),
                               success, failure, rollout.steps)

        rollout.scene = build_scene(self.client, design, hand_urdf, task, protocol, visual)
        try:
            reward, success, failure = rollout.execute(trial_seed(seed, task.name))
        except _Blowup as err:
            return record(protocol.worst_reward, False,
                          f"simulation blew up: {err}")
        return record(reward, success, failure)


class _Rollout:
    """The stepping loop of one trial. Reward terms are sampled every ``reward_stride`` steps."""

    def __init__(self, client: int, design: Design, grasp_type: str, protocol: Protocol,
                 observer: Observer | None, observe_every: int) -> None:
        self.client = client
        self.design = design
        self.grasp_type = grasp_type
        self.p = protocol
        self.observer = observer
        self.observe_every = observe_every
        self.scene: Scene | None = None
        self.steps = 0

    # --- measurements ---------------------------------------------------
    def _contact_terms(self) -> tuple[bool, float]:
        """(I_sc, r_to): any contact between two finger links; share of tips on the object."""
        s, c = self.scene, self.client
        self_hits = pb.getContactPoints(bodyA=s.hand, bodyB=s.hand, physicsClientId=c)
        self_collision = any(h[3] >= 0 and h[4] >= 0 for h in self_hits)
        touching = {h[3] for h in pb.getContactPoints(bodyA=s.hand, bodyB=s.obj, physicsClientId=c)}
        return self_collision, len(touching & s.tips) / len(s.tips)

    def _object_pose(self) -> tuple[np.ndarray, np.ndarray]:
        pos, orn = pb.getBasePositionAndOrientation(self.scene.obj, physicsClientId=self.client)
        if not all(math.isfinite(v) for v in pos):
            raise _Blowup(f"object position {pos}")
        return np.asarray(pos), np.asarray(pb.getEulerFromQuaternion(orn))

    def _check_speed(self) -> None:
        lin, _ = pb.getBaseVelocity(self.scene.obj, physicsClientId=self.client)
        speed = math.sqrt(sum(v * v for v in lin))
        if not speed <= self.p.max_speed:
            raise _Blowup(f"object speed {speed:.3g} m/s exceeds {self.p.max_speed:g} m/s")

    def _stalled(self) -> bool:
        states = pb.getJointStates(self.scene.hand, self.scene.joints, physicsClientId=self.client)
        return all(abs(st[1]) < self.p.stall_velocity for st in states)

    def _in_vicinity(self) -> bool:
        pos, euler = self._object_pose()
        s = self.scene
        return rewards.in_vicinity(self.grasp_type, s.start_position, pos, s.start_euler, euler)

    def _step(self) -> None:
        pb.stepSimulation(physicsClientId=self.client)
        self.steps += 1
        if self.observer is not None and self.steps % self.observe_every == 0:
            self.observer(self.client, self.scene)

    # --- phases ----------------------------------------------------------
    def _grasp_phase(self, n_steps: int, on_step: Callable[[int], None] | None,
                     may_stop_early: bool) -> float:
        """Step the grasp-phase schedule; return its reward (skipped steps extrapolated)."""
        stride, reward, stalled, done = self.p.reward_stride, 0.0, 0, 0
        rate = 0.0
        while done < n_steps:
            chunk = min(stride, n_steps - done)
            for k in range(chunk):
                if on_step is not None:
                    on_step(done + k)
                self._step()
            done += chunk
            rate = rewards.grasp_reward(*self._contact_terms())
            reward += rate * chunk
            self._check_speed()
            if may_stop_early and self.p.stall_velocity > 0:
                stalled = stalled + chunk if self._stalled() else 0
                if stalled >= self.p.stall_steps:
                    return reward + rate * (n_steps - done)
        return reward

    def _transfer(self) -> Callable[[int], None] | None:
        """What the transfer phase does each step: lift the pinch hand, release the plate."""
        s, c = self.scene, self.client
        if s.hold_constraint is not None:
            pb.removeConstraint(s.hold_constraint, physicsClientId=c)
            s.hold_constraint = None
        if s.hand_constraint is None:
            return None
        rise = self.p.lift_height / max(self.p.transfer_steps, 1)

        def lift(k: int) -> None:
            pivot = s.hand_position + [0.0, 0.0, rise * (k + 1)]
            pb.changeConstraint(s.hand_constraint, jointChildPivot=pivot.tolist(),
                                maxForce=CONSTRAINT_FORCE, physicsClientId=c)

        return lift

    def execute(self, rng: np.random.Generator) -> tuple[float, bool, str | None]:
        """Run the trial; return (reward, success, failure reason)."""
        p, s = self.p, self.scene
        if self.observer is not None:
            self.observer(self.client, s)
        n_perturb = p.perturb_total_steps
        magnitudes = rng.uniform(*p.force_range, size=p.perturb_directions)
        directions = rewards.perturb_directions(p.perturb_directions)

        reward = self._grasp_phase(p.close_steps, None, may_stop_early=True)
        reward += self._grasp_phase(p.transfer_steps, self._transfer(), may_stop_early=False)
        if p.stop_when_decided and not self._in_vicinity():
            pos, _ = self._object_pose()
            drift = np.round(pos - s.start_position, 2).tolist()
            return (reward - rewards.OUT_OF_VICINITY_PENALTY * n_perturb, False,
                    f"object left the vicinity during the grasp phase (moved {drift} m)")

        failure: str | None = None
        tip_ratio = 0.0
        obj, client, grasp = s.obj, self.client, self.grasp_type
        start, start_euler = tuple(s.start_position), tuple(s.start_euler)
        pos, orn = pb.getBasePositionAndOrientation(obj, physicsClientId=client)
        for d in range(p.perturb_directions):
            force = (magnitudes[d] * directions[d]).tolist()
            magnitude = float(magnitudes[d])
            for k in range(p.perturb_steps):
                pb.applyExternalForce(obj, -1, force, pos, pb.WORLD_FRAME, physicsClientId=client)
                self._step()
                if k % p.reward_stride == 0:
                    tip_ratio = self._contact_terms()[1]
                    self._check_speed()
                pos, orn = pb.getBasePositionAndOrientation(obj, physicsClientId=client)
                euler = pb.getEulerFromQuaternion(orn) if grasp == "lateral" else start_euler
                inside = rewards.in_vicinity(grasp, start, pos, start_euler, euler)
                reward += rewards.perturb_reward(inside, magnitude, tip_ratio)
                if not inside and failure is None:
                    if not all(math.isfinite(v) for v in pos):
                        raise _Blowup(f"object position {pos}")
                    failure = (f"object left the vicinity under perturbation {d + 1}/"
                               f"{p.perturb_directions} ({magnitude:.0f} N, moved "
                               f"{np.round(np.subtract(pos, start), 2).tolist()} m)")
                    if p.stop_when_decided:
                        left = n_perturb - (d * p.perturb_steps + k + 1)
                        return reward - rewards.OUT_OF_VICINITY_PENALTY * left, False, failure
        return reward, failure is None, failure
