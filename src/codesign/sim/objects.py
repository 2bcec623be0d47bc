"""What an object is: its description (``ObjectAsset``), complexity class and cache place.

The grasp objects come from two pipelines that share this module and
:mod:`codesign.sim.object_files` (the files every object has):

- :mod:`codesign.sim.shapes`: EGAD-like objects generated from a seed (the roster,
  the shape families of :mod:`codesign.sim._meshgen`);
- :mod:`codesign.sim.mesh_import`: a user's folder of meshes and URDFs.

Both cache under ``<cache>/v<GENERATOR_VERSION>/``, the ``objects`` folder of the
cache that LABO shares (:mod:`codesign.cache`): ``seed<seed>/<name>/`` for generated
objects, ``folder/<name>-<digest>/`` for a user's meshes. An entry's ``meta.json``
holds the SHA-256 of each of its files; ``usable_entry`` checks them before an entry
is used; one that fails (damaged, or written before the digests were kept) is rebuilt
into a temporary folder that then replaces it atomically (``cache.atomic_dir`` with
``replace=True``), so a run reading the entry meanwhile never finds it missing.
"""

from __future__ import annotations

import json
import logging
import os
from contextlib import AbstractContextManager
from dataclasses import dataclass
from pathlib import Path

from codesign import cache

log = logging.getLogger(__name__)

GENERATOR_VERSION = 3  # 3: coordinates in canonical form (no negative zero)
"""Bump when a builder, the normalisation or a file format changes (it keys the cache)."""

COMPLEXITY_CLASSES = ("low", "medium", "high")
COMPLEXITY_THRESHOLDS = (5000, 7000)
"""Display-mesh vertex counts: low < 5000 <= medium <= 7000 < high (the paper's values)."""


def complexity_class(n_vertices: int) -> str:
    """The paper's geometric-complexity class of a mesh.

    Args:
        n_vertices: vertex count of the display mesh.

    Returns:
        ``"low"`` (< 5000), ``"medium"`` (5000 to 7000) or ``"high"`` (> 7000).
    """
    low, high = COMPLEXITY_THRESHOLDS
    if n_vertices < low:
        return "low"
    return "medium" if n_vertices <= high else "high"


def default_cache_dir() -> Path:
    """``$CODESIGN_CACHE/objects`` if that variable is set, else ``~/.cache/codesign/objects``."""
    return cache.cache_dir("objects")


@dataclass(frozen=True)
class ObjectAsset:
    """A generated or imported object, ready for ``loadURDF``.

    Attributes:
        name: object name.
        family: shape family (``"mesh"`` or ``"urdf"`` for a user's file).
        plate: whether it is a thin plate (lateral grasps).
        convex: whether the shape is convex.
        complexity: ``"low"``, ``"medium"`` or ``"high"`` (:func:`complexity_class`).
        n_vertices: vertex count of the display mesh.
        extents: bounding-box size along x, y, z at scale 1, metres (largest 1 when
            normalised).
        solidity: mesh volume / convex-hull volume, in (0, 1]; 1 for a convex shape.
        inertia: diagonal (ixx, iyy, izz) of the inertia tensor about the centre of mass
            in the object's frame, for mass 1 kg at scale 1, kg m^2 (the off-diagonal
            terms, zero for most families, are dropped). At ``globalScaling=s`` and mass
            ``m``, ``changeDynamics(localInertiaDiagonal=m * s**2 * inertia)``.
        n_collision_parts: convex parts of the collision shape (0: unknown, a URDF).
        source: ``"generated"`` or the path of the user's file.
        urdf_path: absolute path of ``object.urdf`` (display mesh as visual).
        sim_urdf_path: absolute path of ``object_sim.urdf`` (collision parts as visual).
    """

    name: str
    family: str
    plate: bool
    convex: bool
    complexity: str
    n_vertices: int
    extents: tuple[float, float, float]
    solidity: float
    inertia: tuple[float, float, float]
    n_collision_parts: int
    source: str
    urdf_path: str
    sim_urdf_path: str


def version_root(cache_dir: str | os.PathLike | None) -> Path:
    """The cache folder of this generator version (``cache_dir`` or the default root)."""
    base = Path(cache_dir).expanduser() if cache_dir is not None else default_cache_dir()
    return base.resolve() / f"v{GENERATOR_VERSION}"


OBJECT_FILES = ("visual.obj", "collision.obj", "object.urdf", "object_sim.urdf")
"""The files of a cache entry besides ``meta.json``, which holds their digests."""


def entry_problem(folder: Path) -> str | None:
    """Why the cache entry ``folder`` cannot be trusted, None when it can (``meta.json``
    reads and every file matches the digest it records)."""
    try:
        digests = json.loads((folder / "meta.json").read_text())["files"]
        for name in OBJECT_FILES:
            if cache.file_digest(folder / name) != digests[name]:
                return f"has a damaged {name} (it does not match its digest)"
    except FileNotFoundError as err:
        return f"lacks {Path(str(err.filename)).name}"
    except (OSError, ValueError, KeyError, TypeError) as err:
        return f"has no readable digests in meta.json ({type(err).__name__}: {err})"
    return None


def usable_entry(folder: Path) -> bool:
    """Whether the cache entry ``folder`` exists and passes ``entry_problem``; one that
    exists and fails is logged as a warning and left for readers until its rebuilt copy
    replaces it (``rebuild``); temporary folders of killed writers beside it are removed."""
    cache.remove_stale(folder.parent, ".tmp-*")
    if not folder.exists():
        return False
    problem = entry_problem(folder)
    if problem is None:
        return True
    log.warning("object cache entry %s %s; rebuilding it", folder, problem)
    return False


def rebuild(folder: Path) -> AbstractContextManager[Path]:
    """A temporary folder to write the entry ``folder`` into; when the block ends it
    takes ``folder``'s place in one atomic step, replacing a damaged entry there (a
    complete one another process wrote meanwhile is replaced by ours, equal to it)."""
    return cache.atomic_dir(folder, replace=True)


def load_asset(folder: Path) -> ObjectAsset:
    """The asset whose files ``object_files.write_object`` wrote into ``folder``."""
    meta = json.loads((folder / "meta.json").read_text())
    fields = {k: meta[k] for k in ObjectAsset.__dataclass_fields__ if k in meta}
    fields.update(extents=tuple(meta["extents"]), inertia=tuple(meta["inertia"]))
    return ObjectAsset(
        **fields,
        urdf_path=str(folder / "object.urdf"),
        sim_urdf_path=str(folder / "object_sim.urdf"),
    )
