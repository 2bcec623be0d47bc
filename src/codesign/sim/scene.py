"""Building one grasp scene: where the hand and the object go for each grasp type.

Poses (world z up, gravity -9.81 m/s^2; ``gap`` = palm face to the object's near
side along the palm normal, ``protocol.nominal_gap[g] + design.hand_height``,
clamped so that nothing starts in contact):

* power: palm up at ``HAND_HEIGHT``, fixed; the object is dropped from ``gap``
  onto the palm centre (it starts in the hand); no ground.
* pinch: palm down above an object resting on the ground (z = 0); the palm is
  raised further when needed so that the straight fingers clear the ground.
  The hand hangs from a stiff fixed constraint on its base link frame (the palm
  face, where it was placed) that lifts it during transfer.
* lateral: palm facing +x at ``HAND_HEIGHT``, fixed; a thin plate stands in
  front of it, its thin axis along y (so fingers mounted near 90 and 270 deg
  squeeze its faces), held in place until the transfer phase releases it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pybullet as pb
from scipy.spatial.transform import Rotation

from codesign.design import PALM_RADIUS, PALM_THICKNESS, Design
from codesign.sim.protocol import Protocol
from codesign.sim.tasksets import Task

HAND_HEIGHT = 10.0  # m, palm height for power and lateral (no ground below)
MIN_GAP = 0.05  # m, smallest initial palm-to-object gap
CONSTRAINT_FORCE = 1e7  # N, the pinch hand's mounting constraint
SELF_COLLISION_FLAGS = pb.URDF_USE_SELF_COLLISION | pb.URDF_USE_SELF_COLLISION_EXCLUDE_PARENT

PALM_ORIENTATION = {  # quaternions (x, y, z, w) turning the palm normal (+z) to its task direction
    "power": (0.0, 0.0, 0.0, 1.0),
    "pinch": tuple(Rotation.from_euler("x", np.pi).as_quat()),
    "lateral": tuple(Rotation.from_euler("y", np.pi / 2).as_quat()),
}


@dataclass
class Scene:
    """Body ids and the bookkeeping a rollout needs.

    Attributes:
        hand, obj: PyBullet body ids.
        joints: movable joint indices, in the design's joint order.
        targets: target velocity (rad/s) of each joint in ``joints``.
        tips: link indices of the fingertip spheres.
        hand_constraint: the pinch hand's mounting constraint, or None.
        hold_constraint: the lateral plate's holding constraint, or None.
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
    hand_constraint: int | None
    hold_constraint: int | None
    hand_position: np.ndarray
    start_position: np.ndarray
    start_euler: np.ndarray
    object_radius: float
    object_max_inertia: float
    hand_reach: float


def _plate_orientation(extents: np.ndarray) -> tuple[float, ...]:
    """Rotate a plate so its thinnest axis lies along y and its longest along x."""
    thin, middle, longest = np.argsort(extents)
    matrix = np.zeros((3, 3))
    matrix[0, longest] = 1.0
    matrix[1, thin] = 1.0
    matrix[2, middle] = 1.0
    if np.linalg.det(matrix) < 0:
        matrix[2, middle] = -1.0
    return tuple(Rotation.from_matrix(matrix).as_quat())


def _base_frame_in_inertial(client: int, body: int) -> tuple[float, float, float]:
    """Position (m) of a body's base link frame in its base inertial frame.

    PyBullet's constraint frames are relative to the inertial frame (the centre of
    mass); pivoting there would let the palm, whose centre of mass lies half its
    thickness behind its face, drop by that much onto the pivot.
    """
    info = pb.getDynamicsInfo(body, -1, physicsClientId=client)
    position, _ = pb.invertTransform(info[3], info[4])
    return tuple(position)


def _finger_reach(design: Design) -> float:
    """Length of the longest straight finger, tip included (m)."""
    return max(sum(ls) + r for ls, r in zip(design.segment_lengths, design.tip_radii, strict=True))


def build_scene(client: int, design: Design, hand_urdf: str, task: Task, protocol: Protocol,
                visual: bool = False) -> Scene:
    """Reset the world of ``client`` and set up one trial (see the module docstring).

    ``visual`` loads the object's display mesh (for pictures) instead of its
    collision parts (faster to load, same physics).
    """
    grasp_type = task.grasp_type
    pb.resetSimulation(physicsClientId=client)
    pb.setGravity(0, 0, -9.81, physicsClientId=client)
    pb.setPhysicsEngineParameter(fixedTimeStep=protocol.time_step,
                                 numSolverIterations=protocol.solver_iterations,
                                 physicsClientId=client)
    scale = protocol.object_scale[grasp_type]
    obj = pb.loadURDF(task.urdf_path if visual else task.sim_urdf_path, globalScaling=scale,
                      physicsClientId=client)
    mass = protocol.object_mass[grasp_type]
    inertia = [i * mass * scale**2 for i in task.inertia]
    pb.changeDynamics(obj, -1, mass=mass, localInertiaDiagonal=inertia,
                      lateralFriction=protocol.object_friction[grasp_type],
                      spinningFriction=protocol.object_spinning_friction, physicsClientId=client)

    orientation = (0.0, 0.0, 0.0, 1.0)
    lo, hi = (np.asarray(v) for v in pb.getAABB(obj, -1, physicsClientId=client))
    if grasp_type == "lateral":
        orientation = _plate_orientation(hi - lo)
        pb.resetBasePositionAndOrientation(obj, (0, 0, 0), orientation, physicsClientId=client)
        lo, hi = (np.asarray(v) for v in pb.getAABB(obj, -1, physicsClientId=client))
    centre_offset = (lo + hi) / 2  # AABB centre relative to the base (CoM) position
    half = (hi - lo) / 2
    gap = max(MIN_GAP, protocol.nominal_gap[grasp_type] + design.hand_height)

    hand_constraint = hold_constraint = None
    if grasp_type == "power":
        hand_pos = np.array([0.0, 0.0, HAND_HEIGHT])
        obj_centre = hand_pos + [0.0, 0.0, gap + half[2]]
    elif grasp_type == "pinch":
        plane = pb.createCollisionShape(pb.GEOM_PLANE, physicsClientId=client)
        ground = pb.createMultiBody(0, plane, physicsClientId=client)
        pb.changeDynamics(ground, -1, lateralFriction=protocol.object_friction[grasp_type],
                          physicsClientId=client)
        obj_centre = np.array([0.0, 0.0, half[2] + 1e-3])
        palm_z = max(obj_centre[2] + half[2] + gap, _finger_reach(design) + MIN_GAP)
        hand_pos = np.array([0.0, 0.0, palm_z])
    else:
        obj_centre = np.array([0.0, 0.0, HAND_HEIGHT])
        hand_pos = obj_centre - [half[0] + gap, 0.0, 0.0]
    obj_pos = obj_centre - centre_offset
    pb.resetBasePositionAndOrientation(obj, obj_pos, orientation, physicsClientId=client)

    hand = pb.loadURDF(hand_urdf, hand_pos, PALM_ORIENTATION[grasp_type],
                       useFixedBase=grasp_type != "pinch", flags=SELF_COLLISION_FLAGS,
                       physicsClientId=client)
    if grasp_type == "pinch":
        hand_constraint = pb.createConstraint(
            hand, -1, -1, -1, pb.JOINT_FIXED, (0, 0, 0), _base_frame_in_inertial(client, hand),
            hand_pos, childFrameOrientation=PALM_ORIENTATION["pinch"], physicsClientId=client)
        pb.changeConstraint(hand_constraint, maxForce=CONSTRAINT_FORCE, physicsClientId=client)
    elif grasp_type == "lateral":
        hold_constraint = pb.createConstraint(
            obj, -1, -1, -1, pb.JOINT_FIXED, (0, 0, 0), (0, 0, 0), obj_pos,
            childFrameOrientation=orientation, physicsClientId=client)
        pb.changeConstraint(hold_constraint, maxForce=CONSTRAINT_FORCE, physicsClientId=client)

    by_name = {}
    for j in range(pb.getNumJoints(hand, physicsClientId=client)):
        info = pb.getJointInfo(hand, j, physicsClientId=client)
        by_name[info[1].decode()] = j
    joints = [by_name[f"finger{i + 1}_joint{k + 1}"]
              for i, n_seg in enumerate(design.segments) for k in range(n_seg)]
    targets = list(design.joint_velocities(grasp_type))
    pb.setJointMotorControlArray(hand, joints, pb.VELOCITY_CONTROL, targetVelocities=targets,
                                 forces=[design.max_effort] * len(joints), physicsClientId=client)
    tips = frozenset(by_name[f"finger{i + 1}_tip_joint"] for i in range(design.n_fingers))
    start_pos, start_orn = pb.getBasePositionAndOrientation(obj, physicsClientId=client)
    return Scene(
        hand=hand, obj=obj, joints=joints, targets=targets, tips=tips,
        hand_constraint=hand_constraint, hold_constraint=hold_constraint,
        hand_position=hand_pos, start_position=np.asarray(start_pos),
        start_euler=np.asarray(pb.getEulerFromQuaternion(start_orn)),
        object_radius=float(np.linalg.norm(half) + np.linalg.norm(centre_offset)),
        object_max_inertia=max(inertia),
        hand_reach=PALM_RADIUS + PALM_THICKNESS + _finger_reach(design),
    )
