"""EGAD-like grasp objects: generated from a seed, decomposed for collision, cached as URDFs.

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

import contextlib
import hashlib
import json
import os
import re
import shutil
import sys
import tempfile
import warnings
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from multiprocessing import get_context
from pathlib import Path

import numpy as np
import pybullet
import trimesh

from codesign.sim import _meshgen

GENERATOR_VERSION = 2
"""Bump when a builder, the normalisation or a file format changes (it keys the cache)."""

COMPLEXITY_CLASSES = ("low", "medium", "high")
COMPLEXITY_THRESHOLDS = (5000, 7000)
"""Display-mesh vertex counts: low < 5000 <= medium <= 7000 < high (the paper's values)."""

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

THIN_RATIO = 0.2
"""A user's object counts as a plate if its smallest extent is below this share of its
largest."""

VHACD_OPTIONS = {"resolution": 100_000, "maxNumVerticesPerCH": 32}
"""``pybullet.vhacd`` options for a user's meshes (0.1 s to a few seconds per mesh)."""

MESH_SUFFIXES = (".obj", ".stl")

_PALETTE = (
    (0.85, 0.33, 0.24),
    (0.25, 0.55, 0.80),
    (0.40, 0.70, 0.35),
    (0.90, 0.70, 0.20),
    (0.60, 0.40, 0.75),
    (0.30, 0.70, 0.70),
)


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
    root = os.environ.get("CODESIGN_CACHE")
    base = Path(root) if root else Path.home() / ".cache" / "codesign"
    return base / "objects"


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
    root = _version_root(cache_dir) / f"seed{seed}"
    root.mkdir(parents=True, exist_ok=True)
    for spec in specs:
        if not (root / spec.name / "meta.json").exists():
            shape = build_shape(spec)
            with _atomic_dir(root / spec.name) as tmp:
                _write_object(
                    tmp, spec.name, spec.family, spec.plate, spec.convex, shape, "generated"
                )
    return tuple(_load_asset(root / s.name) for s in specs)


def import_folder(
    folder: str | os.PathLike,
    cache_dir: str | os.PathLike | None = None,
    workers: int | None = None,
) -> tuple[tuple[ObjectAsset, ...], tuple[tuple[str, str], ...]]:
    """Turn a folder of meshes and URDFs into objects.

    Files directly in ``folder`` (not in subfolders) ending in ``.obj`` or ``.stl`` (any
    case) or ``.urdf`` are used; other files are ignored. A mesh is normalised like a
    generated object (largest extent 1, centre of mass at 0), split into convex parts by
    V-HACD and cached under ``<cache>/v<version>/folder/`` keyed by its content. A URDF is
    used as it is, at its own scale, once PyBullet has loaded it.

    Args:
        folder: the folder.
        cache_dir: cache root (default :func:`default_cache_dir`).
        workers: processes for the decompositions (default: up to 4, no more than the CPUs
            and meshes to decompose; 1 runs in-process).

    Returns:
        (assets sorted by file name, skipped files as (file name, reason) pairs). Each
        skipped file is also reported with :func:`warnings.warn`.

    Raises:
        FileNotFoundError: if ``folder`` is not a directory.
    """
    folder = Path(folder).expanduser().resolve()
    if not folder.is_dir():
        raise FileNotFoundError(f"not a folder: {folder}")
    suffixes = (*MESH_SUFFIXES, ".urdf")
    files = sorted(p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in suffixes)
    stems = [p.stem for p in files]
    root = _version_root(cache_dir) / "folder"
    root.mkdir(parents=True, exist_ok=True)
    entries: list[tuple[str, Path, Path | None]] = []  # (name, file, cache folder of a mesh)
    jobs = []
    for path in files:
        unique = stems.count(path.stem) == 1
        name = _safe_name(path.stem if unique else f"{path.stem}_{path.suffix[1:]}")
        if path.suffix.lower() == ".urdf":
            entries.append((name, path, None))
            continue
        digest = hashlib.sha256(path.read_bytes()).hexdigest()[:16]
        target = root / f"{name}-{digest}"
        entries.append((name, path, target))
        if not (target / "meta.json").exists():
            jobs.append((name, path, target))
    failures = dict(_import_meshes(jobs, workers))
    assets, skipped = [], []
    for name, path, target in entries:
        try:
            if target is None:
                assets.append(_urdf_asset(name, path))
            elif str(path) in failures:
                raise ValueError(failures[str(path)])
            else:
                assets.append(_load_asset(target))
        except ValueError as err:
            skipped.append((path.name, str(err)))
            warnings.warn(f"skipping {path.name}: {err}", stacklevel=2)
    return tuple(assets), tuple(skipped)


# ------------------------------------------------------------------------------ internals


def _version_root(cache_dir: str | os.PathLike | None) -> Path:
    base = Path(cache_dir).expanduser() if cache_dir is not None else default_cache_dir()
    return base.resolve() / f"v{GENERATOR_VERSION}"


def _safe_name(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]", "_", name)


@contextlib.contextmanager
def _atomic_dir(final: Path) -> Iterator[Path]:
    """Yield a temporary sibling of ``final``; rename it to ``final`` when the body ends.

    If another process created ``final`` meanwhile, its copy is kept and ours dropped.
    """
    tmp = Path(tempfile.mkdtemp(prefix=f".tmp-{final.name}-", dir=final.parent))
    try:
        yield tmp
        tmp.chmod(0o755)  # mkdtemp makes it private; the cache is readable like any folder
        try:
            os.rename(tmp, final)
        except OSError:
            if not (final / "meta.json").exists():
                raise
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _import_meshes(
    jobs: Sequence[tuple[str, Path, Path]], workers: int | None
) -> list[tuple[str, str]]:
    """Import meshes ``(name, file, cache folder)``, in worker processes when that pays.

    Returns:
        (file, reason) for each mesh that could not be imported.
    """
    if workers is None:
        workers = min(4, os.cpu_count() or 1, len(jobs))
    if workers > 1 and _main_is_importable():
        with ProcessPoolExecutor(workers, mp_context=get_context("spawn")) as pool:
            results = list(pool.map(_import_mesh, *zip(*jobs, strict=True)))
    else:
        results = [_import_mesh(*job) for job in jobs]
    return [failure for failure in results if failure is not None]


def _main_is_importable() -> bool:
    """Whether spawned workers can re-import ``__main__`` (not so for ``python - < file``)."""
    path = getattr(sys.modules["__main__"], "__file__", None)
    return path is None or os.path.exists(path)


def _import_mesh(name: str, path: Path, target: Path) -> tuple[str, str] | None:
    """Write one of a user's meshes into ``target``; return (file, reason) on failure."""
    try:
        mesh = _read_user_mesh(path)
        scale, offset = normalise(mesh)
        mesh.vertices = mesh.vertices * scale + offset
        with tempfile.TemporaryDirectory() as scratch:
            parts = _decompose(mesh, Path(scratch))
        plate = bool(mesh.extents.min() < THIN_RATIO * mesh.extents.max())
        convex = _solidity(mesh) > 0.99
        with _atomic_dir(target) as tmp:
            _write_object(tmp, name, "mesh", plate, convex, _meshgen.Shape(mesh, parts), str(path))
    except ValueError as err:
        return str(path), str(err)
    return None


def _read_user_mesh(path: Path) -> trimesh.Trimesh:
    """Load a mesh file as one mesh.

    Raises:
        ValueError: naming the reason if it has no usable triangles.
    """
    try:
        mesh = trimesh.load(path, force="mesh")
    except Exception as err:  # trimesh raises many types on bad files; the reason is kept
        raise ValueError(f"could not be read as a mesh ({type(err).__name__}: {err})") from err
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise ValueError("no triangles could be read from it")
    if not np.all(np.isfinite(mesh.vertices)) or float(mesh.extents.min()) <= 0:
        raise ValueError("the mesh is degenerate (non-finite or flat)")
    return mesh


@contextlib.contextmanager
def _quiet_stdout() -> Iterator[None]:
    """Silence C-level writes to stdout (V-HACD prints its progress there)."""
    sys.stdout.flush()
    saved = os.dup(1)
    null = os.open(os.devnull, os.O_WRONLY)
    os.dup2(null, 1)
    try:
        yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)
        os.close(null)


def _decompose(mesh: trimesh.Trimesh, scratch: Path) -> tuple[np.ndarray, ...]:
    """V-HACD convex parts of a mesh, as point sets.

    The mesh is stretched to a unit cube first and the parts stretched back (an affine
    map keeps parts convex): V-HACD sizes its voxels by the smallest extent, which makes
    it take many seconds on a thin plate otherwise.

    Raises:
        ValueError: if V-HACD produced nothing.
    """
    stretch = np.asarray(mesh.extents)
    cube = mesh.copy()
    cube.vertices = cube.vertices / stretch
    source, target = scratch / "in.obj", scratch / "out.obj"
    _write_obj(source, cube)
    with _quiet_stdout():
        pybullet.vhacd(str(source), str(target), str(scratch / "vhacd.log"), **VHACD_OPTIONS)
    text = target.read_text() if target.exists() else ""
    parts: list[list[list[float]]] = []
    for line in text.splitlines():
        if line.startswith("o "):
            parts.append([])
        elif line.startswith("v ") and parts:
            parts[-1].append([float(x) for x in line.split()[1:4]])
    parts = [p for p in parts if len(p) >= 4]
    if not parts:
        raise ValueError("the convex decomposition (V-HACD) produced no parts")
    return tuple(np.array(p) * stretch for p in parts)


def _write_object(
    folder: Path,
    name: str,
    family: str,
    plate: bool,
    convex: bool,
    shape: _meshgen.Shape,
    source: str,
) -> None:
    """Write the mesh files, URDFs and metadata of one normalised object into ``folder``.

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
    _write_obj(folder / "visual.obj", mesh)
    hulls = [trimesh.convex.convex_hull(p) for p in shape.parts]
    _write_parts(folder / "collision.obj", hulls)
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
        "solidity": round(_solidity(mesh), 6),
        "inertia": [round(float(x), 9) for x in inertia],
        "n_collision_parts": len(hulls),
        "source": source,
        "generator_version": GENERATOR_VERSION,
    }
    (folder / "meta.json").write_text(json.dumps(meta, indent=1, sort_keys=True) + "\n")


def _solidity(mesh: trimesh.Trimesh) -> float:
    """Volume over convex-hull volume (1 for a mesh that does not enclose a volume)."""
    if not mesh.is_volume:
        return 1.0
    return min(1.0, float(mesh.volume) / float(mesh.convex_hull.volume))


def _obj_lines(mesh: trimesh.Trimesh, first: int) -> list[str]:
    lines = [f"v {x:.6f} {y:.6f} {z:.6f}\n" for x, y, z in mesh.vertices]
    return lines + [f"f {a} {b} {c}\n" for a, b, c in mesh.faces + first]


def _write_obj(path: Path, mesh: trimesh.Trimesh) -> None:
    """Write a minimal Wavefront OBJ (6 decimals), byte-identical for identical meshes."""
    path.write_text("".join(_obj_lines(mesh, 1)))


def _write_parts(path: Path, hulls: Sequence[trimesh.Trimesh]) -> None:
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


def _load_asset(folder: Path) -> ObjectAsset:
    meta = json.loads((folder / "meta.json").read_text())
    fields = {k: meta[k] for k in ObjectAsset.__dataclass_fields__ if k in meta}
    fields.update(extents=tuple(meta["extents"]), inertia=tuple(meta["inertia"]))
    return ObjectAsset(
        **fields,
        urdf_path=str(folder / "object.urdf"),
        sim_urdf_path=str(folder / "object_sim.urdf"),
    )


def _urdf_asset(name: str, path: Path) -> ObjectAsset:
    """Describe a user's URDF after loading it in a private DIRECT client.

    Raises:
        ValueError: if PyBullet cannot load it.
    """
    client = pybullet.connect(pybullet.DIRECT)
    try:
        try:
            body = pybullet.loadURDF(str(path), physicsClientId=client)
        except pybullet.error as err:
            raise ValueError(f"PyBullet could not load it ({err})") from err
        links = range(-1, pybullet.getNumJoints(body, physicsClientId=client))
        boxes = np.array([pybullet.getAABB(body, i, physicsClientId=client) for i in links])
        extents = boxes[:, 1].max(axis=0) - boxes[:, 0].min(axis=0)
        mass, _, inertia = pybullet.getDynamicsInfo(body, -1, physicsClientId=client)[:3]
    finally:
        pybullet.disconnect(client)
    meshes = list(_urdf_visual_meshes(path))
    n_vertices = sum(len(m.vertices) for m in meshes)
    solidity = _solidity(trimesh.util.concatenate(meshes)) if meshes else 1.0
    return ObjectAsset(
        name=name,
        family="urdf",
        plate=bool(extents.min() < THIN_RATIO * extents.max()),
        convex=solidity > 0.99,
        complexity=complexity_class(n_vertices),
        n_vertices=n_vertices,
        extents=tuple(round(float(x), 6) for x in extents),
        solidity=round(solidity, 6),
        inertia=tuple(float(i) / mass if mass > 0 else 0.0 for i in inertia),
        n_collision_parts=0,
        source=str(path),
        urdf_path=str(path),
        sim_urdf_path=str(path),
    )


def _urdf_visual_meshes(path: Path) -> Iterator[trimesh.Trimesh]:
    """The visual meshes a URDF names by plain (relative or absolute) filenames."""
    for visual in ET.parse(path).getroot().iter("visual"):
        for element in visual.iter("mesh"):
            file = path.parent / element.get("filename", "")
            if file.is_file():
                yield _read_user_mesh(file)
