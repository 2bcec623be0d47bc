"""What the 3-D view shows, read from a design and from a running trial.

A *part* is one rigid mesh: a hand link or the object. Hand links are coarse display
meshes of the shapes ``codesign.design.meshes`` makes (the same cylinders and spheres in
the same link frames, with fewer sides, long faces split); the object is the display
mesh the simulator loaded, thinned by vertex clustering to at most ``MAX_OBJECT_FACES``
faces. A *track* holds a part's pose per frame; every length is the hand's metres.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pybullet as pb
import trimesh

from codesign.design import PALM_RADIUS, PALM_THICKNESS, Design
from codesign.design.hand import link_rgba
from codesign.design.meshes import link_meshes
from codesign.sim.bodies import Scene

SECTIONS = 16  # sides of a displayed cylinder
SUBDIVISIONS = 2  # of a displayed sphere (an icosphere of 320 faces)
MAX_EDGE = 0.5  # m: longer edges of a displayed link are split (painted in depth order,
# small triangles hide each other right where links and objects touch)
MAX_OBJECT_FACES = 3000  # a displayed object has at most this many faces


@dataclass(frozen=True)
class Part:
    """One rigid mesh of the view.

    Attributes:
        name: the URDF link name (``palm``, ``finger1_seg2``, ``finger1_tip``) or ``object``.
        vertices: (n, 3) float, m, in the part's own frame.
        faces: (k, 3) int, counter-clockwise seen from outside.
        rgba: its colour, 4 numbers in [0, 1].
    """

    name: str
    vertices: np.ndarray
    faces: np.ndarray
    rgba: tuple[float, ...]


@dataclass
class Track:
    """Poses of parts along one trial.

    Attributes:
        poses: per frame, (n_parts, 7): position (m) and quaternion (x, y, z, w) of each
            part's frame in the world, in the order of the parts.
        held: the frame at which the grasp schedule ended (None: it never did).
    """

    poses: list[np.ndarray] = field(default_factory=list)
    held: int | None = None


def _cylinder(radius: float, length: float, z: float) -> trimesh.Trimesh:
    """A cylinder along z from ``z`` to ``z + length`` (m), as ``design.meshes`` places it."""
    mesh = trimesh.creation.cylinder(radius=radius, height=length, sections=SECTIONS)
    return mesh.apply_translation((0.0, 0.0, z + length / 2))


def hand_parts(design: Design) -> list[Part]:
    """The hand's links as display meshes in their own frames, in URDF order."""
    parts = [("palm", _cylinder(PALM_RADIUS, PALM_THICKNESS, -PALM_THICKNESS))]
    for i in range(design.n_fingers):
        for k, (length, radius) in enumerate(
                zip(design.segment_lengths[i], design.segment_radii[i], strict=True), start=1):
            parts.append((f"finger{i + 1}_seg{k}", _cylinder(radius, length, 0.0)))
        sphere = trimesh.creation.icosphere(subdivisions=SUBDIVISIONS, radius=design.tip_radii[i])
        parts.append((f"finger{i + 1}_tip", sphere))
    split = [trimesh.remesh.subdivide_to_size(m.vertices, m.faces, MAX_EDGE) for _, m in parts]
    return [Part(name, np.asarray(v), np.asarray(f), link_rgba(name))
            for (name, _), (v, f) in zip(parts, split, strict=True)]


def straight_poses(design: Design) -> np.ndarray:
    """(n_links, 7): each link's pose with the hand straight, palm at the origin (URDF order)."""
    rows = []
    for _, pose in link_meshes(design).values():
        quat = trimesh.transformations.quaternion_from_matrix(pose)  # w, x, y, z
        rows.append([*pose[:3, 3], *quat[1:], quat[0]])
    return np.array(rows)


def thinned(mesh: trimesh.Trimesh, max_faces: int = MAX_OBJECT_FACES) -> trimesh.Trimesh:
    """``mesh`` with at most ``max_faces`` faces: the vertices in each cell of a grid merged
    into their mean, the cell growing until few enough faces remain (vertex clustering;
    faces that collapse are dropped)."""
    if len(mesh.faces) <= max_faces:
        return mesh
    vertices = np.asarray(mesh.vertices)
    cell = float(np.max(mesh.extents)) / 128
    while True:
        keys = np.floor(vertices / cell).astype(np.int64)
        _, inverse = np.unique(keys, axis=0, return_inverse=True)
        inverse = inverse.reshape(-1)
        faces = inverse[np.asarray(mesh.faces)]
        keep = (faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) \
            & (faces[:, 0] != faces[:, 2])
        faces = np.unique(faces[keep], axis=0)
        if len(faces) <= max_faces:
            counts = np.bincount(inverse)[:, None]
            means = np.stack([np.bincount(inverse, vertices[:, k]) for k in range(3)], axis=1)
            return trimesh.Trimesh(means / counts, faces, process=False)
        cell *= 1.1


def object_part(client: int, body: int) -> Part:
    """The display mesh PyBullet loaded for ``body`` (its first visual shape), scaled as
    loaded and placed in the frame ``getBasePositionAndOrientation`` reports."""
    shape = pb.getVisualShapeData(body, physicsClientId=client)[0]
    scale, filename, local_pos, local_orn, rgba = shape[3], shape[4], shape[5], shape[6], shape[7]
    mesh = trimesh.load(filename.decode(), force="mesh", process=False)
    mesh.apply_scale(scale)
    matrix = np.eye(4)
    matrix[:3, :3] = np.array(pb.getMatrixFromQuaternion(local_orn)).reshape(3, 3)
    matrix[:3, 3] = local_pos
    mesh.apply_transform(matrix)
    mesh = thinned(mesh)
    return Part("object", np.asarray(mesh.vertices), np.asarray(mesh.faces), tuple(rgba))


def link_frames(client: int, hand: int, names: list[str]) -> list[int]:
    """PyBullet's link index of each link in ``names`` (-1: the base, ``palm``)."""
    by_name = {"palm": -1}
    for j in range(pb.getNumJoints(hand, physicsClientId=client)):
        by_name[pb.getJointInfo(hand, j, physicsClientId=client)[12].decode()] = j
    return [by_name[name] for name in names]


def hand_poses(client: int, hand: int, links: list[int]) -> np.ndarray:
    """(len(links), 7): the world pose of each link's URDF frame (not its centre of mass)."""
    rows = []
    for j in links:
        if j == -1:
            pos, orn = pb.getBasePositionAndOrientation(hand, physicsClientId=client)
            local = pb.getDynamicsInfo(hand, -1, physicsClientId=client)[3:5]
            pos, orn = pb.multiplyTransforms(pos, orn, *pb.invertTransform(*local),
                                             physicsClientId=client)
        else:
            state = pb.getLinkState(hand, j, computeForwardKinematics=True,
                                    physicsClientId=client)
            pos, orn = state[4], state[5]
        rows.append([*pos, *orn])
    return np.array(rows)


class Recorder:
    """An observer of a trial (``Simulator.run``'s ``observer`` and ``on_held``) that
    keeps the object's mesh and every part's pose, hand links in ``names`` order first."""

    def __init__(self, names: list[str]) -> None:
        self.names = names
        self.track = Track()
        self.object: Part | None = None
        self._links: list[int] = []

    def __call__(self, client: int, scene: Scene) -> None:
        if self.object is None:
            self.object = object_part(client, scene.obj)
            self._links = link_frames(client, scene.hand, self.names)
        pos, orn = pb.getBasePositionAndOrientation(scene.obj, physicsClientId=client)
        self.track.poses.append(np.vstack([hand_poses(client, scene.hand, self._links),
                                           [*pos, *orn]]))

    def held(self, client: int, scene: Scene) -> None:
        """Mark the frame at which the grasp schedule ended."""
        self.track.held = max(len(self.track.poses) - 1, 0)
