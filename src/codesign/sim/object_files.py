"""The files of one object: display mesh, collision parts, two URDFs and ``meta.json``.

Written by both pipelines (:mod:`codesign.sim.shapes`, :mod:`codesign.sim.mesh_import`)
and read back by :func:`codesign.sim.objects.load_asset`. Byte-identical for identical
meshes on every CPU (6 decimals, no negative zero: ``fixed``), mesh filenames relative to
the URDF.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import trimesh

from codesign.cache import file_digest
from codesign.sim import _meshgen
from codesign.sim.objects import GENERATOR_VERSION, OBJECT_FILES, complexity_class

_PALETTE = (
    (0.85, 0.33, 0.24),
    (0.25, 0.55, 0.80),
    (0.40, 0.70, 0.35),
    (0.90, 0.70, 0.20),
    (0.60, 0.40, 0.75),
    (0.30, 0.70, 0.70),
)


def write_object(
    folder: Path,
    name: str,
    family: str,
    plate: bool,
    convex: bool,
    shape: _meshgen.Shape,
    source: str,
) -> None:
    """Write the mesh files, URDFs and metadata (with the files' digests) of one
    normalised object into ``folder``.

    Args:
        folder: an empty folder.
        name: object name.
        family: shape family.
        plate: whether the object is a plate.
        convex: whether the shape is convex.
        shape: normalised display mesh and collision parts.
        source: ``"generated"`` or the user's file.
    """
    mesh = shape.mesh
    write_obj(folder / "visual.obj", mesh)
    hulls = [trimesh.convex.convex_hull(p) for p in shape.parts]
    write_parts(folder / "collision.obj", hulls)
    body = mesh if mesh.is_volume else mesh.convex_hull
    inertia = np.diag(body.moment_inertia / body.volume)
    colour = _PALETTE[int(hashlib.sha256(family.encode()).hexdigest(), 16) % len(_PALETTE)]
    for urdf, visual in (("object.urdf", "visual.obj"), ("object_sim.urdf", "collision.obj")):
        (folder / urdf).write_text(_urdf(name, visual, "collision.obj", inertia, colour))
    meta = {
        "name": name,
        "family": family,
        "plate": plate,
        "convex": convex,
        "complexity": complexity_class(len(mesh.vertices)),
        "n_vertices": len(mesh.vertices),
        "extents": [round(float(x), 6) for x in mesh.extents],
        "solidity": round(solidity(mesh), 6),
        "inertia": [round(float(x), 9) for x in inertia],
        "n_collision_parts": len(hulls),
        "source": source,
        "generator_version": GENERATOR_VERSION,
        "files": {f: file_digest(folder / f) for f in OBJECT_FILES},
    }
    (folder / "meta.json").write_text(json.dumps(meta, indent=1, sort_keys=True) + "\n")


def solidity(mesh: trimesh.Trimesh) -> float:
    """Volume over convex-hull volume (1 for a mesh that does not enclose a volume)."""
    if not mesh.is_volume:
        return 1.0
    return min(1.0, float(mesh.volume) / float(mesh.convex_hull.volume))


def fixed(value: float) -> str:
    """``value`` in the files' canonical form: 6 decimals, and zero without a sign. numpy
    picks its SIMD kernels by CPU, and on some CPUs a coordinate that rounds to zero comes
    out as ``-1e-17`` where others give ``+1e-17``: both are written ``0.000000``."""
    text = f"{value:.6f}"
    return "0.000000" if text == "-0.000000" else text


def _obj_lines(mesh: trimesh.Trimesh, first: int) -> list[str]:
    lines = [f"v {fixed(x)} {fixed(y)} {fixed(z)}\n" for x, y, z in mesh.vertices.tolist()]
    return lines + [f"f {a} {b} {c}\n" for a, b, c in mesh.faces + first]


def write_obj(path: Path, mesh: trimesh.Trimesh) -> None:
    """Write a minimal Wavefront OBJ (``fixed`` coordinates), byte-identical for identical
    meshes on every CPU."""
    path.write_text("".join(_obj_lines(mesh, 1)))


def write_parts(path: Path, hulls: Sequence[trimesh.Trimesh]) -> None:
    """Write convex hulls as the ``o`` groups of one OBJ."""
    lines, first = [], 1
    for i, hull in enumerate(hulls):
        lines.append(f"o part_{i}\n")
        lines += _obj_lines(hull, first)
        first += len(hull.vertices)
    path.write_text("".join(lines))


def _urdf(
    name: str, visual: str, collision: str, inertia: np.ndarray, colour: tuple[float, ...]
) -> str:
    """One-link URDF; the inertial frame is the link frame (see :class:`ObjectAsset`)."""
    ixx, iyy, izz = (f"{float(i):.9g}" for i in inertia)
    red, green, blue = colour
    return f"""<?xml version="1.0"?>
<robot name="{name}">
  <link name="object">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1"/>
      <inertia ixx="{ixx}" ixy="0" ixz="0" iyy="{iyy}" iyz="0" izz="{izz}"/>
    </inertial>
    <visual>
      <geometry><mesh filename="{visual}"/></geometry>
      <material name="{name}_colour"><color rgba="{red} {green} {blue} 1"/></material>
    </visual>
    <collision>
      <geometry><mesh filename="{collision}"/></geometry>
    </collision>
  </link>
</robot>
"""
