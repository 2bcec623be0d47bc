"""Task sets: (grasp type, object) pairs, split into training objects and novel test objects.

A task is one grasp type on one object (the paper's ``t``). The paper trains on its
objects and reports success on novel ones (Table 1), so every task set has a ``train``
and a ``test`` part whose objects never overlap (except ``smoke``, see below).

- ``paper``: power and pinch on all 48 solids, lateral on all 16 plates; objects split
  75 / 25 into training and novel, stratified (see :func:`split_objects`): 36 training
  power and pinch tasks each and 12 lateral; the novel side adds the objects of
  :data:`~codesign.sim.objects.NOVEL_ROSTER` (never trained on), so it holds 18 power,
  18 pinch (6 per complexity class) and 16 lateral tasks.
- ``quick``: minute-scale runs. Training: per grasp type 4 objects drawn from the
  ``paper`` training split, spanning the complexity classes (power and pinch get
  different objects; lateral plates are of different outline families): 12 tasks. Test:
  the ``paper`` set's novel tasks (18 + 18 + 16), so a novel-object rate resolves to
  1/16 or finer.
- ``smoke``: for tests, one task per grasp type on simple convex training objects (a box
  for power, a cylinder for pinch, a rectangular plate for lateral; the next family of
  :data:`SMOKE_FAMILIES` if the split sent all of them to test); ``test`` is the same 3
  tasks as ``train``.
- a folder: a user's meshes and URDFs (:func:`codesign.sim.mesh_import.import_folder`);
  power and pinch on every object, lateral too on thin ones (smallest extent below 0.2 of
  the largest); split like ``paper``.

The same seed gives the same objects, the same split and byte-identical files.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, fields, replace
from pathlib import Path

import numpy as np

from codesign.design import GRASP_TYPES
from codesign.sim.grasps import DEFAULT_WORLD, GRASPS, WORLDS, GraspTask, get_grasp
from codesign.sim.mesh_import import import_folder
from codesign.sim.objects import COMPLEXITY_CLASSES, ObjectAsset
from codesign.sim.shapes import ObjectSpec, generate_objects, object_specs

TASKSET_NAMES = ("smoke", "quick", "paper", "folder")
TEST_FRACTION = 0.25
"""Share of each stratum's objects held out as novel test objects."""

QUICK_PER_TYPE = 4
"""Training (and test) objects per grasp type in ``quick``."""

SMOKE_FAMILIES = {
    "power": ("box", "cylinder", "ellipsoid"),
    "pinch": ("cylinder", "box", "capsule"),
    "lateral": ("plate_rect", "plate_rounded", "plate_disc"),
}
"""Per grasp type, the families ``smoke`` takes its object from, in order of preference."""

_SPLIT_SALT = 104_729  # keeps the split's random stream apart from the objects' streams


@dataclass(frozen=True)
class Task:
    """One grasp type on one object.

    Attributes:
        name: ``"<grasp_type>/<object_name>"``, e.g. ``"power/mug_03"``.
        grasp: the grasp type's task: placement, transfer, vicinity check and its world
            (object scale, mass, friction, start gap; :mod:`codesign.sim.grasps`).
        object_name: the object's name.
        urdf_path: absolute path of the object's URDF (display mesh as visual).
        sim_urdf_path: the same body with its collision parts as visual; loads much
            faster, for runs that render nothing.
        complexity: ``"low"``, ``"medium"`` or ``"high"`` (display-mesh vertex count).
        n_vertices: vertex count of the display mesh.
        convex: whether the object is convex.
        family: shape family (``"mesh"`` / ``"urdf"`` for a user's file).
        extents: bounding-box size x, y, z at ``globalScaling=1``, metres (largest 1 for
            generated objects and a user's meshes).
        inertia: inertia-tensor diagonal for 1 kg at scale 1 in the object's frame, kg m^2
            (``localInertiaDiagonal = mass * scale**2 * inertia``).
    """

    name: str
    grasp: GraspTask
    object_name: str
    urdf_path: str
    sim_urdf_path: str
    complexity: str
    n_vertices: int
    convex: bool
    family: str
    extents: tuple[float, float, float]
    inertia: tuple[float, float, float]

    @property
    def grasp_type(self) -> str:
        """``"power"``, ``"pinch"`` or ``"lateral"``."""
        return self.grasp.name

    def retuned(self, **world: float) -> Task:
        """The same task in another world: grasp-task fields replaced, e.g.
        ``task.retuned(object_scale=1.5)``."""
        return replace(self, grasp=replace(self.grasp, **world))

    @classmethod
    def of(cls, grasp_type: str, asset: ObjectAsset) -> Task:
        """The task of grasping ``asset`` with ``grasp_type`` in its calibrated world."""
        return cls(
            name=f"{grasp_type}/{asset.name}",
            grasp=get_grasp(grasp_type),
            object_name=asset.name,
            urdf_path=asset.urdf_path,
            sim_urdf_path=asset.sim_urdf_path,
            complexity=asset.complexity,
            n_vertices=asset.n_vertices,
            convex=asset.convex,
            family=asset.family,
            extents=asset.extents,
            inertia=asset.inertia,
        )


@dataclass(frozen=True)
class TaskSet:
    """Training tasks and novel test tasks.

    Attributes:
        name: ``"smoke"``, ``"quick"``, ``"paper"`` or ``"folder:<absolute path>"``.
        seed: the seed that drew the objects and the split.
        train: training tasks, grouped by grasp type (power, pinch, lateral).
        test: test tasks on objects not in ``train`` (for ``smoke``: equal to ``train``).
        skipped: (file name, reason) for each of a folder's files that could not be used.
    """

    name: str
    seed: int
    train: tuple[Task, ...]
    test: tuple[Task, ...]
    skipped: tuple[tuple[str, str], ...] = ()


WORLD_FIELDS = tuple(dict.fromkeys(f.name for world in WORLDS.values()
                                   for g in world.values() for f in fields(g)))
"""The grasp tasks' world fields a caller may retune (``lift_height``: pinch only)."""


def check_world(world: object) -> None:
    """Raise ValueError unless ``world`` maps fields of ``WORLD_FIELDS`` to a number (for
    every grasp type) or to a dict of grasp type -> number."""
    def number(v: object) -> bool:
        return isinstance(v, int | float) and not isinstance(v, bool)

    ok = isinstance(world, dict) and not set(world) - set(WORLD_FIELDS) and all(
        number(v) or (isinstance(v, dict) and not set(v) - set(GRASP_TYPES)
                      and all(number(x) for x in v.values()))
        for v in world.values())
    if not ok:
        raise ValueError(f"world fields are {', '.join(WORLD_FIELDS)}, each one number or one "
                         f"per grasp type of {', '.join(GRASP_TYPES)}; got {world!r}")


def in_world(task: Task, version: str) -> Task:
    """``task`` with its grasp type's task of world ``version`` (``WORLDS``)."""
    if version not in WORLDS:
        raise ValueError(f"unknown world {version!r}; allowed: {', '.join(WORLDS)}")
    return replace(task, grasp=WORLDS[version][task.grasp_type])


def retune(task: Task, world: dict[str, object]) -> Task:
    """``task`` with the ``world`` values for its grasp type (a dict per grasp type, or
    one number for all) of the fields its grasp task has (see ``check_world``)."""
    own = {f.name for f in fields(task.grasp)}
    changes = {k: v[task.grasp_type] if isinstance(v, dict) else v for k, v in world.items()
               if k in own and (not isinstance(v, dict) or task.grasp_type in v)}
    return task.retuned(**{k: float(v) for k, v in changes.items()}) if changes else task


def retuned_taskset(taskset: TaskSet, world: dict[str, object]) -> TaskSet:
    """``taskset`` with every task, training and novel, retuned by ``world``."""
    check_world(world)
    return replace(taskset, train=tuple(retune(t, world) for t in taskset.train),
                   test=tuple(retune(t, world) for t in taskset.test))


def split_objects(
    names: Sequence[str], strata: Sequence[object], seed: int
) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """Split objects into training and novel test objects, stratified.

    In each stratum (objects with equal ``strata`` keys), ``round(TEST_FRACTION * n)`` of
    the ``n`` objects, drawn at random, become test objects. If that leaves no test
    object, one random object is moved to test; a single object is both.

    Args:
        names: object names.
        strata: one hashable, sortable key per name (e.g. (complexity class, convex)).
        seed: non-negative seed of the draw.

    Returns:
        (training names, test names), each in the order of ``names``.
    """
    if len(names) == 1:
        return tuple(names), tuple(names)
    rng = np.random.default_rng([seed, _SPLIT_SALT])
    test: set[str] = set()
    for key in sorted(set(strata)):
        members = [n for n, s in zip(names, strata, strict=True) if s == key]
        k = int(np.floor(TEST_FRACTION * len(members) + 0.5))
        test.update(members[i] for i in rng.permutation(len(members))[:k])
    if not test:
        test.add(names[int(rng.integers(len(names)))])
    return tuple(n for n in names if n not in test), tuple(n for n in names if n in test)


def load_taskset(
    name_or_folder: str,
    seed: int = 0,
    *,
    folder: str | os.PathLike | None = None,
    cache_dir: str | os.PathLike | None = None,
    workers: int | None = None,
    world: str = DEFAULT_WORLD,
) -> TaskSet:
    """Load a named task set or a folder of meshes, generating objects on first use.

    Args:
        name_or_folder: ``"smoke"``, ``"quick"``, ``"paper"``, ``"folder"`` (with
            ``folder``) or the path of a folder of ``.obj`` / ``.stl`` / ``.urdf`` files.
            A name wins over a folder of the same name in the working directory.
        seed: non-negative seed of the objects and of the split.
        folder: the folder, for ``name_or_folder="folder"``.
        cache_dir: object cache root (default ``$CODESIGN_CACHE/objects`` or
            ``~/.cache/codesign/objects``).
        workers: processes that decompose a folder's meshes (default: up to 4).
        world: the world whose grasp tasks the tasks take (``codesign.sim.grasps.WORLDS``).

    Returns:
        The task set.

    Raises:
        ValueError: for an unknown name, a negative seed, ``"folder"`` without ``folder``,
            or a folder with no usable object (the message lists each file's reason).
    """
    if seed < 0:
        raise ValueError(f"seed must be non-negative, got {seed}")
    if world not in WORLDS:
        raise ValueError(f"unknown world {world!r}; allowed: {', '.join(WORLDS)}")
    if name_or_folder == "folder":
        if folder is None:
            raise ValueError("load_taskset('folder') needs folder=<path of a folder of meshes>")
        taskset = _folder_taskset(Path(folder), seed, cache_dir, workers)
    elif name_or_folder in TASKSET_NAMES:
        taskset = _generated_taskset(name_or_folder, seed, cache_dir)
    elif Path(name_or_folder).expanduser().is_dir():
        taskset = _folder_taskset(Path(name_or_folder), seed, cache_dir, workers)
    else:
        raise ValueError(
            f"unknown task set {name_or_folder!r}: use one of smoke, quick, paper, folder (with "
            "folder=...) or the path of a folder of .obj/.stl/.urdf files"
        )
    return replace(taskset, train=tuple(in_world(t, world) for t in taskset.train),
                   test=tuple(in_world(t, world) for t in taskset.test))


def _generated_taskset(name: str, seed: int, cache_dir: str | os.PathLike | None) -> TaskSet:
    specs = object_specs(seed)
    solids = [s for s in specs if not s.plate and not s.novel_only]
    plates = [s for s in specs if s.plate and not s.novel_only]
    solid_split, plate_split = (
        split_objects([s.name for s in group], [(s.complexity, s.convex) for s in group], seed)
        for group in (solids, plates)
    )
    novel_solids, novel_plates = (tuple(s.name for s in specs if s.novel_only and s.plate == kind)
                                  for kind in (False, True))
    novel = {False: novel_solids, True: novel_plates}
    chosen = {
        "train": {g: (plate_split if grasp.plates else solid_split)[0]
                  for g, grasp in GRASPS.items()},
        "test": {g: (plate_split if grasp.plates else solid_split)[1] + novel[grasp.plates]
                 for g, grasp in GRASPS.items()},
    }
    if name == "quick":
        chosen["train"] = _quick_train(specs, solid_split[0], plate_split[0], seed)
    elif name == "smoke":
        family = {s.name: s.family for s in specs}
        first = {
            g: next((n,) for f in SMOKE_FAMILIES[g] for n in names if family[n] == f)
            for g, names in chosen["train"].items()
        }
        chosen = {"train": first, "test": first}
    wanted = {n for part in chosen.values() for names in part.values() for n in names}
    assets = {a.name: a for a in generate_objects(seed, wanted, cache_dir)}

    def tasks(part: str) -> tuple[Task, ...]:
        return tuple(Task.of(g, assets[n]) for g in GRASP_TYPES for n in chosen[part][g])

    return TaskSet(name, seed, tasks("train"), tasks("test"))


def _quick_train(
    specs: Sequence[ObjectSpec],
    solids: Sequence[str],
    plates: Sequence[str],
    seed: int,
) -> dict[str, tuple[str, ...]]:
    """Per grasp type, ``QUICK_PER_TYPE`` of the training ``solids`` / ``plates``.

    Grasp types on solids (power, pinch) take one object of each complexity class, then
    one of a random class, without sharing objects; one on plates (lateral) takes plates of
    different outline families first.
    """
    rng = np.random.default_rng([seed, _SPLIT_SALT, 1])
    by_name = {s.name: s for s in specs}
    shuffled = [solids[j] for j in rng.permutation(len(solids))]
    pools = {c: [n for n in shuffled if by_name[n].complexity == c] for c in COMPLEXITY_CLASSES}
    chosen = {}
    for g, grasp in GRASPS.items():  # solids first: the draws keep this order
        if grasp.plates:
            shuffled = [plates[j] for j in rng.permutation(len(plates))]
            chosen[g] = _distinct_families(shuffled, [by_name[p].family for p in shuffled])
        else:
            chosen[g] = _spanning(pools, rng)
    return chosen


def _spanning(pools: dict[str, list[str]], rng: np.random.Generator) -> tuple[str, ...]:
    """Take one object per class (in class order), then from random non-empty classes."""
    picks = [pools[c].pop() for c in COMPLEXITY_CLASSES if pools[c]]
    while len(picks) < QUICK_PER_TYPE and any(pools.values()):
        left = [c for c in COMPLEXITY_CLASSES if pools[c]]
        picks.append(pools[left[int(rng.integers(len(left)))]].pop())
    return tuple(picks[:QUICK_PER_TYPE])


def _distinct_families(names: Sequence[str], families: Sequence[str]) -> tuple[str, ...]:
    """The first ``QUICK_PER_TYPE`` names, preferring names of families not yet taken."""
    fresh, seen = [], set()
    for name, family in zip(names, families, strict=True):
        if family not in seen:
            fresh.append(name)
            seen.add(family)
    rest = [n for n in names if n not in fresh]
    return tuple((fresh + rest)[:QUICK_PER_TYPE])


def _folder_taskset(
    folder: Path, seed: int, cache_dir: str | os.PathLike | None, workers: int | None
) -> TaskSet:
    assets, skipped = import_folder(folder, cache_dir=cache_dir, workers=workers)
    if not assets:
        reasons = "; ".join(f"{name}: {reason}" for name, reason in skipped) or "no files"
        raise ValueError(f"no usable .obj/.stl/.urdf object in {folder} ({reasons})")
    train, test = split_objects(
        [a.name for a in assets], [(a.complexity, a.convex) for a in assets], seed
    )
    by_name = {a.name: a for a in assets}

    def tasks(names: Iterable[str]) -> tuple[Task, ...]:
        objs = [by_name[n] for n in names]
        return tuple(Task.of(g, a) for g, grasp in GRASPS.items() for a in objs
                     if a.plate or not grasp.plates)

    return TaskSet(
        f"folder:{folder.expanduser().resolve()}", seed, tasks(train), tasks(test), skipped
    )
