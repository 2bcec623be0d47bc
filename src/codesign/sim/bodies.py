"""The bodies of one built grasp scene: what a rollout, a grasp task and a rule read.

``codesign.sim.scene.build_scene`` makes a ``Scene``; the grasp tasks
(:mod:`codesign.sim.grasps`), the termination rules (:mod:`codesign.sim.termination`)
and the rollout (:mod:`codesign.sim.rollout`) read it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Scene:
    """Body ids and the bookkeeping a rollout needs.

    Attributes:
        hand, obj: PyBullet body ids.
        joints: movable joint indices, in the design's joint order.
        targets: target velocity (rad/s) of each joint in ``joints``.
        tips: link indices of the fingertip spheres.
        constraint: the grasp task's constraint (the pinch hand's mounting, the lateral
            plate's holding until its release), or None.
        hand_position: initial base position of the hand (m).
        start_position, start_euler: the object's initial pose.
        object_radius: radius (m) of a sphere about the object's centre of mass
            that contains it.
        object_max_inertia: the object's largest principal moment of inertia (kg m^2).
        hand_reach: no point of the hand is farther than this (m) below its base
            position, whatever its joint angles.
    """

    hand: int
    obj: int
    joints: list[int]
    targets: list[float]
    tips: frozenset[int]
    constraint: int | None
    hand_position: np.ndarray
    start_position: np.ndarray
    start_euler: np.ndarray
    object_radius: float
    object_max_inertia: float
    hand_reach: float
