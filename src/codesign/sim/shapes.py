"""EGAD-like grasp objects generated from a seed (shape generation), cached as URDFs.

The paper grasps 48 objects of the EGAD set (power and pinch grasps) and thin procedurally
made boxes (lateral grasps). EGAD cannot be downloaded here, so this module generates a
stand-in from a fixed roster of shape families (:data:`ROSTER`): 48 solids spanning the
paper's three geometric-complexity classes and 16 plates, plus :data:`NOVEL_ROSTER`'s 6
solids and 12 plates that are only ever novel test objects. The seed draws every shape's
parameters and tessellation; the roster (names, families, intended classes) is the same
for every seed.

Every object is normalised: its largest bounding-box extent is 1 (PyBullet metres) and its
centre of mass is the origin. The simulator sizes it per grasp type with
``loadURDF(..., globalScaling=s)``. Plates lie in the xy plane, thickness along z.

Files per object, in ``<cache>/v<GENERATOR_VERSION>/seed<seed>/<name>/``:

- ``visual.obj``: the display mesh; its vertex count gives the complexity class.
- ``collision.obj``: convex parts, one ``o`` group each (PyBullet makes a compound of
  their convex hulls). A convex shape has one part, the same shape rebuilt with about
  200 vertices; a concave shape is split along its construction (see
  :mod:`codesign.sim._meshgen`). A user's mesh is split by V-HACD.
- ``object.urdf``: one link; visual = display mesh, collision = ``collision.obj``, an
  inertial block for mass 1 kg (unit density scaled to mass 1) whose frame is the link
  frame, so ``getBasePositionAndOrientation`` reports the object's own pose. Its tensor
  is diagonal: PyBullet would rotate the inertial frame to diagonalise a full one (with
  ``URDF_USE_INERTIA_FROM_FILE``), and by default it recomputes the inertia from the
  collision shape anyway.
- ``object_sim.urdf``: the same body with ``collision.obj`` as its visual too. It loads
  about 20x faster (no display mesh to parse); use it when nothing is rendered.
- ``meta.json``: the :class:`ObjectAsset` fields other than the paths.

Mesh filenames in the URDFs are relative to the URDF, so a cache folder can be moved.
Each object folder is written to a temporary sibling and renamed into place, so processes
generating the same objects at once never see (or leave) a half-written one.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
import trimesh

from codesign.sim import _meshgen
from codesign.sim.object_files import write_object
from codesign.sim.objects import ObjectAsset, load_asset, rebuild, usable_entry, version_root

VERTEX_BANDS: dict[str, tuple[int, int]] = {
    "low": (400, 4500),
    "medium": (5300, 6700),
    "high": (7600, 13000),
    "plate": (300, 3000),
}
"""Ranges the display meshes' vertex targets are drawn from (log-uniformly), per band."""

ROSTER: tuple[tuple[str, str, int], ...] = (
    # low: smooth convex shapes
    ("sphere", "low", 1),
    ("ellipsoid", "low", 3),
    ("box", "low", 3),
    ("cylinder", "low", 2),
    ("capsule", "low", 2),
    ("frustum", "low", 1),
    ("polyhedron", "low", 2),
    ("superellipsoid", "low", 2),
    # medium: concave, man-made
    ("mug", "medium", 3),
    ("bowl", "medium", 2),
    ("torus", "medium", 2),
    ("l_shape", "medium", 2),
    ("t_shape", "medium", 2),
    ("dumbbell", "medium", 2),
    ("bottle", "medium", 2),
    ("horseshoe", "medium", 1),
    # high: irregular
    ("flower", "high", 3),
    ("star_prism", "high", 3),
    ("gear", "high", 2),
    ("bumpy_sphere", "high", 3),
    ("knobby", "high", 3),
    ("pinched", "high", 2),
    # plates (lateral grasps)
    ("plate_rect", "plate", 3),
    ("plate_disc", "plate", 2),
    ("plate_ellipse", "plate", 2),
    ("plate_polygon", "plate", 2),
    ("plate_rounded", "plate", 2),
    ("plate_stadium", "plate", 1),
    ("plate_notched", "plate", 2),
    ("plate_scalloped", "plate", 2),
)
"""(family, vertex band, how many) for every generated object, in roster order."""

NOVEL_ROSTER: tuple[tuple[str, str, int], ...] = (
    ("ellipsoid", "low", 1),
    ("polyhedron", "low", 1),
    ("mug", "medium", 1),
    ("torus", "medium", 1),
    ("flower", "high", 1),
    ("knobby", "high", 1),
    ("plate_rect", "plate", 2),
    ("plate_disc", "plate", 1),
    ("plate_ellipse", "plate", 2),
    ("plate_polygon", "plate", 2),
    ("plate_rounded", "plate", 1),
    ("plate_stadium", "plate", 1),
    ("plate_notched", "plate", 2),
    ("plate_scalloped", "plate", 1),
)
"""Objects that are only ever novel test objects (never split, never trained on): 6
solids (2 per class) and 12 plates, so that the ``paper`` split's 12 novel solids and 4
novel plates grow to 18 and 16 (a success rate resolves to 1/16 or finer). Numbered after
the :data:`ROSTER` objects of their family, e.g. ``mug_04``; drawn after them, so the
roster's objects do not change."""


@dataclass(frozen=True)
class ObjectSpec:
    """What to generate for one roster entry (cheap: no mesh is built).

    Attributes:
        name: object name, e.g. ``"mug_02"`` (the same for every seed).
        family: key of :data:`codesign.sim._meshgen.FAMILIES`.
        plate: whether it is a thin plate (lateral grasps) rather than a solid.
        convex: whether the shape is convex by construction.
        complexity: intended class: the band its vertex target was drawn from (``"low"``
            for plates).
        target_vertices: vertex budget of the display mesh.
        seed: task-set seed.
        index: position in the roster (with ``seed``, seeds the shape's generator).
        novel_only: from :data:`NOVEL_ROSTER`: only ever a novel test object.
    """

    name: str
    family: str
    plate: bool
    convex: bool
    complexity: str
    target_vertices: int
    seed: int
    index: int
    novel_only: bool = False


def object_specs(seed: int = 0) -> tuple[ObjectSpec, ...]:
    """The roster with each object's vertex target drawn for ``seed``.

    Args:
        seed: non-negative task-set seed.

    Returns:
        One spec per object, in roster order: 48 solids, 16 plates, then the
        :data:`NOVEL_ROSTER`'s 6 solids and 12 plates.

    Raises:
        ValueError: if ``seed`` is negative.
    """
    if seed < 0:
        raise ValueError(f"seed must be non-negative, got {seed}")
    specs = []
    made: dict[str, int] = {}  # objects of each family so far
    rosters = [(entry, False) for entry in ROSTER] + [(entry, True) for entry in NOVEL_ROSTER]
    for (family, band, count), novel_only in rosters:
        for _ in range(count):
            index = len(specs)
            k = made[family] = made.get(family, 0) + 1
            lo, hi = VERTEX_BANDS[band]
            rng = np.random.default_rng([seed, index, 0])
            target = int(round(np.exp(rng.uniform(np.log(lo), np.log(hi)))))
            fam = _meshgen.FAMILIES[family]
            specs.append(
                ObjectSpec(
                    name=f"{family}_{k:02d}",
                    family=family,
                    plate=fam.plate,
                    convex=fam.convex,
                    complexity="low" if band == "plate" else band,
                    target_vertices=target,
                    seed=seed,
                    index=index,
                    novel_only=novel_only,
                )
            )
    return tuple(specs)


def build_shape(spec: ObjectSpec) -> _meshgen.Shape:
    """Build an object's display mesh and collision parts, normalised.

    Args:
        spec: the object.

    Returns:
        The shape with largest extent 1 and its centre of mass at the origin; the parts
        are moved and scaled with the mesh.
    """
    rng = np.random.default_rng([spec.seed, spec.index, 1])
    shape = _meshgen.FAMILIES[spec.family].build(rng, spec.target_vertices)
    scale, offset = normalise(shape.mesh)
    mesh = shape.mesh.copy()
    mesh.vertices = mesh.vertices * scale + offset
    return _meshgen.Shape(mesh, tuple(p * scale + offset for p in shape.parts))


def normalise(mesh: trimesh.Trimesh) -> tuple[float, np.ndarray]:
    """Scale and offset that give a mesh largest extent 1 and its centre of mass at 0.

    Args:
        mesh: a mesh with positive extent. The centre of mass is the mesh's own if it
            encloses a volume, else its convex hull's.

    Returns:
        (scale, offset (3,)): ``vertices * scale + offset`` is normalised.
    """
    scale = 1.0 / float(mesh.extents.max())
    body = mesh if mesh.is_volume else mesh.convex_hull
    return scale, -np.asarray(body.center_mass) * scale


def generate_objects(
    seed: int = 0,
    names: Iterable[str] | None = None,
    cache_dir: str | os.PathLike | None = None,
) -> tuple[ObjectAsset, ...]:
    """Generate (or load from the cache) the objects of a seed.

    Building is fast (the whole set of 82 takes seconds), so it runs in-process.

    Args:
        seed: non-negative task-set seed.
        names: object names to generate (default: all of :func:`object_specs`).
        cache_dir: cache root (default :func:`default_cache_dir`).

    Returns:
        The assets, in roster order.

    Raises:
        ValueError: for a negative seed or an unknown name.
    """
    specs = object_specs(seed)
    if names is not None:
        wanted = set(names)
        unknown = wanted - {s.name for s in specs}
        if unknown:
            raise ValueError(f"unknown object names: {sorted(unknown)}")
        specs = tuple(s for s in specs if s.name in wanted)
    root = version_root(cache_dir) / f"seed{seed}"
    root.mkdir(parents=True, exist_ok=True)
    for spec in specs:
        if not usable_entry(root / spec.name):
            shape = build_shape(spec)
            with rebuild(root / spec.name) as tmp:
                write_object(
                    tmp, spec.name, spec.family, spec.plate, spec.convex, shape, "generated"
                )
    return tuple(load_asset(root / s.name) for s in specs)
