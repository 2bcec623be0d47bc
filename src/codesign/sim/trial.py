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
        reward: episodic reward: the sum of the per-step rewards over the schedule,
            counted in paper steps (``Protocol.step_weight``).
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
        return record(reward * protocol.step_weight, success, failure)


# How failure reasons begin, one per way a trial can fail in the stepping loop.
FELL_IN_GRASP_PHASE = "object fell out of the hand's reach and the vicinity in the grasp phase"
OUT_WHEN_PERTURBED = "object was out of the vicinity when the perturbations began"
SHAKEN_OUT = "object left the vicinity under perturbation"

GRAVITY = 9.81  # m/s^2
DECISION_MARGIN = 0.02  # m, slack on the bounds that declare a failure certain
HAND_SAG = 0.25  # m, margin for the pinch hand's constraint yielding (the reference: < 1 mm)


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
    def _contact_terms(self) -> tuple[bool, float, bool]:
        """(I_sc, r_to, touching): any contact between two finger links; share of tips
        on the object; whether any part of the hand touches the object."""
        s = self.scene
        # one query for all of the hand's contacts: each lists the hand as body A
        hits = pb.getContactPoints(bodyA=s.hand, physicsClientId=self.client)
        self_collision = any(h[2] == s.hand and h[3] >= 0 and h[4] >= 0 for h in hits)
        touching = {h[3] for h in hits if h[2] == s.obj}
        return self_collision, len(touching & s.tips) / len(s.tips), bool(touching)

    def _object_position(self) -> np.ndarray:
        """The object's centre of mass (m), shape (3,); raises ``_Blowup`` when not finite."""
        pos, _ = pb.getBasePositionAndOrientation(self.scene.obj, physicsClientId=self.client)
        if not all(math.isfinite(v) for v in pos):
            raise _Blowup(f"object position {pos}")
        return np.asarray(pos)

    def _object_velocity(self) -> tuple[float, float]:
        """(linear speed m/s, angular speed rad/s) of the object; raises ``_Blowup``."""
        lin, ang = pb.getBaseVelocity(self.scene.obj, physicsClientId=self.client)
        speed = math.sqrt(sum(v * v for v in lin))
        if not speed <= self.p.max_speed:
            raise _Blowup(f"object speed {speed:.3g} m/s exceeds {self.p.max_speed:g} m/s")
        return speed, math.sqrt(sum(w * w for w in ang))

    def _joints_at_rest(self) -> bool:
        states = pb.getJointStates(self.scene.hand, self.scene.joints, physicsClientId=self.client)
        return all(abs(st[1]) < self.p.rest_speed for st in states)

    def _out_of_reach(self, top: float, footprint: tuple[np.ndarray, np.ndarray] | None,
                      hand_rigid: bool) -> bool:
        """Whether the hand can no longer touch an object that stays below height ``top`` (m).

        The hand's base never descends (fixed, or lifted) by more than ``HAND_SAG``.
        A hand whose joints have rested and which does not touch the object stays
        as it is, so it can only meet what lies above one of its links; with the
        object's xy ``footprint`` (low and high corners; the object stays put) a
        link outside it cannot either. A hand still moving may reach its base
        height less its reach.
        """
        s, c = self.scene, self.client
        if not hand_rigid:
            base_z = pb.getBasePositionAndOrientation(s.hand, physicsClientId=c)[0][2]
            return top < base_z - s.hand_reach - HAND_SAG
        for link in range(-1, pb.getNumJoints(s.hand, physicsClientId=c)):
            lo, hi = pb.getAABB(s.hand, link, physicsClientId=c)
            if lo[2] - HAND_SAG > top:
                continue
            if footprint is None:
                return False
            low, high = footprint
            if all(lo[i] < high[i] + DECISION_MARGIN and hi[i] > low[i] - DECISION_MARGIN
                   for i in (0, 1)):
                return False
        return True

    def _certain_failure(self, touching: bool, speed: float, spin: float, hand_rigid: bool,
                         object_resting: bool) -> str | None:
        """Why the object cannot be in the vicinity when the perturbations start, or None.

        Out of the hand's touch the object moves under gravity (and the pinch
        ground) alone, so its centre of mass never rises more than its kinetic
        energy over m g. If that ceiling is below the vicinity's floor and the
        hand can no longer reach the object (``_out_of_reach``), the trial has
        failed: the first perturbation step can lift it by at most F_max / m dt^2
        (``kick``), and the bound keeps ``DECISION_MARGIN`` besides.
        """
        if touching:
            return None
        s, p, c = self.scene, self.p, self.client
        pos = self._object_position()
        mass = p.object_mass[self.grasp_type]
        energy = 0.5 * speed**2 + 0.5 * s.object_max_inertia * spin**2 / mass
        rise = energy / GRAVITY
        kick = p.force_range[1] / mass * p.time_step**2
        floor = s.start_position[2] + rewards.vicinity_floor(self.grasp_type)
        if pos[2] + rise >= floor - DECISION_MARGIN - kick:
            return None
        if object_resting:  # it stays as it lies
            lo, hi = (np.asarray(v) for v in pb.getAABB(s.obj, -1, physicsClientId=c))
            top, footprint = hi[2] + rise + DECISION_MARGIN, (lo[:2], hi[:2])
        else:
            top, footprint = pos[2] + rise + s.object_radius + DECISION_MARGIN, None
        if not self._out_of_reach(top, footprint, hand_rigid):
            return None
        drift = np.round(pos - s.start_position, 2).tolist()
        return f"{FELL_IN_GRASP_PHASE} (moved {drift} m)"

    def _step(self) -> None:
        pb.stepSimulation(physicsClientId=self.client)
        self.steps += 1
        if self.observer is not None and self.steps % self.observe_every == 0:
            self.observer(self.client, self.scene)

    # --- phases ----------------------------------------------------------
    def _grasp_phase(self, n_steps: int, drive: Callable[[int], None] | None,
                     steps_after: int) -> tuple[float, str | None]:
        """Step one part of the grasp schedule; return (reward, failure if it became certain).

        ``drive(k)`` runs before step k (the pinch lift); without one nothing is
        scheduled, and with ``rest_speed`` the phase ends once the hand's joints
        and the object have rested for ``rest_steps`` (with ``rest_when_held``
        false, only an object the hand does not touch counts as at rest: a held
        one may creep and slip long after it seems still). Steps not run (to the end of the phase,
        and the ``steps_after`` grasp steps that follow it when the trial has
        failed) repeat the last sampled reward.
        """
        p = self.p
        stride, reward, done = p.reward_stride, 0.0, 0
        joints_rested = object_rested = 0  # consecutive steps at rest
        while done < n_steps:
            chunk = min(stride, n_steps - done)
            for k in range(chunk):
                if drive is not None:
                    drive(done + k)
                self._step()
            done += chunk
            self_collision, tip_ratio, touching = self._contact_terms()
            rate = rewards.grasp_reward(self_collision, tip_ratio)
            reward += rate * chunk
            speed, spin = self._object_velocity()
            if p.rest_speed > 0:
                joints_rested = joints_rested + chunk if self._joints_at_rest() else 0
                still = (speed < p.rest_speed and spin < p.rest_speed
                         and (p.rest_when_held or not touching))
                object_rested = object_rested + chunk if still else 0
            if p.stop_when_decided:
                failure = self._certain_failure(touching, speed, spin,
                                                hand_rigid=joints_rested >= p.rest_steps,
                                                object_resting=object_rested >= p.rest_steps)
                if failure is not None:
                    return reward + rate * (n_steps - done + steps_after), failure
            if drive is None and min(joints_rested, object_rested) >= p.rest_steps:
                return reward + rate * (n_steps - done), None
        return reward, None

    def _transfer(self) -> Callable[[int], None] | None:
        """What the transfer phase does each step: lift the pinch hand, release the plate."""
        s, c = self.scene, self.client
        if s.hold_constraint is not None:
            pb.removeConstraint(s.hold_constraint, physicsClientId=c)
            s.hold_constraint = None
        if s.hand_constraint is None:
            return None
        rise = self.p.lift_height[self.grasp_type] / max(self.p.transfer_steps, 1)

        def lift(k: int) -> None:
            pivot = s.hand_position + [0.0, 0.0, rise * (k + 1)]
            pb.changeConstraint(s.hand_constraint, jointChildPivot=pivot.tolist(),
                                maxForce=CONSTRAINT_FORCE, physicsClientId=c)

        return lift

    def execute(self, rng: np.random.Generator) -> tuple[float, bool, str | None]:
        """Run the trial; return (reward summed per simulated step, success, failure reason)."""
        p, s = self.p, self.scene
        if self.observer is not None:
            self.observer(self.client, s)
        n_perturb = p.perturb_total_steps
        magnitudes = rng.uniform(*p.force_range, size=p.perturb_directions)
        directions = rewards.perturb_directions(p.perturb_directions)

        reward, failure = self._grasp_phase(p.close_steps, None, steps_after=p.transfer_steps)
        if failure is None:
            transfer_reward, failure = self._grasp_phase(p.transfer_steps, self._transfer(), 0)
            reward += transfer_reward
        if failure is not None:
            return reward - rewards.OUT_OF_VICINITY_PENALTY * n_perturb, False, failure

        tip_ratio = 0.0
        obj, client, grasp = s.obj, self.client, self.grasp_type
        start, start_euler = tuple(s.start_position), tuple(s.start_euler)
        pos, orn = pb.getBasePositionAndOrientation(obj, physicsClientId=client)
        out_at_start = not rewards.in_vicinity(grasp, start, pos, start_euler,
                                               pb.getEulerFromQuaternion(orn))
        for d in range(p.perturb_directions):
            force = (magnitudes[d] * directions[d]).tolist()
            magnitude = float(magnitudes[d])
            for k in range(p.perturb_steps):
                pb.applyExternalForce(obj, -1, force, pos, pb.WORLD_FRAME, physicsClientId=client)
                self._step()
                if k % p.reward_stride == 0:
                    tip_ratio = self._contact_terms()[1]
                    self._object_velocity()
                pos, orn = pb.getBasePositionAndOrientation(obj, physicsClientId=client)
                euler = pb.getEulerFromQuaternion(orn) if grasp == "lateral" else start_euler
                inside = rewards.in_vicinity(grasp, start, pos, start_euler, euler)
                reward += rewards.perturb_reward(inside, magnitude, tip_ratio)
                if not inside and failure is None:
                    if not all(math.isfinite(v) for v in pos):
                        raise _Blowup(f"object position {pos}")
                    moved = np.round(np.subtract(pos, start), 2).tolist()
                    failure = (f"{OUT_WHEN_PERTURBED} (moved {moved} m)"
                               if out_at_start and d == k == 0 else
                               f"{SHAKEN_OUT} {d + 1}/{p.perturb_directions} "
                               f"({magnitude:.0f} N, moved {moved} m)")
                    if p.stop_when_decided:
                        left = n_perturb - (d * p.perturb_steps + k + 1)
                        return reward - rewards.OUT_OF_VICINITY_PENALTY * left, False, failure
        return reward, failure is None, failure
