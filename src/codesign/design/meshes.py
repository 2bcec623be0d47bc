"""Fabrication meshes of a hand: one watertight mesh per link and the assembled hand.

The hand is meshed straight (every joint at 0), in the URDF's palm frame (z along the
palm normal, the palm's top face at z = 0), every coordinate the hand's metres times
``scale``. A link's own mesh lies in its own frame (a segment's joint at the origin, a
tip's centre at the origin), as the URDF places its geometry; the assembled mesh is the
boolean union of every link in place (manifold3d), one closed solid. Cylinders have
``SECTIONS`` sides and spheres are icospheres of ``SUBDIVISIONS`` subdivisions, so a
mesh lies within 0.2% of a radius inside the true shape.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import trimesh

from codesign.design.hand import PALM_RADIUS, PALM_THICKNESS, Design, link_rgba

FORMATS = ("stl", "obj", "3mf", "glb")
SECTIONS = 64  # sides of a meshed cylinder
SUBDIVISIONS = 4  # of a meshed sphere (icosphere)


def _cylinder(radius: float, length: float, z: float) -> trimesh.Trimesh:
    """A cylinder along z from ``z`` to ``z + length`` (m), its axis through the origin."""
    mesh = trimesh.creation.cylinder(radius=radius, height=length, sections=SECTIONS)
    mesh.apply_translation((0.0, 0.0, z + length / 2))
    return mesh


def link_meshes(design: Design) -> dict[str, tuple[trimesh.Trimesh, np.ndarray]]:
    """Each link's mesh in its own frame (m) and the 4x4 pose of that frame in the palm
    frame with the hand straight, by link name (URDF order)."""
    out = {"palm": (_cylinder(PALM_RADIUS, PALM_THICKNESS, -PALM_THICKNESS), np.eye(4))}
    for i, angle in enumerate(design.mount_angles):
        finger, a = f"finger{i + 1}", math.radians(angle)
        pose = trimesh.transformations.rotation_matrix(a, (0.0, 0.0, 1.0))
        pose[:2, 3] = PALM_RADIUS * math.cos(a), PALM_RADIUS * math.sin(a)
        for k, (length, radius) in enumerate(
                zip(design.segment_lengths[i], design.segment_radii[i], strict=True), start=1):
            out[f"{finger}_seg{k}"] = (_cylinder(radius, length, 0.0), pose.copy())
            pose[2, 3] += length
        sphere = trimesh.creation.icosphere(subdivisions=SUBDIVISIONS, radius=design.tip_radii[i])
        out[f"{finger}_tip"] = (sphere, pose.copy())
    return out


def _coloured(mesh: trimesh.Trimesh, rgba: tuple[float, ...]) -> trimesh.Trimesh:
    mesh.visual.face_colors = np.round(np.array(rgba) * 255).astype(np.uint8)
    return mesh


def assembled(design: Design, scale: float = 1.0) -> trimesh.Trimesh:
    """The straight hand as one watertight mesh, coordinates in m times ``scale``."""
    parts = [mesh.copy().apply_transform(pose) for mesh, pose in link_meshes(design).values()]
    hand = trimesh.boolean.union(parts, engine="manifold")
    return _coloured(hand.apply_scale(scale), link_rgba("palm"))


def export_meshes(design: Design, path: Path, kind: str, scale: float = 1.0) -> list[Path]:
    """Write the assembled hand to ``path`` and each link's mesh to ``<stem>_links/<link>.<kind>``
    beside it, in format ``kind`` (``FORMATS``); the files written.

    Raises:
        ValueError: a format not in ``FORMATS`` or a scale that is not a positive number.
    """
    if kind not in FORMATS:
        raise ValueError(f"mesh format {kind!r}; use one of {', '.join(FORMATS)}")
    if not (math.isfinite(scale) and scale > 0):
        raise ValueError(f"scale must be a positive number, got {scale:g}")
    links = path.with_name(f"{path.stem}_links")
    links.mkdir(parents=True, exist_ok=True)
    written = [path]
    assembled(design, scale).export(path, file_type=kind)
    for name, (mesh, _) in link_meshes(design).items():
        target = links / f"{name}.{kind}"
        _coloured(mesh.apply_scale(scale), link_rgba(name)).export(target, file_type=kind)
        written.append(target)
    return written
