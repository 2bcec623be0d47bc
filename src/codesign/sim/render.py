"""Pictures of hands: a still of a design, and frames of it performing a grasp.

Both use PyBullet's CPU renderer (``ER_TINY_RENDERER``) in a DIRECT client, so
they work headless. Images are uint8 arrays of shape (height, width, 3).
"""

from __future__ import annotations

import numpy as np
import pybullet as pb

from codesign.design import decode
from codesign.sim.protocol import Protocol, get_protocol
from codesign.sim.scene import Scene, load_hand
from codesign.sim.tasksets import Task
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


def record_grasp(theta: np.ndarray, task: Task, protocol: Protocol | str = "fast",
                 fingers: int | None = None, seed: int = 0, every: int = 40) -> list[np.ndarray]:
    """Frames of one trial of the design on ``task``: the start, then one every ``every`` steps."""
    design = decode(theta, fingers=fingers)
    proto = get_protocol(protocol) if isinstance(protocol, str) else protocol
    frames: list[np.ndarray] = []

    def observe(client: int, scene: Scene) -> None:
        middle = (scene.start_position + scene.hand_position) / 2  # hand and object in view
        frames.append(_snapshot(client, tuple(middle), GRASP_VIEW_DISTANCE))

    with Simulator() as sim:
        sim.run(design, task, proto, seed, observe, every, visual=True)
    return frames
