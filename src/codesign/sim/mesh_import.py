"""A user's folder of meshes and URDFs turned into grasp objects (normalised, decomposed
by V-HACD, cached by content); see ``docs/world.md``.
"""

from __future__ import annotations

import ast
import contextlib
import hashlib
import os
import re
import sys
import tempfile
import warnings
import xml.etree.ElementTree as ET
from collections.abc import Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

import numpy as np
import pybullet
import trimesh

from codesign.sim import _meshgen
from codesign.sim.object_files import solidity, write_obj, write_object
from codesign.sim.objects import (
    ObjectAsset,
    complexity_class,
    load_asset,
    rebuild,
    usable_entry,
    version_root,
)
from codesign.sim.shapes import normalise

THIN_RATIO = 0.2
"""A user's object counts as a plate if its smallest extent is below this share of its
largest."""

VHACD_OPTIONS = {"resolution": 100_000, "maxNumVerticesPerCH": 32}
"""``pybullet.vhacd`` options for a user's meshes (0.1 s to a few seconds per mesh)."""

MESH_SUFFIXES = (".obj", ".stl")

MAX_FACES = 200_000
"""Default face limit of a user's mesh: a larger one (a 10^6-face scan) is skipped, since
its decomposition and every trial's collision checks would take minutes; decimate it."""


def import_folder(
    folder: str | os.PathLike,
    cache_dir: str | os.PathLike | None = None,
    workers: int | None = None,
    max_faces: int = MAX_FACES,
) -> tuple[tuple[ObjectAsset, ...], tuple[tuple[str, str], ...]]:
    """Turn a folder of meshes and URDFs into objects.

    Files directly in ``folder`` (not in subfolders) ending in ``.obj`` or ``.stl`` (any
    case) or ``.urdf`` are used; other files are ignored. A mesh is normalised like a
    generated object (largest extent 1, centre of mass at 0), split into convex parts by
    V-HACD and cached under ``<cache>/v<version>/folder/`` keyed by its content. A URDF is
    used as it is, at its own scale, once PyBullet has loaded it. A file that cannot be
    used is skipped with its reason: unreadable, no triangles, flat (its vertices in one
    plane: no convex hull), over ``max_faces`` faces, a malformed URDF, or one naming a
    mesh outside ``folder``.

    Args:
        folder: the folder.
        cache_dir: cache root (default :func:`default_cache_dir`).
        workers: processes for the decompositions (default: up to 4, no more than the CPUs
            and meshes to decompose; 1 runs in-process). Processes are used only when the
            script that called this can be re-imported by them without calling it again
            (``_pool_is_safe``); otherwise the decompositions run in this process.
        max_faces: face limit of a mesh (and of each mesh a URDF names).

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
    root = version_root(cache_dir) / "folder"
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
        if not usable_entry(target):
            jobs.append((name, path, target, max_faces))
    failures = dict(_import_meshes(jobs, workers))
    assets, skipped = [], []
    for name, path, target in entries:
        try:
            if target is None:
                assets.append(_urdf_asset(name, path, folder, max_faces))
            elif str(path) in failures:
                raise ValueError(failures[str(path)])
            else:
                assets.append(load_asset(target))
        except ValueError as err:
            skipped.append((path.name, str(err)))
            warnings.warn(f"skipping {path.name}: {err}", stacklevel=2)
    return tuple(assets), tuple(skipped)


def _safe_name(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]", "_", name)


def _import_meshes(
    jobs: Sequence[tuple[str, Path, Path, int]], workers: int | None
) -> list[tuple[str, str]]:
    """Import meshes ``(name, file, cache folder, face limit)``, in worker processes when
    that pays and is safe.

    Returns:
        (file, reason) for each mesh that could not be imported.
    """
    if workers is None:
        workers = min(4, os.cpu_count() or 1, len(jobs))
    if workers > 1 and _pool_is_safe():
        with ProcessPoolExecutor(workers, mp_context=get_context("spawn")) as pool:
            results = list(pool.map(_import_mesh, *zip(*jobs, strict=True)))
    else:
        results = [_import_mesh(*job) for job in jobs]
    return [failure for failure in results if failure is not None]


def _pool_is_safe() -> bool:
    """Whether spawned workers can re-import ``__main__`` without calling this again.

    A spawned worker runs the main script's top level (as ``__mp_main__``). That is safe
    when there is no main file (an interactive session, ``-c``), or when the main module
    is not running its top level now (this call comes from elsewhere), or when the line
    it is running sits under an ``if __name__ == "__main__":`` guard. A plain script that
    calls ``load_taskset(folder)`` unguarded would start the import again in every worker
    (``BrokenProcessPool``), and ``python - < file`` cannot be re-imported at all.
    """
    main = sys.modules["__main__"]
    path = getattr(main, "__file__", None)
    if path is None:
        return True
    if not os.path.exists(path):
        return False
    frame = sys._getframe()
    while frame is not None and not (frame.f_globals is main.__dict__
                                     and frame.f_code.co_name == "<module>"):
        frame = frame.f_back
    if frame is None:
        return True
    try:
        tree = ast.parse(Path(path).read_text())
    except (OSError, SyntaxError, ValueError):
        return False
    line = frame.f_lineno
    return any(_is_main_guard(node) and node.lineno <= line <= (node.end_lineno or line)
               for node in ast.walk(tree) if isinstance(node, ast.If))


def _is_main_guard(node: ast.If) -> bool:
    """Whether ``node`` is ``if __name__ == "__main__":`` (either side first)."""
    test = node.test
    if not (isinstance(test, ast.Compare) and len(test.ops) == 1
            and isinstance(test.ops[0], ast.Eq)):
        return False
    sides = [test.left, test.comparators[0]]
    return any(isinstance(a, ast.Name) and a.id == "__name__" for a in sides) and any(
        isinstance(a, ast.Constant) and a.value == "__main__" for a in sides)


def _import_mesh(name: str, path: Path, target: Path, max_faces: int) -> tuple[str, str] | None:
    """Write one of a user's meshes into ``target``; return (file, reason) on failure."""
    try:
        mesh = _read_user_mesh(path, max_faces)
        scale, offset = normalise(mesh)
        mesh.vertices = mesh.vertices * scale + offset
        with tempfile.TemporaryDirectory() as scratch:
            parts = _decompose(mesh, Path(scratch))
        plate = bool(mesh.extents.min() < THIN_RATIO * mesh.extents.max())
        convex = solidity(mesh) > 0.99
        with rebuild(target) as tmp:
            write_object(tmp, name, "mesh", plate, convex, _meshgen.Shape(mesh, parts), str(path))
    except ValueError as err:
        return str(path), str(err)
    except Exception as err:  # geometry libraries (qhull, V-HACD) raise many types
        return str(path), f"could not be imported ({type(err).__name__}: {err})"
    return None


def _read_user_mesh(path: Path, max_faces: int) -> trimesh.Trimesh:
    """Load a mesh file as one mesh of at most ``max_faces`` faces.

    Raises:
        ValueError: naming the reason if it has no usable triangles, is flat or too large.
    """
    try:
        mesh = trimesh.load(path, force="mesh")
    except Exception as err:  # trimesh raises many types on bad files; the reason is kept
        raise ValueError(f"could not be read as a mesh ({type(err).__name__}: {err})") from err
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise ValueError("no triangles could be read from it")
    if len(mesh.faces) > max_faces:
        raise ValueError(f"it has {len(mesh.faces)} faces, more than the limit of {max_faces}; "
                         "decimate it")
    if not np.all(np.isfinite(mesh.vertices)) or float(mesh.extents.min()) <= 0:
        raise ValueError("the mesh is degenerate (non-finite or flat)")
    centred = mesh.vertices - mesh.vertices.mean(axis=0)
    if np.linalg.matrix_rank(centred, tol=1e-9 * float(mesh.extents.max())) < 3:
        raise ValueError("the mesh is flat (its vertices lie in one plane: it has no convex "
                         "hull)")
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
    write_obj(source, cube)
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


def _urdf_asset(name: str, path: Path, folder: Path, max_faces: int) -> ObjectAsset:
    """Describe a user's URDF after loading it in a private DIRECT client.

    Raises:
        ValueError: if it is not well-formed XML, names a mesh outside ``folder`` (or one
            that fails ``_read_user_mesh``), or PyBullet cannot load it.
    """
    meshes = [_read_user_mesh(file, max_faces) for file in _urdf_meshes(path, folder, "visual")]
    for file in _urdf_meshes(path, folder, "collision"):
        _read_user_mesh(file, max_faces)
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
    n_vertices = sum(len(m.vertices) for m in meshes)
    hull_share = solidity(trimesh.util.concatenate(meshes)) if meshes else 1.0
    return ObjectAsset(
        name=name,
        family="urdf",
        plate=bool(extents.min() < THIN_RATIO * extents.max()),
        convex=hull_share > 0.99,
        complexity=complexity_class(n_vertices),
        n_vertices=n_vertices,
        extents=tuple(round(float(x), 6) for x in extents),
        solidity=round(hull_share, 6),
        inertia=tuple(float(i) / mass if mass > 0 else 0.0 for i in inertia),
        n_collision_parts=0,
        source=str(path),
        urdf_path=str(path),
        sim_urdf_path=str(path),
    )


def _urdf_meshes(path: Path, folder: Path, kind: str) -> list[Path]:
    """The existing mesh files a URDF's ``kind`` (``visual``, ``collision``) elements name.

    Raises:
        ValueError: the URDF is not well-formed XML, or names a mesh outside ``folder``.
    """
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as err:
        raise ValueError(f"it is not a well-formed URDF ({err})") from err
    files = []
    for element in root.iter(kind):
        for mesh in element.iter("mesh"):
            name = mesh.get("filename", "")
            file = (path.parent / name).resolve()
            if "://" in name or not file.is_relative_to(folder):
                raise ValueError(f"it names a mesh outside its folder ({name})")
            if file.is_file():
                files.append(file)
    return files
