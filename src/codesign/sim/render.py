"""Pictures of hands: a still of a design, frames of it performing a grasp, and a
picture of it holding the object once the grasp schedule is over.

Both use PyBullet's CPU renderer (``ER_TINY_RENDERER``) in a DIRECT client, so
they work headless. Images are uint8 arrays of shape (height, width, 3).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pybullet as pb

from codesign.design import GRASP_TYPES, decode
from codesign.sim.bodies import Scene
from codesign.sim.protocol import Protocol, get_protocol
from codesign.sim.rollout import Blowup, Rollout
from codesign.sim.scene import build_scene, load_hand
from codesign.sim.tasksets import Task, TaskSet
from codesign.sim.trial import Simulator

WIDTH, HEIGHT = 320, 240
PICTURE_SIZE = (640, 480)  # width, height of the stills meant to be read (MLflow, gallery)
GRASP_VIEW_DISTANCE = 9.0  # m, camera distance for grasp clips


def _snapshot(client: int, target: tuple[float, float, float], distance: float,
              yaw: float = 45.0, pitch: float = -30.0,
              size: tuple[int, int] = (WIDTH, HEIGHT)) -> np.ndarray:
    width, height = size
    view = pb.computeViewMatrixFromYawPitchRoll(target, distance, yaw, pitch, 0, 2,
                                                physicsClientId=client)
    proj = pb.computeProjectionMatrixFOV(50, width / height, 0.1, 100, physicsClientId=client)
    _, _, rgba, _, _ = pb.getCameraImage(width, height, view, proj, renderer=pb.ER_TINY_RENDERER,
                                         flags=pb.ER_NO_SEGMENTATION_MASK, shadow=0,
                                         physicsClientId=client)
    return np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[:, :, :3].copy()


def render_hand(theta: np.ndarray, fingers: int | None = None,
                size: tuple[int, int] = (WIDTH, HEIGHT)) -> np.ndarray:
    """A still picture of the design's hand, palm up, fingers straight; (height, width, 3)
    uint8 for ``size`` (width, height) in pixels."""
    design = decode(theta, fingers=fingers)
    with Simulator() as sim:
        load_hand(sim.client, design)
        reach = max(sum(ls) for ls in design.segment_lengths)
        return _snapshot(sim.client, (0.0, 0.0, reach / 2), 4.0 + 1.2 * reach, size=size)


@dataclass(frozen=True)
class GraspFilm:
    """Pictures of one trial.

    Attributes:
        frames: (240, 320, 3) uint8 each: the start, then one every ``every`` steps.
        held: (480, 640, 3) uint8 (``PICTURE_SIZE``): the hand and the object at the end
            of the grasp schedule (closing and transfer), before the perturbations; None
            when the simulation blew up before that.
    """

    frames: list[np.ndarray]
    held: np.ndarray | None


def grasp_view(client: int, scene: Scene, size: tuple[int, int]) -> np.ndarray:
    """The camera of the grasp clips: hand and object in view; (height, width, 3) uint8
    for ``size`` (width, height)."""
    middle = (scene.start_position + scene.hand_position) / 2  # hand and object in view
    return _snapshot(client, tuple(middle), GRASP_VIEW_DISTANCE, size=size)


def film_grasp(theta: np.ndarray, task: Task, protocol: Protocol | str = "fast",
               fingers: int | None = None, seed: int = 0, every: int = 40) -> GraspFilm:
    """One trial of the design on ``task``, filmed every ``every`` steps and pictured once
    it holds the object (or has failed to)."""
    design = decode(theta, fingers=fingers)
    proto = get_protocol(protocol) if isinstance(protocol, str) else protocol
    frames: list[np.ndarray] = []
    held: list[np.ndarray] = []

    def observe(client: int, scene: Scene) -> None:
        frames.append(grasp_view(client, scene, (WIDTH, HEIGHT)))

    def picture(client: int, scene: Scene) -> None:
        held.append(grasp_view(client, scene, PICTURE_SIZE))

    with Simulator() as sim:
        sim.run(design, task, proto, seed, observe, every, visual=True, on_held=picture)
    return GraspFilm(frames, held[0] if held else None)


def held_picture(theta: np.ndarray, task: Task, protocol: Protocol | str = "fast",
                 fingers: int | None = None) -> np.ndarray | None:
    """``GraspFilm.held`` without the frames and the perturbations: the grasp schedule
    only (it draws no random numbers); None when the simulation blew up."""
    design = decode(theta, fingers=fingers)
    proto = get_protocol(protocol) if isinstance(protocol, str) else protocol
    with Simulator() as sim:
        scene = build_scene(sim.client, design, task, proto, visual=True)
        try:
            Rollout(sim.client, scene, task.grasp, proto).grasp_schedule()
        except Blowup:
            return None
        return grasp_view(sim.client, scene, PICTURE_SIZE)


def record_grasp(theta: np.ndarray, task: Task, protocol: Protocol | str = "fast",
                 fingers: int | None = None, seed: int = 0, every: int = 40) -> list[np.ndarray]:
    """Frames of one trial of the design on ``task``: the start, then one every ``every`` steps."""
    return film_grasp(theta, task, protocol, fingers, seed, every).frames


def picture_tasks(taskset: TaskSet) -> dict[str, Task]:
    """One task per grasp type the set has, to picture a hand with: its first novel task
    of the type, else its first training task of the type."""
    found = {g: _first(taskset.test, g) or _first(taskset.train, g) for g in GRASP_TYPES}
    return {g: t for g, t in found.items() if t is not None}


def _first(tasks: Sequence[Task], grasp_type: str) -> Task | None:
    return next((t for t in tasks if t.grasp_type == grasp_type), None)
