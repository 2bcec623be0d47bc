"""The stepping loop of one trial: drive, step, sample; close, transfer, perturb.

The grasp task says what the transfer phase drives (:meth:`GraspTask.transfer`) and
whether the object is in the vicinity; the termination rule (:mod:`codesign.sim.termination`)
says when a phase or the trial may end early. Reward terms are sampled every
``reward_stride`` steps; steps not run take the last sampled reward, and steps skipped
after a failure count as out of the vicinity.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pybullet as pb

from codesign.sim import rewards
from codesign.sim.bodies import Scene
from codesign.sim.grasps import Drive, GraspTask
from codesign.sim.protocol import Protocol
from codesign.sim.termination import Termination

Observer = Callable[[int, Scene], None]  # (client, scene) -> None, e.g. a frame recorder

# How failure reasons begin (with termination.FELL_IN_GRASP_PHASE under early stopping).
OUT_WHEN_PERTURBED = "object was out of the vicinity when the perturbations began"
SHAKEN_OUT = "object left the vicinity under perturbation"


class Blowup(Exception):
    """The simulation produced NaN or runaway speeds."""


class Rollout:
    """One trial of a built scene.

    Args:
        client: the PyBullet client the scene lives in.
        scene: the built scene (``build_scene``).
        grasp: the task's grasp type.
        protocol: the schedule and physics.
        termination: when to end early (default: the protocol's rule).
        observer: called as ``observer(client, scene)`` before the first step and every
            ``observe_every`` steps (to record frames).
        on_held: called as ``on_held(client, scene)`` once the grasp schedule (closing and
            transfer) is over, before the perturbations (a picture of the grasp).
    """

    def __init__(self, client: int, scene: Scene, grasp: GraspTask, protocol: Protocol,
                 termination: Termination | None = None, observer: Observer | None = None,
                 observe_every: int = 0, on_held: Observer | None = None) -> None:
        self.client = client
        self.scene = scene
        self.grasp = grasp
        self.protocol = protocol
        self.termination = protocol.termination if termination is None else termination
        self.observer = observer
        self.observe_every = observe_every
        self.on_held = on_held
        self.steps = 0

    # --- measurements ---------------------------------------------------
    def contact_terms(self) -> tuple[bool, float, bool]:
        """(I_sc, r_to, touching): any contact between two finger links; share of tips
        on the object; whether any part of the hand touches the object."""
        s = self.scene
        # one query for all of the hand's contacts: each lists the hand as body A
        hits = pb.getContactPoints(bodyA=s.hand, physicsClientId=self.client)
        self_collision = any(h[2] == s.hand and h[3] >= 0 and h[4] >= 0 for h in hits)
        touching = {h[3] for h in hits if h[2] == s.obj}
        return self_collision, len(touching & s.tips) / len(s.tips), bool(touching)

    def object_position(self) -> np.ndarray:
        """The object's centre of mass (m), shape (3,); raises ``Blowup`` when not finite."""
        pos, _ = pb.getBasePositionAndOrientation(self.scene.obj, physicsClientId=self.client)
        if not all(math.isfinite(v) for v in pos):
            raise Blowup(f"object position {pos}")
        return np.asarray(pos)

    def object_velocity(self) -> tuple[float, float]:
        """(linear speed m/s, angular speed rad/s) of the object; raises ``Blowup``."""
        lin, ang = pb.getBaseVelocity(self.scene.obj, physicsClientId=self.client)
        speed = math.sqrt(sum(v * v for v in lin))
        if not speed <= self.protocol.max_speed:
            raise Blowup(f"object speed {speed:.3g} m/s exceeds {self.protocol.max_speed:g} m/s")
        return speed, math.sqrt(sum(w * w for w in ang))

    def joints_slower_than(self, limit: float) -> bool:
        """Whether every finger joint moves slower than ``limit`` (rad/s)."""
        states = pb.getJointStates(self.scene.hand, self.scene.joints, physicsClientId=self.client)
        return all(abs(st[1]) < limit for st in states)

    def step(self) -> None:
        pb.stepSimulation(physicsClientId=self.client)
        self.steps += 1
        if self.observer is not None and self.steps % self.observe_every == 0:
            self.observer(self.client, self.scene)

    # --- phases ----------------------------------------------------------
    def grasp_phase(self, n_steps: int, drive: Drive | None,
                    steps_after: int) -> tuple[float, str | None]:
        """Step one part of the grasp schedule; return (reward, failure if it became certain).

        ``drive(k)`` runs before step k (the pinch lift). After each sample the
        termination rule may end the phase (the steps not run repeat the last
        sampled reward) or the trial (so do the ``steps_after`` grasp steps that follow).
        """
        stride, reward, done = self.protocol.reward_stride, 0.0, 0
        self.termination.start_phase()
        while done < n_steps:
            chunk = min(stride, n_steps - done)
            for k in range(chunk):
                if drive is not None:
                    drive(done + k)
                self.step()
            done += chunk
            self_collision, tip_ratio, touching = self.contact_terms()
            rate = rewards.grasp_reward(self_collision, tip_ratio)
            reward += rate * chunk
            speed, spin = self.object_velocity()
            failure, over = self.termination.after_sample(self, chunk, touching, speed, spin,
                                                          scheduled=drive is not None)
            if failure is not None:
                return reward + rate * (n_steps - done + steps_after), failure
            if over:
                return reward + rate * (n_steps - done), None
        return reward, None

    def perturb_phase(self, rng: np.random.Generator,
                      reward: float) -> tuple[float, str | None]:
        """The perturbations, their rewards added to ``reward`` step by step (the order
        of the float sums is the trial's): (reward, why the object left the vicinity).

        The rule may stop at the first step out of the vicinity; the steps left count
        as out of it.
        """
        p, s, grasp, client = self.protocol, self.scene, self.grasp, self.client
        n_perturb = p.perturb_total_steps
        magnitudes = rng.uniform(*p.force_range, size=p.perturb_directions)
        directions = rewards.perturb_directions(p.perturb_directions)
        failure, tip_ratio = None, 0.0
        obj = s.obj
        start, start_euler = tuple(s.start_position), tuple(s.start_euler)
        pos, orn = pb.getBasePositionAndOrientation(obj, physicsClientId=client)
        out_at_start = not grasp.in_vicinity(start, pos, start_euler,
                                             pb.getEulerFromQuaternion(orn))
        for d in range(p.perturb_directions):
            force = (magnitudes[d] * directions[d]).tolist()
            magnitude = float(magnitudes[d])
            for k in range(p.perturb_steps):
                pb.applyExternalForce(obj, -1, force, pos, pb.WORLD_FRAME, physicsClientId=client)
                self.step()
                if k % p.reward_stride == 0:
                    tip_ratio = self.contact_terms()[1]
                    self.object_velocity()
                pos, orn = pb.getBasePositionAndOrientation(obj, physicsClientId=client)
                euler = pb.getEulerFromQuaternion(orn) if grasp.uses_orientation else start_euler
                inside = grasp.in_vicinity(start, pos, start_euler, euler)
                reward += rewards.perturb_reward(inside, magnitude, tip_ratio)
                if not inside and failure is None:
                    if not all(math.isfinite(v) for v in pos):
                        raise Blowup(f"object position {pos}")
                    moved = np.round(np.subtract(pos, start), 2).tolist()
                    failure = (f"{OUT_WHEN_PERTURBED} (moved {moved} m)"
                               if out_at_start and d == k == 0 else
                               f"{SHAKEN_OUT} {d + 1}/{p.perturb_directions} "
                               f"({magnitude:.0f} N, moved {moved} m)")
                    if self.termination.stops_at_failure:
                        left = n_perturb - (d * p.perturb_steps + k + 1)
                        return reward - rewards.OUT_OF_VICINITY_PENALTY * left, failure
        return reward, failure

    def grasp_schedule(self) -> tuple[float, str | None]:
        """Close, then transfer (unless closing already failed): (reward, failure if it
        became certain).

        Raises:
            Blowup: the simulation produced NaN or runaway speeds.
        """
        p = self.protocol
        reward, failure = self.grasp_phase(p.close_steps, None, steps_after=p.transfer_steps)
        if failure is None:
            drive = self.grasp.transfer(self.client, self.scene, p)
            transfer_reward, failure = self.grasp_phase(p.transfer_steps, drive, 0)
            reward += transfer_reward
        return reward, failure

    def run(self, rng: np.random.Generator) -> tuple[float, bool, str | None]:
        """Run the trial; return (reward summed per simulated step, success, failure reason).

        Raises:
            Blowup: the simulation produced NaN or runaway speeds.
        """
        p = self.protocol
        if self.observer is not None:
            self.observer(self.client, self.scene)
        reward, failure = self.grasp_schedule()
        if self.on_held is not None:
            self.on_held(self.client, self.scene)
        if failure is not None:
            return (reward - rewards.OUT_OF_VICINITY_PENALTY * p.perturb_total_steps, False,
                    failure)
        reward, failure = self.perturb_phase(rng, reward)
        return reward, failure is None, failure
