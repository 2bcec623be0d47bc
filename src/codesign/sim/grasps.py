"""The three grasp types as task classes, after dm_control's suite: each owns its world.

A grasp task places the hand and the object (``place``, ``mount``), says what its
transfer phase does (``transfer``: the pinch hand lifts, the lateral plate is released,
the power grasp settles), checks the vicinity I_v (``in_vicinity``, supplementary
"Detailed Reward Function") and holds its calibration constants as fields: object scale,
mass and friction, the hand's start gap, and (pinch) the lift. The rewards the grasp
types share live in :mod:`codesign.sim.rewards`.

Poses (world z up, gravity -9.81 m/s^2; ``gap`` = palm face to the object's near
side along the palm normal, ``nominal_gap + design.hand_height``, at least
``MIN_GAP`` so that nothing starts in contact):

* power: palm up at ``HAND_HEIGHT``, fixed; the object is dropped from ``gap``
  onto the palm centre (it starts in the hand); no ground.
* pinch: palm down above an object resting on the ground (z = 0); the palm is
  raised further when needed so that the straight fingers clear the ground.
  The hand hangs from a stiff fixed constraint on its base link frame (the palm
  face, where it was placed) that lifts it during transfer.
* lateral: palm facing +x at ``HAND_HEIGHT``, fixed; a thin plate stands in
  front of it, its thin axis along y (so fingers mounted near 90 and 270 deg
  squeeze its faces), held in place until the transfer phase releases it.

Tasks are frozen dataclasses: ``dataclasses.replace(PINCH, object_scale=1.5)`` is
another world for one grasp type (``Task.retuned`` applies it to a task). ``WORLDS`` holds
the calibrated worlds by name: ``v3`` (the default; the power object starts held within
the hand) and ``v2``, the easier world of the first tables (docs/world.md).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import pybullet as pb
from scipy.spatial.transform import Rotation

from codesign.design import Design
from codesign.sim.bodies import Scene
from codesign.sim.protocol import Protocol
from codesign.sim.rewards import orientation_change

HAND_HEIGHT = 10.0  # m, palm height for power and lateral (no ground below)
MIN_GAP = 0.05  # m, smallest initial palm-to-object gap
CONSTRAINT_FORCE = 1e7  # N, the pinch hand's mounting and the lateral plate's holding constraint

Drive = Callable[[int], None]  # called before step k of a phase (k from 0)
Vec = Sequence[float]


def finger_reach(design: Design) -> float:
    """Length of the longest straight finger, tip included (m)."""
    return max(sum(ls) + r for ls, r in zip(design.segment_lengths, design.tip_radii, strict=True))


def _base_frame_in_inertial(client: int, body: int) -> tuple[float, float, float]:
    """Position (m) of a body's base link frame in its base inertial frame.

    PyBullet's constraint frames are relative to the inertial frame (the centre of
    mass); pivoting there would let the palm, whose centre of mass lies half its
    thickness behind its face, drop by that much onto the pivot.
    """
    info = pb.getDynamicsInfo(body, -1, physicsClientId=client)
    position, _ = pb.invertTransform(info[3], info[4])
    return tuple(position)


@dataclass(frozen=True)
class GraspTask:
    """One grasp type: placement, transfer, vicinity check and calibration constants.

    Attributes:
        object_scale: largest extent of the object (m), its ``globalScaling``.
        nominal_gap: palm-to-object gap (m) before ``design.hand_height`` is added.
        object_mass: object mass (kg).
        object_friction: object lateral friction (the pinch ground's too).
        object_spinning_friction: object spinning friction.
    """

    name: ClassVar[str]
    palm_orientation: ClassVar[tuple[float, float, float, float]]
    """Quaternion (x, y, z, w) turning the palm normal (+z) to the task's direction."""
    fixed_hand: ClassVar[bool] = True
    plates: ClassVar[bool] = False
    """Whether the task grasps thin plates (from a user's folder: only its thin objects)
    rather than solids (from a folder: every object)."""
    uses_orientation: ClassVar[bool] = False
    """Whether ``in_vicinity`` reads the object's orientation (else it gets the start's)."""
    vicinity_floor: ClassVar[float]
    """The lowest height change (m) from the start that is still in the vicinity."""

    object_scale: float
    nominal_gap: float
    object_mass: float
    object_friction: float
    object_spinning_friction: float

    def __post_init__(self) -> None:
        for field, value in (("object_scale", self.object_scale),
                             ("object_mass", self.object_mass)):
            if not value > 0:
                raise ValueError(f"{self.name}.{field} must be > 0, got {value}")
        for field, value in (("object_friction", self.object_friction),
                             ("object_spinning_friction", self.object_spinning_friction)):
            if not value >= 0:
                raise ValueError(f"{self.name}.{field} must be >= 0, got {value}")

    def gap(self, hand_height: float) -> float:
        """The start gap (m) from the palm face to the object's near side for a hand of
        ``hand_height``: ``nominal_gap + hand_height``, at least ``MIN_GAP``."""
        return max(MIN_GAP, self.nominal_gap + hand_height)

    def orient(self, client: int, obj: int) -> tuple[float, float, float, float]:
        """Turn the freshly loaded object as the task wants it; return its orientation."""
        return (0.0, 0.0, 0.0, 1.0)

    def place(self, client: int, design: Design, half: np.ndarray,
              gap: float) -> tuple[np.ndarray, np.ndarray]:
        """(hand base position, object AABB centre), m, shape (3,) each; ``half`` is the
        object's AABB half extents. May add fixed bodies (the pinch ground)."""
        raise NotImplementedError

    def mount(self, client: int, hand: int, obj: int, hand_position: np.ndarray,
              obj_position: np.ndarray, orientation: Vec) -> int | None:
        """Add the task's constraint (its id), or None."""
        return None

    def transfer(self, client: int, scene: Scene, protocol: Protocol) -> Drive | None:
        """Start the transfer phase; return what it does before each step, or None when
        nothing is scheduled (the phase may then end once everything rests)."""
        return None

    def in_vicinity(self, start: Vec, position: Vec, start_euler: Vec, euler: Vec) -> bool:
        """I_v: the object is near where it started (plain floats: runs every step)."""
        raise NotImplementedError


@dataclass(frozen=True)
class PowerGrasp(GraspTask):
    """Palm up, fixed; the object is dropped into the hand and must stay near its start."""

    name: ClassVar[str] = "power"
    palm_orientation: ClassVar[tuple[float, float, float, float]] = (0.0, 0.0, 0.0, 1.0)
    vicinity_floor: ClassVar[float] = -1.0
    max_xy: ClassVar[float] = 3.0  # m
    max_dz: ClassVar[float] = 1.0  # m

    # calibration constants (docs/world.md)
    object_scale: float = 2.5
    nominal_gap: float = 0.95
    object_mass: float = 0.3
    object_friction: float = 0.25
    object_spinning_friction: float = 0.1

    def place(self, client: int, design: Design, half: np.ndarray,
              gap: float) -> tuple[np.ndarray, np.ndarray]:
        hand_pos = np.array([0.0, 0.0, HAND_HEIGHT])
        return hand_pos, hand_pos + [0.0, 0.0, gap + half[2]]

    def in_vicinity(self, start: Vec, position: Vec, start_euler: Vec, euler: Vec) -> bool:
        xy = math.hypot(position[0] - start[0], position[1] - start[1])
        return xy <= self.max_xy and abs(position[2] - start[2]) <= self.max_dz


@dataclass(frozen=True)
class PinchGrasp(GraspTask):
    """Palm down over an object on the ground; the hand rises and must lift it.

    Attributes:
        lift_height: how far the hand rises during the transfer phase (m).
    """

    name: ClassVar[str] = "pinch"
    palm_orientation: ClassVar[tuple[float, float, float, float]] = tuple(
        Rotation.from_euler("x", np.pi).as_quat())
    fixed_hand: ClassVar[bool] = False
    vicinity_floor: ClassVar[float] = 0.05
    max_xy: ClassVar[float] = 2.0  # m
    min_lift: ClassVar[float] = 0.05  # m

    # calibration constants (docs/world.md)
    object_scale: float = 3.2
    nominal_gap: float = 0.9
    object_mass: float = 1.0
    object_friction: float = 3.0
    object_spinning_friction: float = 0.1
    lift_height: float = 1.0

    def __post_init__(self) -> None:
        super().__post_init__()
        if not self.lift_height >= 0:
            raise ValueError(f"pinch.lift_height must be >= 0 m, got {self.lift_height}")

    def place(self, client: int, design: Design, half: np.ndarray,
              gap: float) -> tuple[np.ndarray, np.ndarray]:
        plane = pb.createCollisionShape(pb.GEOM_PLANE, physicsClientId=client)
        ground = pb.createMultiBody(0, plane, physicsClientId=client)
        pb.changeDynamics(ground, -1, lateralFriction=self.object_friction,
                          physicsClientId=client)
        obj_centre = np.array([0.0, 0.0, half[2] + 1e-3])
        palm_z = max(obj_centre[2] + half[2] + gap, finger_reach(design) + MIN_GAP)
        return np.array([0.0, 0.0, palm_z]), obj_centre

    def mount(self, client: int, hand: int, obj: int, hand_position: np.ndarray,
              obj_position: np.ndarray, orientation: Vec) -> int | None:
        mount = pb.createConstraint(
            hand, -1, -1, -1, pb.JOINT_FIXED, (0, 0, 0), _base_frame_in_inertial(client, hand),
            hand_position, childFrameOrientation=self.palm_orientation, physicsClientId=client)
        pb.changeConstraint(mount, maxForce=CONSTRAINT_FORCE, physicsClientId=client)
        return mount

    def transfer(self, client: int, scene: Scene, protocol: Protocol) -> Drive | None:
        rise = self.lift_height / max(protocol.transfer_steps, 1)
        mount, start = scene.constraint, scene.hand_position

        def lift(k: int) -> None:
            pivot = start + [0.0, 0.0, rise * (k + 1)]
            pb.changeConstraint(mount, jointChildPivot=pivot.tolist(),
                                maxForce=CONSTRAINT_FORCE, physicsClientId=client)

        return lift

    def in_vicinity(self, start: Vec, position: Vec, start_euler: Vec, euler: Vec) -> bool:
        xy = math.hypot(position[0] - start[0], position[1] - start[1])
        return xy <= self.max_xy and position[2] - start[2] >= self.min_lift


class HeldUntilTransfer:
    """A grasp task whose object is held where it starts by a stiff fixed constraint while
    the hand closes, and released when the transfer phase begins (nothing is scheduled
    after that)."""

    def mount(self, client: int, hand: int, obj: int, hand_position: np.ndarray,
              obj_position: np.ndarray, orientation: Vec) -> int | None:
        hold = pb.createConstraint(obj, -1, -1, -1, pb.JOINT_FIXED, (0, 0, 0), (0, 0, 0),
                                   obj_position, childFrameOrientation=orientation,
                                   physicsClientId=client)
        pb.changeConstraint(hold, maxForce=CONSTRAINT_FORCE, physicsClientId=client)
        return hold

    def transfer(self, client: int, scene: Scene, protocol: Protocol) -> Drive | None:
        if scene.constraint is not None:
            pb.removeConstraint(scene.constraint, physicsClientId=client)
            scene.constraint = None
        return None


@dataclass(frozen=True)
class LateralGrasp(HeldUntilTransfer, GraspTask):
    """Palm facing +x, fixed; a plate held upright in front of it is released."""

    name: ClassVar[str] = "lateral"
    palm_orientation: ClassVar[tuple[float, float, float, float]] = tuple(
        Rotation.from_euler("y", np.pi / 2).as_quat())
    plates: ClassVar[bool] = True
    uses_orientation: ClassVar[bool] = True
    vicinity_floor: ClassVar[float] = -0.3
    max_xy: ClassVar[float] = 3.0  # m
    max_dz: ClassVar[float] = 0.3  # m
    max_turn: ClassVar[float] = 2.5  # rad, d_orn

    # calibration constants (docs/world.md)
    object_scale: float = 3.0
    nominal_gap: float = 1.0
    object_mass: float = 1.0
    object_friction: float = 0.35
    object_spinning_friction: float = 0.1

    def orient(self, client: int, obj: int) -> tuple[float, float, float, float]:
        """Thinnest axis along y, longest along x."""
        lo, hi = pb.getAABB(obj, -1, physicsClientId=client)
        thin, middle, longest = np.argsort(np.subtract(hi, lo))
        matrix = np.zeros((3, 3))
        matrix[0, longest] = 1.0
        matrix[1, thin] = 1.0
        matrix[2, middle] = 1.0
        if np.linalg.det(matrix) < 0:
            matrix[2, middle] = -1.0
        orientation = tuple(Rotation.from_matrix(matrix).as_quat())
        pb.resetBasePositionAndOrientation(obj, (0, 0, 0), orientation, physicsClientId=client)
        return orientation

    def place(self, client: int, design: Design, half: np.ndarray,
              gap: float) -> tuple[np.ndarray, np.ndarray]:
        obj_centre = np.array([0.0, 0.0, HAND_HEIGHT])
        return obj_centre - [half[0] + gap, 0.0, 0.0], obj_centre

    def in_vicinity(self, start: Vec, position: Vec, start_euler: Vec, euler: Vec) -> bool:
        xy = math.hypot(position[0] - start[0], position[1] - start[1])
        return (xy <= self.max_xy and abs(position[2] - start[2]) <= self.max_dz
                and orientation_change(start_euler, euler) < self.max_turn)


@dataclass(frozen=True)
class InHandPowerGrasp(HeldUntilTransfer, PowerGrasp):
    """Palm up, fixed; the object starts within the hand, ``nominal_gap`` above the palm
    whatever the hand height, held there while the hand closes; the transfer phase
    releases it, and it must stay near where it started (an object that falls onto the
    palm from more than ``max_dz`` has left the vicinity)."""

    def gap(self, hand_height: float) -> float:
        return max(MIN_GAP, self.nominal_gap)


POWER, PINCH, LATERAL = PowerGrasp(), PinchGrasp(), LateralGrasp()
"""World v2's grasp tasks (the class defaults)."""
WORLDS: dict[str, dict[str, GraspTask]] = {
    "v3": {"power": InHandPowerGrasp(nominal_gap=1.8),
           "pinch": PinchGrasp(object_friction=1.0),
           "lateral": LateralGrasp(object_friction=0.2)},
    "v2": {g.name: g for g in (POWER, PINCH, LATERAL)},
}
"""The calibrated worlds by name, each its grasp tasks by grasp type (docs/world.md)."""
DEFAULT_WORLD = "v3"
"""The world a run, a task set and ``get_grasp`` take unless told another."""
LEGACY_WORLD = "v2"
"""The world of a run whose configuration names none (made before worlds had names)."""
GRASPS: dict[str, GraspTask] = WORLDS[DEFAULT_WORLD]
"""The default world's grasp tasks, by grasp type, in ``GRASP_TYPES`` order."""


def get_grasp(name: str, world: str = DEFAULT_WORLD) -> GraspTask:
    """The calibrated task of a grasp type (``power``, ``pinch`` or ``lateral``) in a world
    (a name of ``WORLDS``)."""
    if world not in WORLDS:
        raise ValueError(f"unknown world {world!r}; allowed: {', '.join(WORLDS)}")
    if name not in WORLDS[world]:
        raise ValueError(f"unknown grasp type {name!r}; allowed: {list(WORLDS[world])}")
    return WORLDS[world][name]
