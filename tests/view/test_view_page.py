"""The 3-D view's page and its data: every link of the hand, the poses of each trial
frame by frame, and one file that references nothing outside itself."""

from __future__ import annotations

import base64
import re
from pathlib import Path

import numpy as np
import pytest
import trimesh

from codesign.design import DIM, GRASP_TYPES, decode, reference_theta
from codesign.design.meshes import link_meshes
from codesign.sim import film_grasp, load_taskset
from codesign.view import ViewTrial, film_and_track, page_data
from codesign.view.capture import MAX_EDGE, hand_parts, straight_poses, thinned

from .conftest import CHEAP, page_json


def _int16(text: str) -> np.ndarray:
    return np.frombuffer(base64.b64decode(text), dtype="<i2").astype(float)


def _matrix(pose: np.ndarray) -> np.ndarray:
    """A (7,) pose (position, quaternion x, y, z, w) as a 4x4 matrix."""
    x, y, z, w = pose[3:]
    matrix = trimesh.transformations.quaternion_matrix([w, x, y, z])
    matrix[:3, 3] = pose[:3]
    return matrix


@pytest.mark.parametrize("fingers", [2, 4, 6])
def test_the_page_holds_every_link_of_the_hand(fingers: int) -> None:
    design = decode(np.random.default_rng(fingers).random(DIM), fingers=fingers)
    data = page_data(design, [], "a hand", [])
    names = [m["name"] for m in data["hand"]]
    assert names == list(link_meshes(design))
    assert len(names) == 1 + design.n_segments + design.n_fingers
    poses = _int16(data["straight"]["q"]).reshape(len(names), 7)
    assert np.allclose(poses[:, :3] * data["straight"]["s"], straight_poses(design)[:, :3],
                       atol=1e-3)


def test_display_meshes_have_the_design_meshes_shapes_in_small_faces() -> None:
    design = decode(np.random.default_rng(3).random(DIM), fingers=5)
    exact = link_meshes(design)
    for part in hand_parts(design):
        mesh, pose = exact[part.name]
        lo, hi = part.vertices.min(axis=0), part.vertices.max(axis=0)
        assert np.allclose([lo, hi], mesh.bounds, atol=0.03 * max(mesh.extents)), part.name
        edges = part.vertices[part.faces] - np.roll(part.vertices[part.faces], 1, axis=1)
        assert np.linalg.norm(edges, axis=-1).max() <= MAX_EDGE, part.name
    for (_, pose), row in zip(exact.values(), straight_poses(design), strict=True):
        assert np.allclose(_matrix(row), pose, atol=1e-9)


def test_a_thinned_mesh_keeps_its_shape_with_fewer_faces() -> None:
    mesh = trimesh.creation.icosphere(subdivisions=5, radius=2.0)  # 20480 faces
    thin = thinned(mesh, 1500)
    assert len(thin.faces) <= 1500
    assert np.allclose(thin.bounds, mesh.bounds, atol=0.1)
    assert thinned(thin, 1500) is thin


def test_a_trial_starts_from_the_straight_hand_at_the_palm(
        reference_trials: list[ViewTrial]) -> None:
    straight = straight_poses(decode(reference_theta(), fingers=3))
    for trial in reference_trials:
        first = trial.track.poses[0]
        palm = np.linalg.inv(_matrix(first[0]))
        for row, expected in zip(first[:-1], straight, strict=True):
            assert np.allclose(palm @ _matrix(row), _matrix(expected), atol=1e-6), trial.task


def test_the_view_and_the_film_come_from_one_simulation() -> None:
    design = decode(reference_theta(), fingers=3)
    task = load_taskset("smoke").train[1]
    film, view = film_and_track(design, task, CHEAP, seed=2)
    alone = film_grasp(reference_theta(), task, CHEAP, fingers=3, seed=2)
    assert len(film.frames) == len(alone.frames) == len(view.track.poses)
    assert all(np.array_equal(a, b) for a, b in zip(film.frames, alone.frames, strict=True))
    assert np.array_equal(film.held, alone.held)
    assert 0 < view.track.held < len(view.track.poses)


def test_the_page_has_a_trial_per_grasp_type_frame_by_frame(
        reference_page: Path, reference_trials: list[ViewTrial]) -> None:
    data = page_json(reference_page)
    assert [t["grasp"] for t in data["trials"]] == list(GRASP_TYPES)
    n_parts = len(data["hand"]) + 1
    for encoded, trial in zip(data["trials"], reference_trials, strict=True):
        assert encoded["frames"] == len(trial.track.poses) > 1
        assert encoded["success"] == trial.record.success and encoded["task"] == trial.task
        q = _int16(encoded["poses"]["q"]).reshape(encoded["frames"], n_parts, 7)
        poses = np.stack(trial.track.poses)
        assert np.allclose(q[..., :3] * encoded["poses"]["s"], poses[..., :3],
                           atol=encoded["poses"]["s"])
        assert np.allclose(q[..., 3:] / 32767, poses[..., 3:], atol=1e-4)
        assert 0 < encoded["object"]["faces"] <= 3000


def test_the_page_is_one_file_that_fetches_nothing(reference_page: Path) -> None:
    text = reference_page.read_text()
    assert "http://" not in text and "https://" not in text
    assert not re.search(r"\bsrc\s*=", text), "no external scripts or images"
    assert not re.search(r"<link\b|@import|url\(", text), "no external style sheets"
    assert re.search(r"<script>\s*// The hand viewer", text), "the viewer is inline"
    assert reference_page.stat().st_size < 400_000
