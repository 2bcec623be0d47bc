"""Termination rules: when a trial's outcome is known before its schedule ends.

The rollout (:mod:`codesign.sim.rollout`) runs the paper's schedule and asks its rule,
after each sample of the grasp phase, whether the trial has certainly failed or the
phase may end; and, in the perturbations, whether to stop at the first step out of the
vicinity. ``FullSchedule`` (the ``paper`` protocol) never ends anything early;
``EarlyStopping`` (``fast``, ``rapid``) cuts only steps whose outcome is already known
(``docs/world.md``, "Protocols").
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
import pybullet as pb

from codesign.sim.bodies import Scene

FELL_IN_GRASP_PHASE = "object fell out of the hand's reach and the vicinity in the grasp phase"

GRAVITY = 9.81  # m/s^2
DECISION_MARGIN = 0.02  # m, slack on the bounds that declare a failure certain
HAND_SAG = 0.25  # m, margin for the pinch hand's constraint yielding (the reference: < 1 mm)


class _Grasp(Protocol):
    """The grasp task's constants a rule reads (a :class:`codesign.sim.grasps.GraspTask`)."""

    @property
    def object_mass(self) -> float: ...  # kg

    @property
    def vicinity_floor(self) -> float: ...  # m, below the start height


class _Schedule(Protocol):
    """The protocol's constants a rule reads (a :class:`codesign.sim.protocol.Protocol`)."""

    @property
    def force_range(self) -> tuple[float, float]: ...  # N

    @property
    def time_step(self) -> float: ...  # s


class RunningTrial(Protocol):
    """What a rule reads of a running trial (a :class:`codesign.sim.rollout.Rollout`)."""

    @property
    def client(self) -> int: ...

    @property
    def scene(self) -> Scene: ...

    @property
    def grasp(self) -> _Grasp: ...

    @property
    def protocol(self) -> _Schedule: ...

    def object_position(self) -> np.ndarray:
        """The object's centre of mass (m), shape (3,)."""
        ...

    def joints_slower_than(self, limit: float) -> bool:
        """Whether every joint turns slower than ``limit`` (rad/s)."""
        ...


class Termination:
    """A rule that may end a grasp phase or a whole trial early; the base runs every step.

    One instance serves one trial (it may count steps across samples).
    """

    stops_at_failure: bool = False
    """Whether the perturbations end at the first step out of the vicinity."""

    def start_phase(self) -> None:
        """A grasp phase (closing or transfer) begins."""

    def after_sample(self, rollout: RunningTrial, chunk: int, touching: bool, speed: float,
                     spin: float, scheduled: bool) -> tuple[str | None, bool]:
        """Decide after a grasp-phase sample standing for ``chunk`` steps.

        Args:
            rollout: the running trial (its measurements).
            chunk: steps since the previous sample.
            touching: whether any part of the hand touches the object.
            speed, spin: the object's linear (m/s) and angular (rad/s) speed.
            scheduled: whether the phase drives something each step (the pinch lift).

        Returns:
            (why the trial has certainly failed, or None; whether the phase is over).
        """
        return None, False


class FullSchedule(Termination):
    """Every step of the schedule runs (the ``paper`` protocol)."""


class EarlyStopping(Termination):
    """End a phase at rest, a trial once its failure is certain.

    Args:
        rest_speed: a phase with nothing scheduled ends once every finger joint and the
            object have moved slower than this (rad/s and m/s) for ``rest_steps`` steps;
            0 never ends a phase early.
        rest_steps: consecutive steps at rest that end such a phase.
        rest_when_held: whether an object the hand touches counts as at rest.
        decide_failures: end the grasp phase once the object cannot be in the vicinity
            when the perturbations start, and the perturbations at the first step out.
    """

    def __init__(self, rest_speed: float, rest_steps: int, rest_when_held: bool,
                 decide_failures: bool) -> None:
        self.rest_speed = rest_speed
        self.rest_steps = rest_steps
        self.rest_when_held = rest_when_held
        self.stops_at_failure = decide_failures
        self._joints_rested = self._object_rested = 0  # consecutive steps at rest

    def start_phase(self) -> None:
        self._joints_rested = self._object_rested = 0

    def after_sample(self, rollout: RunningTrial, chunk: int, touching: bool, speed: float,
                     spin: float, scheduled: bool) -> tuple[str | None, bool]:
        if self.rest_speed > 0:
            at_rest = rollout.joints_slower_than(self.rest_speed)
            self._joints_rested = self._joints_rested + chunk if at_rest else 0
            still = (speed < self.rest_speed and spin < self.rest_speed
                     and (self.rest_when_held or not touching))
            self._object_rested = self._object_rested + chunk if still else 0
        if self.stops_at_failure:
            failure = certain_failure(rollout, touching, speed, spin,
                                      hand_rigid=self._joints_rested >= self.rest_steps,
                                      object_resting=self._object_rested >= self.rest_steps)
            if failure is not None:
                return failure, False
        rested = min(self._joints_rested, self._object_rested) >= self.rest_steps
        return None, not scheduled and rested


def certain_failure(rollout: RunningTrial, touching: bool, speed: float, spin: float,
                    hand_rigid: bool, object_resting: bool) -> str | None:
    """Why the object cannot be in the vicinity when the perturbations start, or None.

    Out of the hand's touch the object moves under gravity (and the pinch
    ground) alone, so its centre of mass never rises more than its kinetic
    energy over m g. If that ceiling is below the vicinity's floor and the
    hand can no longer reach the object (``out_of_reach``), the trial has
    failed: the first perturbation step can lift it by at most F_max / m dt^2
    (``kick``), and the bound keeps ``DECISION_MARGIN`` besides.
    """
    if touching:
        return None
    s, p, grasp, c = rollout.scene, rollout.protocol, rollout.grasp, rollout.client
    pos = rollout.object_position()
    energy = 0.5 * speed**2 + 0.5 * s.object_max_inertia * spin**2 / grasp.object_mass
    rise = energy / GRAVITY
    kick = p.force_range[1] / grasp.object_mass * p.time_step**2
    floor = s.start_position[2] + grasp.vicinity_floor
    if pos[2] + rise >= floor - DECISION_MARGIN - kick:
        return None
    if object_resting:  # it stays as it lies
        lo, hi = (np.asarray(v) for v in pb.getAABB(s.obj, -1, physicsClientId=c))
        top, footprint = hi[2] + rise + DECISION_MARGIN, (lo[:2], hi[:2])
    else:
        top, footprint = pos[2] + rise + s.object_radius + DECISION_MARGIN, None
    if not out_of_reach(rollout, top, footprint, hand_rigid):
        return None
    drift = np.round(pos - s.start_position, 2).tolist()
    return f"{FELL_IN_GRASP_PHASE} (moved {drift} m)"


def out_of_reach(rollout: RunningTrial, top: float, footprint: tuple[np.ndarray, np.ndarray] | None,
                 hand_rigid: bool) -> bool:
    """Whether the hand can no longer touch an object that stays below height ``top`` (m).

    The hand's base never descends (fixed, or lifted) by more than ``HAND_SAG``.
    A hand whose joints have rested and which does not touch the object stays
    as it is, so it can only meet what lies above one of its links; with the
    object's xy ``footprint`` (low and high corners; the object stays put) a
    link outside it cannot either. A hand still moving may reach its base
    height less its reach.
    """
    s, c = rollout.scene, rollout.client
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
