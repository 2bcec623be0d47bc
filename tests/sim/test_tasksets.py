"""Task sets: sizes, splits, determinism, folders of a user's meshes, errors."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from collections import Counter
from pathlib import Path

import numpy as np
import pybullet as pb
import pytest
import trimesh

from codesign.sim.mesh_import import import_folder
from codesign.sim.shapes import object_specs
from codesign.sim.tasksets import Task, TaskSet, load_taskset, split_objects


def _objects(tasks: tuple[Task, ...]) -> set[str]:
    return {t.object_name for t in tasks}


def _per_type(tasks: tuple[Task, ...]) -> dict[str, int]:
    return dict(Counter(t.grasp_type for t in tasks))


@pytest.fixture(scope="module")
def paper(paper_objects, object_cache) -> TaskSet:
    return load_taskset("paper", cache_dir=object_cache)


@pytest.fixture(scope="module")
def quick(paper_objects, object_cache) -> TaskSet:
    return load_taskset("quick", cache_dir=object_cache)


def test_paper_covers_every_object_split_75_25_plus_novel_only(paper):
    assert _per_type(paper.train) == {"power": 36, "pinch": 36, "lateral": 12}
    assert _per_type(paper.test) == {"power": 18, "pinch": 18, "lateral": 16}
    assert not _objects(paper.train) & _objects(paper.test)
    assert len(_objects(paper.train) | _objects(paper.test)) == 82
    novel_only = {s.name for s in object_specs(0) if s.novel_only}
    assert not novel_only & _objects(paper.train) and novel_only <= _objects(paper.test)
    test_solids = [t for t in paper.test if t.grasp_type == "power"]
    assert Counter(t.complexity for t in test_solids) == {"low": 6, "medium": 6, "high": 6}
    assert all(t.extents[2] < 0.2 for t in paper.train + paper.test if t.grasp_type == "lateral")


def test_quick_trains_small_and_tests_on_every_novel_object(paper, quick):
    assert _per_type(quick.train) == {"power": 4, "pinch": 4, "lateral": 4}
    assert quick.test == paper.test
    assert min(_per_type(quick.test).values()) >= 16
    assert _objects(quick.train) <= _objects(paper.train)
    for grasp in ("power", "pinch"):
        classes = {t.complexity for t in quick.train if t.grasp_type == grasp}
        assert classes == {"low", "medium", "high"}
    power = {t.object_name for t in quick.train if t.grasp_type == "power"}
    pinch = {t.object_name for t in quick.train if t.grasp_type == "pinch"}
    assert not power & pinch
    assert len({t.family for t in quick.train if t.grasp_type == "lateral"}) == 4


def test_smoke_is_one_simple_task_per_grasp_type(paper, object_cache):
    smoke = load_taskset("smoke", cache_dir=object_cache)
    assert [(t.grasp_type, t.family) for t in smoke.train] == [
        ("power", "box"),
        ("pinch", "cylinder"),
        ("lateral", "plate_rect"),
    ]
    assert smoke.test == smoke.train
    assert set(smoke.train) <= set(paper.train)


def test_tasks_are_named_and_describe_their_object(paper):
    task = paper.train[0]
    assert task.name == f"{task.grasp_type}/{task.object_name}"
    assert Path(task.urdf_path).is_file() and Path(task.sim_urdf_path).is_file()
    assert len(task.extents) == 3 and len(task.inertia) == 3
    assert task.complexity in ("low", "medium", "high")


def test_same_seed_same_set_and_other_seed_other_split(paper, object_cache, tmp_path):
    assert load_taskset("paper", seed=0, cache_dir=object_cache) == paper
    solids = [s for s in object_specs(0) if not s.plate and not s.novel_only]
    names, strata = [s.name for s in solids], [(s.complexity, s.convex) for s in solids]
    assert split_objects(names, strata, 0) == split_objects(names, strata, 0)
    assert split_objects(names, strata, 0) != split_objects(names, strata, 1)
    other = load_taskset("smoke", seed=1, cache_dir=tmp_path)
    assert other.seed == 1 and len(other.train) == 3


def test_split_keeps_strata_and_small_sets_usable():
    names = [f"o{i}" for i in range(8)]
    train, test = split_objects(names, ["a"] * 4 + ["b"] * 4, seed=3)
    assert len(test) == 2 and {n for n in test} & set(names[:4]) and set(test) & set(names[4:])
    assert split_objects(["only"], ["a"], seed=0) == (("only",), ("only",))
    train, test = split_objects(["x", "y"], ["a", "b"], seed=0)
    assert len(train) == len(test) == 1
    assert split_objects(names, ["a"] * 8, seed=5) == split_objects(names, ["a"] * 8, seed=5)


def test_unknown_name_lists_the_task_sets():
    with pytest.raises(ValueError, match="smoke, quick, paper, folder"):
        load_taskset("no-such-set")
    with pytest.raises(ValueError, match="folder="):
        load_taskset("folder")
    with pytest.raises(ValueError, match="non-negative"):
        load_taskset("smoke", seed=-1)


@pytest.fixture()
def mesh_folder(tmp_path: Path) -> Path:
    folder = tmp_path / "meshes"
    folder.mkdir()
    trimesh.creation.box((0.3, 0.2, 0.1)).export(folder / "brick.stl")
    trimesh.creation.torus(0.05, 0.015).export(folder / "ring.obj")
    trimesh.creation.box((0.4, 0.3, 0.02)).export(folder / "tile.OBJ")
    (folder / "broken.obj").write_bytes(np.random.default_rng(0).bytes(3000))
    (folder / "notes.txt").write_text("not a mesh")
    (folder / "post.urdf").write_text(
        '<robot name="post"><link name="base"><inertial><mass value="2"/>'
        '<inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial>'
        '<collision><geometry><box size="0.1 0.1 0.5"/></geometry></collision>'
        "</link></robot>"
    )
    return folder


def test_folder_reports_the_broken_mesh_and_loads_the_rest(mesh_folder, tmp_path):
    with pytest.warns(UserWarning, match="broken.obj"):
        ts = load_taskset(str(mesh_folder), seed=0, cache_dir=tmp_path / "cache")
    assert ts.name == f"folder:{mesh_folder.resolve()}"
    assert [name for name, _ in ts.skipped] == ["broken.obj"]
    assert "no triangles" in ts.skipped[0][1]
    tasks = ts.train + ts.test
    assert _objects(tasks) == {"brick", "ring", "tile", "post"}
    assert not _objects(ts.train) & _objects(ts.test)
    assert {t.object_name for t in tasks if t.grasp_type == "lateral"} == {"tile"}
    assert all(Counter(t.object_name for t in tasks)[n] >= 2 for n in _objects(tasks))
    ring = next(t for t in tasks if t.object_name == "ring")
    assert not ring.convex and max(ring.extents) == pytest.approx(1.0, abs=1e-5)
    post = next(t for t in tasks if t.object_name == "post")
    assert post.extents == pytest.approx((0.1, 0.1, 0.5), abs=1e-3)  # URDFs keep their scale
    client = pb.connect(pb.DIRECT)
    try:
        for task in tasks:
            pb.loadURDF(task.urdf_path, physicsClientId=client)
    finally:
        pb.disconnect(client)
    with pytest.warns(UserWarning, match="broken.obj"):
        again = load_taskset("folder", folder=mesh_folder, cache_dir=tmp_path / "cache", workers=1)
    assert again == ts


def _urdf(mesh: str) -> str:
    return (f'<robot name="r"><link name="base"><inertial><mass value="1"/>'
            f'<inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial>'
            f'<visual><geometry><mesh filename="{mesh}"/></geometry></visual>'
            f'<collision><geometry><mesh filename="{mesh}"/></geometry></collision>'
            f"</link></robot>")


def test_hostile_files_are_skipped_by_name_with_the_reason(tmp_path):
    """A flat triangle (no convex hull), a malformed URDF, a mesh over the face limit and a
    URDF naming a mesh outside the folder: each skipped with its reason, the rest loaded."""
    folder = tmp_path / "hostile"
    folder.mkdir()
    trimesh.creation.box((0.3, 0.2, 0.1)).export(folder / "brick.stl")
    (folder / "triangle.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 1\nf 1 2 3\n")
    (folder / "broken.urdf").write_text('<robot name="b"><link name="base">')
    trimesh.creation.icosphere(subdivisions=3).export(folder / "scan.obj")  # 1,280 faces
    trimesh.creation.box((0.1, 0.1, 0.1)).export(tmp_path / "elsewhere.obj")
    (folder / "escape.urdf").write_text(_urdf("../elsewhere.obj"))
    with pytest.warns(UserWarning, match="skipping"):
        assets, skipped = import_folder(folder, cache_dir=tmp_path / "cache", workers=1,
                                        max_faces=1000)
    assert [a.name for a in assets] == ["brick"]
    reasons = dict(skipped)
    assert sorted(reasons) == ["broken.urdf", "escape.urdf", "scan.obj", "triangle.obj"]
    assert "flat (its vertices lie in one plane" in reasons["triangle.obj"]
    assert "not a well-formed URDF" in reasons["broken.urdf"]
    assert "1280 faces, more than the limit of 1000" in reasons["scan.obj"]
    assert "names a mesh outside its folder (../elsewhere.obj)" in reasons["escape.urdf"]


UNGUARDED = """import sys
from codesign.sim import load_taskset
ts = load_taskset(sys.argv[1], workers=2)
print(sorted({t.object_name for t in ts.train + ts.test}))
"""


def test_a_script_without_a_main_guard_loads_a_folder_on_a_cold_cache(tmp_path):
    """Workers would re-run the unguarded script: the meshes are decomposed in-process."""
    folder = tmp_path / "meshes"
    folder.mkdir()
    trimesh.creation.box((0.3, 0.2, 0.1)).export(folder / "brick.stl")
    trimesh.creation.box((0.4, 0.3, 0.05)).export(folder / "slab.stl")
    script = tmp_path / "plain.py"
    script.write_text(UNGUARDED)
    env = {**os.environ, "CODESIGN_CACHE": str(tmp_path / "cold")}
    done = subprocess.run([sys.executable, str(script), str(folder)], capture_output=True,
                          text=True, timeout=900, env=env)  # a hang guard
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.strip() == "['brick', 'slab']"


def test_folder_without_usable_objects_is_an_error(tmp_path):
    folder = tmp_path / "junk"
    folder.mkdir()
    (folder / "broken.obj").write_text("this is not a mesh\n")
    with pytest.warns(UserWarning), pytest.raises(ValueError, match="broken.obj"):
        load_taskset(str(folder), cache_dir=tmp_path / "cache")
    shutil.rmtree(folder)
    folder.mkdir()
    with pytest.raises(ValueError, match="no usable"):
        load_taskset(str(folder), cache_dir=tmp_path / "cache")
