"""Digests of a run's task set and code: a resume refuses changed inputs in one line."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import trimesh
from hydra import compose, initialize_config_dir

from codesign.app import inputs
from codesign.app.config import CONF_DIR, register
from codesign.run.job import start_run
from codesign.sim import load_taskset

from .conftest import Store


def test_a_mesh_added_to_a_folder_task_set_is_named(tmp_path: Path) -> None:
    folder = tmp_path / "meshes"
    folder.mkdir()
    for i, extents in enumerate([(0.3, 0.2, 0.1), (0.2, 0.2, 0.2), (0.1, 0.3, 0.15)]):
        trimesh.creation.box(extents=extents).export(folder / f"box{i}.obj")
    before = inputs.taskset_manifest(load_taskset(str(folder), workers=1))
    assert before == inputs.taskset_manifest(load_taskset(str(folder), workers=1))
    trimesh.creation.icosphere(radius=0.1).export(folder / "ball.obj")
    after = inputs.taskset_manifest(load_taskset(str(folder), workers=1))
    what = inputs.changes(before, after)
    assert what is not None and "added" in what and "/ball" in what
    assert inputs.digest(before) != inputs.digest(after)


def test_changes_name_what_was_added_removed_and_changed() -> None:
    then = {"train/a": "1", "train/b": "2", "test/c": "3"}
    now = {"train/a": "1", "train/b": "9", "test/d": "4"}
    assert inputs.changes(then, now) == "1 added (test/d); 1 removed (test/c); 1 changed (train/b)"
    assert inputs.changes(then, dict(then)) is None
    many = {f"t{i}": "x" for i in range(5)}
    assert inputs.changes({}, many) == "5 added (t0, t1, t2 and 2 more)"


@pytest.fixture(scope="module")
def recorded_run(store: Store) -> tuple[str, dict]:
    """A run as ``python -m codesign`` starts it (smoke, uniform), before any evaluation."""
    register()
    with initialize_config_dir(str(CONF_DIR), version_base="1.3", job_name="test"):
        cfg = compose("config", overrides=["taskset=smoke", "method=uniform", "budget=2",
                                           "executor=serial", "tracking.experiment=inputs",
                                           f"tracking.uri={store.uri}"])
    recorded = inputs.manifests(load_taskset("smoke"))
    run = start_run(cfg, {}, recorded)
    return run.run_id, recorded


@pytest.mark.parametrize("part", ["taskset", "regenerated", "code"])
def test_a_resume_with_changed_inputs_is_refused(store: Store, recorded_run: tuple[str, dict],
                                                 tmp_path: Path, capsys: pytest.CaptureFixture,
                                                 part: str) -> None:
    """The run's inputs.json is made to differ from what the resume finds now."""
    run_id, recorded = recorded_run
    then = json.loads(json.dumps(recorded))
    if part == "taskset":
        gone = sorted(then["taskset"])[0]
        del then["taskset"][gone]  # a task the set has now, not when the run was made
        said = f"taskset: smoke changed since run {run_id} was made: 1 added ({gone}); start"
    elif part == "regenerated":
        other = sorted(then["taskset"])[0]
        then["taskset"][other] = "0" * 64  # an object whose files differ
        said = (f"taskset: smoke changed since run {run_id} was made: 1 changed ({other}); "
                "start a new run for the new tasks")
    else:
        then["code"]["sim/trial.py"] = "0" * 64
        said = (f"resume_changed_code: the code changed since run {run_id} was made (at "
                f"{store.client.get_run(run_id).data.tags['git_commit']}): 1 changed "
                "(sim/trial.py); check out that code, or add resume_changed_code=true")
    path = tmp_path / inputs.ARTIFACT
    path.write_text(json.dumps(then))
    store.client.log_artifact(run_id, str(path))
    try:
        assert store.app(f"resume={run_id}", out=f"inputs-{part}") == 2
    finally:
        path.write_text(json.dumps(recorded))
        store.client.log_artifact(run_id, str(path))
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"codesign: error: {said}")
    assert store.client.get_metric_history(run_id, "train/cost") == [], "nothing evaluated"
