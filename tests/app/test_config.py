"""Config composition and validation through Hydra's compose API (no runs)."""

from __future__ import annotations

import itertools
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from codesign.app.config import (
    CONF_DIR,
    EXECUTORS,
    METHODS,
    PROTOCOLS,
    REPO_ROOT,
    TASKSETS,
    ConfigError,
    build_protocol,
    merge_resumed,
    register,
    validate,
)

FINGERS = ("null", "2", "3", "4", "5", "6")


@pytest.fixture(scope="module")
def hydra_ctx():
    register()
    with initialize_config_dir(str(CONF_DIR), version_base="1.3", job_name="test"):
        yield


def _compose(overrides: list[str], hydra: bool = False):
    return compose("config", overrides=overrides, return_hydra_config=hydra)


@pytest.mark.parametrize(("method", "taskset", "executor"),
                         list(itertools.product(METHODS, TASKSETS, EXECUTORS)))
def test_every_combination_composes(hydra_ctx, tmp_path: Path, method: str, taskset: str,
                                    executor: str) -> None:
    for fingers in FINGERS:
        overrides = [f"method={method}", f"taskset={taskset}", f"executor={executor}",
                     f"fingers={fingers}"]
        if taskset == "folder":
            overrides.append(f"taskset.path={tmp_path}")
        cfg = _compose(overrides)
        validate(cfg)
        assert cfg.method.name == method and cfg.taskset.name == taskset
        assert cfg.executor.name == executor
        assert cfg.fingers == (None if fingers == "null" else int(fingers))


def test_defaults_and_hydra_settings(hydra_ctx) -> None:
    cfg = _compose(["method=labo", "fingers=3"], hydra=True)
    assert (cfg.taskset.name, cfg.protocol.name, cfg.executor.name) == ("quick", "fast", "process")
    assert cfg.fingers == 3 and cfg.budget == 40 and cfg.batch == 2 and cfg.resume is None
    assert cfg.hydra.job.name == "codesign"
    assert cfg.hydra.sweep.dir.startswith(str(REPO_ROOT / "multirun") + "/")
    assert cfg.hydra.run.dir.startswith(str(REPO_ROOT / "outputs") + "/")


@pytest.mark.parametrize(("preset", "swept"), [("table1", {"method", "seed"}),
                                               ("fingers", {"fingers", "seed"})])
def test_experiment_presets_sweep(hydra_ctx, preset: str, swept: set[str]) -> None:
    cfg = _compose([f"experiment={preset}", "budget=10", "taskset=smoke"], hydra=True)
    params = cfg.hydra.sweeper.params
    assert set(params) == swept
    assert len(params.seed.split(",")) >= 3
    assert cfg.budget == 10 and cfg.taskset.name == "smoke"
    if preset == "table1":
        assert set(params.method.split(",")) == set(METHODS) and cfg.fingers is None
    else:
        assert params.fingers.split(",") == ["2", "3", "4", "5", "6"] and cfg.method.name == "labo"


@pytest.mark.parametrize("protocol", PROTOCOLS)
def test_every_protocol_builds_with_its_overrides(hydra_ctx, protocol: str) -> None:
    from codesign.sim import get_protocol

    cfg = _compose([f"protocol={protocol}", "+protocol.overrides.solver_iterations=7"])
    validate(cfg)
    assert build_protocol(cfg) == get_protocol(protocol, solver_iterations=7)
    with pytest.raises(ConfigError, match="protocol.overrides"):
        build_protocol(_compose([f"protocol={protocol}", "+protocol.overrides.close_steps=0"]))


@pytest.mark.parametrize(("override", "key"), [("fingers=7", "fingers"), ("budget=-1", "budget"),
                                               ("batch=0", "batch"), ("fingers=1", "fingers"),
                                               ("budget=10001", "budget"), ("batch=257", "batch"),
                                               ("executor.workers=1025", "executor.workers"),
                                               ("executor.workers=0", "executor.workers"),
                                               ("resume=' '", "resume")])
def test_out_of_range_values_are_refused(hydra_ctx, override: str, key: str) -> None:
    with pytest.raises(ConfigError) as err:
        validate(_compose([override]))
    assert err.value.key == key and "\n" not in str(err.value)
    value = override.split("=", 1)[1]
    if key not in ("resume", "fingers"):
        assert f"{value} is not allowed; use an integer " in str(err.value)


def test_folder_needs_an_existing_path(hydra_ctx, tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="taskset.path"):
        validate(_compose(["taskset=folder"]))
    with pytest.raises(ConfigError, match="not a folder"):
        validate(_compose(["taskset=folder", f"taskset.path={tmp_path / 'absent'}"]))


def test_resume_keeps_the_recorded_setup(hydra_ctx) -> None:
    recorded = _compose(["method=bo", "fingers=4", "seed=3", "budget=8"])
    current = _compose(["resume=abc", "executor=process", "resume_finished=true"])
    merged = merge_resumed(current, recorded, ["resume=abc", "executor=process",
                                               "resume_finished=true"])
    assert merged.resume_finished and not merged.resume_changed_code
    assert (merged.method.name, merged.fingers, merged.seed, merged.budget) == ("bo", 4, 3, 8)
    assert merged.executor.name == "process" and merged.resume == "abc"
    explicit = ["method=bo", "resume=abc"]
    same = merge_resumed(_compose(explicit), recorded, explicit)
    assert same.method.name == "bo"
    with pytest.raises(ConfigError, match="fingers=4"):
        merge_resumed(_compose(["fingers=3", "resume=abc"]), recorded, ["fingers=3", "resume=abc"])
    with pytest.raises(ConfigError, match="method"):
        merge_resumed(_compose(["method=labo", "resume=abc"]), recorded, ["method=labo"])
    assert OmegaConf.to_container(merged.method) == OmegaConf.to_container(recorded.method)
