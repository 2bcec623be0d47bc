"""Building one grasp scene: the object and the hand, placed as the task's grasp type says.

The grasp type's task (:mod:`codesign.sim.grasps`) owns the poses, the constraint and
the object's calibrated scale, mass and friction; this module does what every grasp
type shares: reset the world, load the object and the hand, start the motors.
"""

from __future__ import annotations

import contextlib
import hashlib
import tempfile
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pybullet as pb

from codesign.design import PALM_RADIUS, PALM_THICKNESS, Design
from codesign.sim.bodies import Scene
from codesign.sim.grasps import finger_reach
from codesign.sim.protocol import Protocol
from codesign.sim.tasksets import Task

SELF_COLLISION_FLAGS = pb.URDF_USE_SELF_COLLISION | pb.URDF_USE_SELF_COLLISION_EXCLUDE_PARENT


@contextlib.contextmanager
def hand_file(urdf: str) -> Iterator[str]:
    """A hand's URDF as a file that exists only inside the ``with`` block.

    The file is named by its content (a cache that keys on names never serves another
    hand) in a private temporary folder, removed on leaving the block.
    """
    with tempfile.TemporaryDirectory(prefix="codesign-hand-") as folder:
        path = Path(folder) / f"{hashlib.sha1(urdf.encode()).hexdigest()[:16]}.urdf"
        path.write_text(urdf)
        yield str(path)


def load_hand(client: int, design: Design, position: np.ndarray | tuple[float, ...] = (0, 0, 0),
              orientation: tuple[float, ...] = (0.0, 0.0, 0.0, 1.0), fixed: bool = True) -> int:
    """Load the design's hand (self-collision on, parents excluded); its body id."""
    with hand_file(design.to_urdf()) as path:
        return pb.loadURDF(path, position, orientation, useFixedBase=fixed,
                           flags=SELF_COLLISION_FLAGS, physicsClientId=client)


def build_scene(client: int, design: Design, task: Task, protocol: Protocol,
                visual: bool = False) -> Scene:
    """Reset the world of ``client`` and set up one trial of ``design`` on ``task``.

    ``visual`` loads the object's display mesh (for pictures) instead of its
    collision parts (faster to load, same physics).
    """
    grasp = task.grasp
    pb.resetSimulation(physicsClientId=client)
    pb.setGravity(0, 0, -9.81, physicsClientId=client)
    pb.setPhysicsEngineParameter(fixedTimeStep=protocol.time_step,
                                 numSolverIterations=protocol.solver_iterations,
                                 physicsClientId=client)
    scale = grasp.object_scale
    obj = pb.loadURDF(task.urdf_path if visual else task.sim_urdf_path, globalScaling=scale,
                      physicsClientId=client)
    inertia = [i * grasp.object_mass * scale**2 for i in task.inertia]
    pb.changeDynamics(obj, -1, mass=grasp.object_mass, localInertiaDiagonal=inertia,
                      lateralFriction=grasp.object_friction,
                      spinningFriction=grasp.object_spinning_friction, physicsClientId=client)

    orientation = grasp.orient(client, obj)
    lo, hi = (np.asarray(v) for v in pb.getAABB(obj, -1, physicsClientId=client))
    centre_offset = (lo + hi) / 2  # AABB centre relative to the base (CoM) position
    half = (hi - lo) / 2
    gap = grasp.gap(design.hand_height)
    hand_pos, obj_centre = grasp.place(client, design, half, gap)
    obj_pos = obj_centre - centre_offset
    pb.resetBasePositionAndOrientation(obj, obj_pos, orientation, physicsClientId=client)
    hand = load_hand(client, design, hand_pos, grasp.palm_orientation, grasp.fixed_hand)
    constraint = grasp.mount(client, hand, obj, hand_pos, obj_pos, orientation)

    by_name = {}
    for j in range(pb.getNumJoints(hand, physicsClientId=client)):
        info = pb.getJointInfo(hand, j, physicsClientId=client)
        by_name[info[1].decode()] = j
    joints = [by_name[f"finger{i + 1}_joint{k + 1}"]
              for i, n_seg in enumerate(design.segments) for k in range(n_seg)]
    targets = list(design.joint_velocities(grasp.name))
    pb.setJointMotorControlArray(hand, joints, pb.VELOCITY_CONTROL, targetVelocities=targets,
                                 forces=[design.max_effort] * len(joints), physicsClientId=client)
    tips = frozenset(by_name[f"finger{i + 1}_tip_joint"] for i in range(design.n_fingers))
    start_pos, start_orn = pb.getBasePositionAndOrientation(obj, physicsClientId=client)
    return Scene(
        hand=hand, obj=obj, joints=joints, targets=targets, tips=tips, constraint=constraint,
        hand_position=hand_pos, start_position=np.asarray(start_pos),
        start_euler=np.asarray(pb.getEulerFromQuaternion(start_orn)),
        object_radius=float(np.linalg.norm(half) + np.linalg.norm(centre_offset)),
        object_max_inertia=max(inertia),
        hand_reach=PALM_RADIUS + PALM_THICKNESS + finger_reach(design),
    )
