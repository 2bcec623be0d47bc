"""Generated objects: roster, complexity classes, files, decomposition, physics, cache."""

from __future__ import annotations

import dataclasses
import filecmp
import json
import os
import subprocess
import sys
from collections import Counter
from pathlib import Path

import numpy as np
import pybullet as pb
import pytest
import trimesh

from codesign.sim import objects, shapes
from codesign.sim.objects import (
    COMPLEXITY_CLASSES,
    COMPLEXITY_THRESHOLDS,
    ObjectAsset,
    complexity_class,
    default_cache_dir,
)
from codesign.sim.shapes import build_shape, generate_objects, object_specs

FILES = ("visual.obj", "collision.obj", "object.urdf", "object_sim.urdf", "meta.json")


def _folder(asset: ObjectAsset) -> Path:
    return Path(asset.urdf_path).parent


def _parts(path: Path) -> list[np.ndarray]:
    """Vertices of each ``o`` group of an OBJ."""
    parts: list[list[list[float]]] = []
    for line in path.read_text().splitlines():
        if line.startswith("o "):
            parts.append([])
        elif line.startswith("v "):
            parts[-1].append([float(x) for x in line.split()[1:]])
    return [np.array(p) for p in parts]


@pytest.fixture(scope="module")
def visual_meshes(paper_objects) -> dict[str, trimesh.Trimesh]:
    """Each object's display mesh as written, loaded once."""
    return {a.name: trimesh.load(_folder(a) / "visual.obj", force="mesh") for a in paper_objects}


def test_roster_has_48_solids_and_16_plates_in_three_classes():
    specs = [s for s in object_specs(0) if not s.novel_only]
    solids = [s for s in specs if not s.plate]
    assert len(solids) == 48 and len(specs) - len(solids) == 16
    assert Counter(s.complexity for s in solids) == {"low": 16, "medium": 16, "high": 16}
    assert len({s.name for s in specs}) == len(specs)
    assert all(not s.convex for s in solids if s.complexity != "low")


def test_novel_only_objects_come_after_the_roster_and_leave_it_unchanged():
    specs = object_specs(0)
    novel = [s for s in specs if s.novel_only]
    assert specs[: len(specs) - len(novel)] == tuple(s for s in specs if not s.novel_only)
    solids = [s for s in novel if not s.plate]
    assert Counter(s.complexity for s in solids) == {"low": 2, "medium": 2, "high": 2}
    assert len(novel) - len(solids) == 12
    assert {"mug_04", "plate_rect_04", "plate_rect_05"} <= {s.name for s in novel}
    assert len({s.name for s in specs}) == len(specs) == 82


def test_complexity_thresholds_are_the_papers():
    assert COMPLEXITY_THRESHOLDS == (5000, 7000)
    assert [complexity_class(n) for n in (4999, 5000, 7000, 7001)] == [
        "low",
        "medium",
        "medium",
        "high",
    ]


def test_every_class_is_populated_by_real_vertex_counts(paper_objects):
    specs = {s.name: s for s in object_specs(0)}
    solids = [a for a in paper_objects if not a.plate]
    counts = Counter(a.complexity for a in solids)
    print("solids per class:", dict(counts))
    assert set(counts) == set(COMPLEXITY_CLASSES)
    for asset in paper_objects:
        assert asset.complexity == specs[asset.name].complexity, asset.name
        n_written = sum(1 for line in open(_folder(asset) / "visual.obj") if line[:2] == "v ")
        assert n_written == asset.n_vertices


def test_objects_are_normalised(paper_objects, visual_meshes):
    for asset in paper_objects:
        assert max(asset.extents) == pytest.approx(1.0, abs=1e-5), asset.name
        mesh = visual_meshes[asset.name]
        assert mesh.is_watertight, asset.name
        assert np.allclose(mesh.center_mass, 0.0, atol=1e-4), asset.name
        if asset.plate:
            assert 0.045 <= min(asset.extents) <= 0.155, asset.name


def test_concave_objects_have_a_convex_decomposition(paper_objects, visual_meshes):
    for asset in paper_objects:
        parts = _parts(_folder(asset) / "collision.obj")
        assert len(parts) == asset.n_collision_parts
        assert (len(parts) == 1) == asset.convex, asset.name
        mesh = visual_meshes[asset.name]
        volume = sum(trimesh.convex.convex_hull(p).volume for p in parts)
        # the parts cover the shape (overlaps add a little), not its convex hull
        assert 0.9 * mesh.volume < volume < 1.4 * mesh.volume, asset.name
        if asset.solidity < 0.6:
            assert volume < 0.8 * mesh.convex_hull.volume, asset.name


def test_mug_cavity_stays_open_for_collisions(paper_objects, visual_meshes):
    mug = next(a for a in paper_objects if a.family == "mug")
    mesh = visual_meshes[mug.name]
    top = mesh.vertices[:, 2].max()
    axis = mesh.vertices[mesh.vertices[:, 2] > top - 1e-6, :2].mean(axis=0)
    client = pb.connect(pb.DIRECT)
    try:
        pb.loadURDF(mug.urdf_path, physicsClientId=client)
        hit = pb.rayTest([*axis, top + 1], [*axis, top - 2], physicsClientId=client)[0]
    finally:
        pb.disconnect(client)
    bottom = mesh.vertices[:, 2].min()
    assert hit[0] >= 0 and hit[3][2] < bottom + 0.2 * (top - bottom)


def test_every_urdf_loads_elsewhere_and_comes_to_rest(paper_objects, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # mesh filenames resolve relative to the URDF
    client = pb.connect(pb.DIRECT)
    try:
        for asset in paper_objects:
            pb.resetSimulation(physicsClientId=client)
            pb.setGravity(0, 0, -9.81, physicsClientId=client)
            plane = pb.createCollisionShape(pb.GEOM_PLANE, physicsClientId=client)
            pb.createMultiBody(0, plane, physicsClientId=client)
            body = pb.loadURDF(
                asset.urdf_path,
                [0, 0, 0.8],
                flags=pb.URDF_USE_INERTIA_FROM_FILE,
                physicsClientId=client,
            )
            pb.changeDynamics(
                body, -1, rollingFriction=0.05, spinningFriction=0.05, physicsClientId=client
            )
            for _ in range(960):  # 4 s
                pb.stepSimulation(physicsClientId=client)
            velocity, spin = pb.getBaseVelocity(body, physicsClientId=client)
            assert np.linalg.norm(velocity) < 0.01, asset.name
            assert np.linalg.norm(spin) < 0.1, asset.name
            position, orientation = pb.getBasePositionAndOrientation(body, physicsClientId=client)
            rotation = np.reshape(pb.getMatrixFromQuaternion(orientation), (3, 3))
            points = np.vstack(_parts(_folder(asset) / "collision.obj")) @ rotation.T
            assert -0.02 < points[:, 2].min() + position[2] < 0.02, asset.name  # on the plane
            pb.loadURDF(asset.sim_urdf_path, [3, 0, 1], physicsClientId=client)
    finally:
        pb.disconnect(client)


def test_inertial_frame_is_the_object_frame(paper_objects, visual_meshes):
    client = pb.connect(pb.DIRECT)
    try:
        for asset in paper_objects[::5]:
            body = pb.loadURDF(
                asset.urdf_path, flags=pb.URDF_USE_INERTIA_FROM_FILE, physicsClientId=client
            )
            mass, _, inertia, position, orientation = pb.getDynamicsInfo(
                body, -1, physicsClientId=client
            )[:5]
            assert mass == 1.0
            np.testing.assert_allclose(inertia, asset.inertia, rtol=1e-6)
            assert position == (0, 0, 0) and orientation == (0, 0, 0, 1)
            pose = pb.getBasePositionAndOrientation(body, physicsClientId=client)
            assert pose == ((0, 0, 0), (0, 0, 0, 1))
            mesh = visual_meshes[asset.name]
            expected = np.diag(mesh.moment_inertia / mesh.volume)
            np.testing.assert_allclose(asset.inertia, expected, rtol=1e-3)
    finally:
        pb.disconnect(client)


def test_same_seed_gives_identical_files(paper_objects, tmp_path):
    names = ["sphere_01", "mug_01", "flower_01", "knobby_02", "plate_notched_01"]
    again = generate_objects(0, names=names, cache_dir=tmp_path)
    reference = {a.name: a for a in paper_objects}
    for asset in again:
        moved = {"urdf_path": asset.urdf_path, "sim_urdf_path": asset.sim_urdf_path}
        assert asset == dataclasses.replace(reference[asset.name], **moved)
        _, mismatch, errors = filecmp.cmpfiles(
            _folder(asset), _folder(reference[asset.name]), FILES, shallow=False
        )
        assert not mismatch and not errors, (asset.name, mismatch, errors)


def test_different_seeds_give_different_objects():
    for name in ("ellipsoid_01", "mug_01", "knobby_01", "plate_rect_01"):
        a, b = ({s.name: s for s in object_specs(seed)}[name] for seed in (0, 1))
        shape_a, shape_b = build_shape(a), build_shape(b)
        assert shape_a.mesh.vertices.shape != shape_b.mesh.vertices.shape or not np.allclose(
            shape_a.mesh.vertices, shape_b.mesh.vertices
        ), name
        assert not np.allclose(shape_a.mesh.extents, shape_b.mesh.extents), name


def test_second_call_loads_from_the_cache(paper_objects, object_cache, monkeypatch):
    def refuse(spec):
        raise AssertionError(f"rebuilt {spec.name}")

    monkeypatch.setattr(shapes, "build_shape", refuse)
    assert generate_objects(0, cache_dir=object_cache) == paper_objects


def test_concurrent_generation_leaves_complete_objects(paper_objects, tmp_path):
    names = ["box_01", "mug_02", "plate_disc_01"]
    code = (
        "import sys; from codesign.sim.shapes import generate_objects; "
        f"generate_objects(0, names={names!r}, cache_dir=sys.argv[1])"
    )
    runs = [subprocess.Popen([sys.executable, "-c", code, str(tmp_path)]) for _ in range(2)]
    assert [run.wait(timeout=900) for run in runs] == [0, 0]  # a hang guard
    seed_dir = tmp_path / f"v{objects.GENERATOR_VERSION}" / "seed0"
    assert sorted(p.name for p in seed_dir.iterdir()) == sorted(names)  # no temp folders
    reference = {a.name: a for a in paper_objects}
    for name in names:
        _, mismatch, errors = filecmp.cmpfiles(
            seed_dir / name, _folder(reference[name]), FILES, shallow=False
        )
        assert not mismatch and not errors


def test_a_damaged_cache_entry_is_rebuilt_not_trusted(paper_objects, tmp_path, caplog):
    """A truncated collision mesh, and an entry without digests (an older cache): each
    detected, rebuilt with a warning, byte-identical to a fresh one; a killed writer's
    old temporary folder is removed."""
    names = ["box_01", "sphere_01"]
    first = generate_objects(0, names=names, cache_dir=tmp_path)
    folders = {a.name: _folder(a) for a in first}
    truncated = folders["box_01"] / "collision.obj"
    truncated.write_bytes(truncated.read_bytes()[:100])
    legacy = folders["sphere_01"] / "meta.json"
    meta = json.loads(legacy.read_text())
    del meta["files"]
    legacy.write_text(json.dumps(meta))
    stale = truncated.parent.parent / ".tmp-box_01-k1ll3d"
    stale.mkdir()
    os.utime(stale, (0, 0))
    with caplog.at_level("WARNING", logger="codesign.sim.objects"):
        again = generate_objects(0, names=names, cache_dir=tmp_path)
    assert again == first and not stale.exists()
    assert "box_01 has a damaged collision.obj" in caplog.text
    assert "sphere_01 has no readable digests" in caplog.text
    reference = {a.name: a for a in paper_objects}
    for asset in again:
        _, mismatch, errors = filecmp.cmpfiles(
            _folder(asset), _folder(reference[asset.name]), FILES, shallow=False
        )
        assert not mismatch and not errors, (asset.name, mismatch, errors)


def test_an_entry_being_rebuilt_stays_readable_until_replaced(tmp_path, monkeypatch, caplog):
    """While an entry without digests is rebuilt, a run reading it (a real PyBullet load
    of its URDF, in the middle of the rebuild) still finds the old entry; afterwards the
    new one is in its place, with digests, and no temporary folder is left."""
    (asset,) = generate_objects(0, names=["box_01"], cache_dir=tmp_path)
    folder = _folder(asset)
    meta = json.loads((folder / "meta.json").read_text())
    del meta["files"]
    (folder / "meta.json").write_text(json.dumps(meta))
    loaded = []

    def build_while_a_run_reads(spec):
        client = pb.connect(pb.DIRECT)
        try:
            loaded.append(pb.loadURDF(asset.sim_urdf_path, physicsClientId=client))
        finally:
            pb.disconnect(client)
        return build_shape(spec)

    monkeypatch.setattr(shapes, "build_shape", build_while_a_run_reads)
    with caplog.at_level("WARNING", logger="codesign.sim.objects"):
        (again,) = generate_objects(0, names=["box_01"], cache_dir=tmp_path)
    assert "box_01 has no readable digests" in caplog.text
    assert loaded == [0] and again == asset
    assert objects.entry_problem(folder) is None
    assert [p.name for p in folder.parent.iterdir()] == ["box_01"]


def test_meta_records_what_the_simulator_needs(paper_objects):
    meta = json.loads((_folder(paper_objects[0]) / "meta.json").read_text())
    assert {"complexity", "n_vertices", "convex", "extents", "family", "inertia"} <= set(meta)
    assert all(a.family in a.name for a in paper_objects)


def test_default_cache_dir_follows_the_environment(monkeypatch, tmp_path):
    monkeypatch.setenv("CODESIGN_CACHE", str(tmp_path))
    assert default_cache_dir() == tmp_path / "objects"
    monkeypatch.delenv("CODESIGN_CACHE")
    assert default_cache_dir() == Path.home() / ".cache" / "codesign" / "objects"


def test_bad_arguments_are_refused(tmp_path):
    with pytest.raises(ValueError, match="non-negative"):
        object_specs(-1)
    with pytest.raises(ValueError, match="unknown object"):
        generate_objects(0, names=["teapot_01"], cache_dir=tmp_path)
