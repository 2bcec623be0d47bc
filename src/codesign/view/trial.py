"""One filmed trial that also records the 3-D view: the frames and the held picture of
``codesign.sim.film_grasp`` and, from the same simulation, every part's pose per frame."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from codesign.design import Design
from codesign.sim import GraspFilm, Protocol, Simulator, Task, TrialRecord
from codesign.sim.bodies import Scene
from codesign.sim.render import HEIGHT, PICTURE_SIZE, WIDTH, grasp_view
from codesign.view.capture import Part, Recorder, Track, hand_parts

EVERY = 40  # simulation steps between frames, as film_grasp's


@dataclass(frozen=True)
class ViewTrial:
    """A trial as the view shows it.

    Attributes:
        task: the task's name (``power/box_02``).
        grasp_type: power, pinch or lateral.
        record: the trial's outcome.
        object: the object's display mesh.
        track: poses per frame of the hand's links (URDF order) then the object.
        frame_seconds: simulated seconds between two frames.
    """

    task: str
    grasp_type: str
    record: TrialRecord
    object: Part
    track: Track
    frame_seconds: float


def film_and_track(design: Design, task: Task, protocol: Protocol, seed: int = 0,
                   every: int = EVERY, pictures: bool = True) -> tuple[GraspFilm, ViewTrial]:
    """One trial of ``design`` on ``task``: its film (as ``film_grasp`` makes it; no
    pictures, empty, without ``pictures``) and its view, from one simulation."""
    recorder = Recorder([p.name for p in hand_parts(design)])
    frames: list[np.ndarray] = []
    held: list[np.ndarray] = []

    def observe(client: int, scene: Scene) -> None:
        if pictures:
            frames.append(grasp_view(client, scene, (WIDTH, HEIGHT)))
        recorder(client, scene)

    def picture(client: int, scene: Scene) -> None:
        if pictures:
            held.append(grasp_view(client, scene, PICTURE_SIZE))
        recorder.held(client, scene)

    with Simulator() as sim:
        record = sim.run(design, task, protocol, seed, observe, every, visual=True,
                         on_held=picture)
    assert recorder.object is not None  # the observer runs before the first step
    view = ViewTrial(task.name, task.grasp_type, record, recorder.object, recorder.track,
                     every * protocol.time_step)
    return GraspFilm(frames, held[0] if held else None), view
