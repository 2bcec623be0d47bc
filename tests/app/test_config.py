"""Config composition and validation through Hydra's compose API (no runs)."""

from __future__ import annotations

import itertools
import json
import re
from pathlib import Path

import numpy as np
import pytest
from hydra import compose, initialize_config_dir
from omegaconf import MISSING, DictConfig, ListConfig, OmegaConf

from codesign.app.config import (
    CONF_DIR,
    Config,
    ConfigError,
    ExecutorConfig,
    ProtocolConfig,
    TasksetConfig,
    build_optimizer,
    build_protocol,
    build_taskset,
    merge_resumed,
    method_schema,
    names,
    protocol_label,
    register,
    validate,
)
from codesign.app.preflight import sweep_overrides
from codesign.design import reference_theta
from codesign.optim import OPTIMIZERS, PRESETS, config_class
from codesign.project import CHECKOUT, checkout_root, project_root
from codesign.run.job import run_tags
from codesign.sim.executors import EXECUTORS
from codesign.sim.protocol import PROTOCOLS
from codesign.sim.tasksets import TASKSET_NAMES as TASKSETS

METHODS = tuple(PRESETS)  # the method group's options: every named configuration

FINGERS = ("null", "2", "3", "4", "5", "6")


@pytest.fixture(scope="module")
def hydra_ctx():
    register()
    with initialize_config_dir(str(CONF_DIR), version_base="1.3", job_name="test"):
        yield


def _compose(overrides: list[str], hydra: bool = False):
    return compose("config", overrides=overrides, return_hydra_config=hydra)


COMBINATIONS = ([(m, "smoke", "serial") for m in METHODS if m != "labo"]
                + list(itertools.product(["labo"], TASKSETS, EXECUTORS)))


@pytest.mark.parametrize(("method", "taskset", "executor", "fingers"),
                         [(*c, FINGERS[i % len(FINGERS)]) for i, c in enumerate(COMBINATIONS)])
def test_every_combination_composes(hydra_ctx, tmp_path: Path, method: str, taskset: str,
                                    executor: str, fingers: str) -> None:
    """Every method, task set and executor together; ``fingers`` (a plain field, checked
    apart from the groups) takes each of its values on the command line along the way."""
    overrides = [f"method={method}", f"taskset={taskset}", f"executor={executor}",
                 f"fingers={fingers}"]
    if taskset == "folder":
        overrides.append(f"taskset.path={tmp_path}")
    cfg = _compose(overrides)
    validate(cfg)
    assert cfg.method.name == PRESETS[method][0] and cfg.taskset.name == taskset
    assert cfg.method.label == method  # what the tags and the report call it
    assert cfg.executor.name == executor
    assert cfg.fingers == (None if fingers == "null" else int(fingers))


def test_defaults_and_hydra_settings(hydra_ctx) -> None:
    cfg = _compose(["method=labo", "fingers=3"], hydra=True)
    assert (cfg.taskset.name, cfg.protocol.name, cfg.executor.name) == ("quick", "fast", "process")
    assert cfg.fingers == 3 and cfg.budget == 40 and cfg.batch == 2 and cfg.resume is None
    assert cfg.hydra.job.name == "codesign"
    assert cfg.hydra.sweep.dir.startswith(str(project_root() / "multirun") + "/")
    assert cfg.hydra.run.dir.startswith(str(project_root() / "outputs") + "/")


@pytest.mark.parametrize(("preset", "swept"), [("table1", {"method", "seed"}),
                                               ("fingers", {"fingers", "seed"})])
def test_experiment_presets_sweep(hydra_ctx, preset: str, swept: set[str]) -> None:
    cfg = _compose([f"experiment={preset}", "budget=10", "taskset=smoke"], hydra=True)
    params = cfg.hydra.sweeper.params
    assert set(params) == swept
    assert len(params.seed.split(",")) >= 3
    assert cfg.budget == 10 and cfg.taskset.name == "smoke"
    jobs = sweep_overrides(cfg, [f"experiment={preset}"])  # the basic sweeper's order
    seeds = [next(o for o in job if o.startswith("seed=")) for job in jobs]
    assert seeds == sorted(seeds, key=lambda o: int(o.split("=")[1]))  # seed-major
    if preset == "table1":
        assert set(params.method.split(",")) == {"uniform", "cmaes_paper", "bo_paper",
                                                 "labo_paper", "bo", "turbo", "labo", "tpe",
                                                 "ngopt"}
        assert cfg.fingers is None
    else:
        assert params.fingers.split(",") == ["2", "3", "4", "5", "6"] and cfg.method.name == "labo"


@pytest.mark.parametrize("protocol", PROTOCOLS)
def test_every_protocol_builds_with_its_overrides(hydra_ctx, protocol: str) -> None:
    from codesign.sim import get_protocol

    cfg = _compose([f"protocol={protocol}", "+protocol.overrides.solver_iterations=7"])
    validate(cfg)
    assert build_protocol(cfg) == get_protocol(protocol, solver_iterations=7)
    assert protocol_label(cfg.protocol) == f"{protocol}(solver_iterations=7)"
    assert protocol_label(_compose([f"protocol={protocol}"]).protocol) == protocol
    with pytest.raises(ConfigError, match="protocol.overrides"):
        build_protocol(_compose([f"protocol={protocol}", "+protocol.overrides.close_steps=0"]))


@pytest.mark.parametrize(("override", "key"), [("fingers=7", "fingers"), ("budget=-1", "budget"),
                                               ("batch=0", "batch"), ("fingers=1", "fingers"),
                                               ("budget=10001", "budget"), ("batch=257", "batch"),
                                               ("executor.workers=1025", "executor.workers"),
                                               ("executor.workers=0", "executor.workers"),
                                               ("executor.max_infra_retries=-1",
                                                "executor.max_infra_retries"),
                                               ("executor.max_infra_retries=101",
                                                "executor.max_infra_retries"),
                                               ("resume=' '", "resume")])
def test_out_of_range_values_are_refused(hydra_ctx, override: str, key: str) -> None:
    with pytest.raises(ConfigError) as err:
        validate(_compose([override]))
    assert err.value.key == key and "\n" not in str(err.value)
    value = override.split("=", 1)[1]
    if key not in ("resume", "fingers"):
        assert f"{value} is not allowed; use an integer " in str(err.value)


@pytest.mark.parametrize(("overrides", "message"), [
    (["protocol.rescore=slow"], "'slow' is not a protocol; use one of paper, fast, rapid, or "
                                "null (no re-scores)"),
    (["protocol=fast", "protocol.rescore=fast"], "'fast' is the search's own protocol, so a "
                                                 "re-score would repeat each trial"),
    (["protocol.rescore=fast", "protocol.rescore_top=0", "budget=5"],
     "0 is not allowed; use an integer 1..budget (5)")])
def test_a_rescore_protocol_must_be_another_and_its_top_in_range(
        hydra_ctx, overrides: list[str], message: str) -> None:
    with pytest.raises(ConfigError) as err:
        validate(_compose(["protocol=rapid", *overrides]))
    assert err.value.key.startswith("protocol.rescore") and message in str(err.value)


def test_the_protocol_label_names_the_rescores(hydra_ctx) -> None:
    cfg = _compose(["protocol=rapid", "protocol.rescore=fast", "protocol.test=fast"])
    validate(cfg)
    assert protocol_label(cfg.protocol) == "rapid, re-scored fast, tested fast"
    cfg = _compose(["protocol=rapid", "protocol.rescore=fast", "protocol.rescore_top=3"])
    assert protocol_label(cfg.protocol) == "rapid, re-scored fast (top 3)"


def test_an_unknown_best_design_rule_is_refused(hydra_ctx) -> None:
    with pytest.raises(ConfigError) as err:
        validate(_compose(["best_by=best"]))
    assert err.value.key == "best_by"
    assert str(err.value).endswith("'best' is not a rule; use one of score, success")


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
    with pytest.raises(ConfigError, match="best_by=score"):
        merge_resumed(_compose(["best_by=success", "resume=abc"]), recorded, ["best_by=success"])
    assert OmegaConf.to_container(merged.method) == OmegaConf.to_container(recorded.method)


def test_names_come_from_the_registries() -> None:
    assert names("method") == OPTIMIZERS
    assert (names("taskset"), names("protocol"), names("executor")) == (
        tuple(TASKSETS), tuple(PROTOCOLS), tuple(EXECUTORS))
    assert {PRESETS[name][0] for name in PRESETS} == set(OPTIMIZERS)
    shipped = {path.stem for path in (CONF_DIR / "method").glob("*.yaml")}
    assert shipped == set(PRESETS)


@pytest.mark.parametrize("name", list(PRESETS))
def test_shipped_method_yaml_equals_the_library(hydra_ctx, name: str) -> None:
    method, options = PRESETS[name]
    cfg = _compose([f"method={name}", "budget=200"])
    expected = {**config_class(method)().to_dict(), **options}
    assert cfg.method.name == method
    assert run_tags(cfg)["method"] == name and run_tags(cfg)["optimizer"] == method
    assert OmegaConf.to_container(cfg.method.options, resolve=True) == expected
    assert list(cfg.method.start) == []
    assert build_optimizer(cfg, 185).config.to_dict() == expected


@pytest.mark.parametrize(("budget", "batch", "n_init"), [(200, 2, 10), (40, 2, 4), (100, 2, 5),
                                                      (400, 4, 20), (24, 8, 16)])
def test_the_initial_design_is_sized_to_the_budget(hydra_ctx, budget: int, batch: int,
                                                   n_init: int) -> None:
    for name in ("bo", "turbo", "labo", "bo_paper", "labo_paper"):
        cfg = _compose([f"method={name}", f"budget={budget}", f"batch={batch}"])
        assert cfg.method.options.n_init == n_init
        assert build_optimizer(cfg, 185).config.n_init == n_init
    by_hand = _compose(["method=bo", "budget=40", "method.options.n_init=7"])
    assert by_hand.method.options.n_init == 7


@pytest.mark.parametrize(("override", "message"), [
    ("method.options.beta=abc", "could not be converted to Float"),
    ("method.options.nope=1", "Key 'nope' not in"),
    ("method.options.kernel=null", "is not Optional"),
    ("method.options.warm_start=maybe", "is not a valid bool"),
])
def test_method_options_are_type_checked_on_the_command_line(hydra_ctx, override: str,
                                                             message: str) -> None:
    with pytest.raises(Exception, match="method.options") as err:
        _compose(["method=bo", override])
    assert message in str(err.value.__cause__)


def test_refused_values_and_start_designs_name_the_key(hydra_ctx, tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="method.options: BOConfig.kernel must be one of"):
        build_optimizer(_compose(["method=bo", "method.options.kernel=rbf"]), 185)
    with pytest.raises(ConfigError, match="method.start: 'nowhere.json' is neither"):
        validate(_compose(["method=bo", "method.start=[nowhere.json]"]))
    bad = tmp_path / "theta.json"
    bad.write_text('{"theta": [0.5, 0.5]}')
    with pytest.raises(ConfigError, match=r"theta must be 185 numbers in \[0, 1\], got shape"):
        build_optimizer(_compose(["method=bo", f"method.start=[{bad}]"]), 185)
    good = tmp_path / "best.json"
    good.write_text(json.dumps({"score": 1.0, "theta": [0.25] * 185}))
    cfg = _compose(["method=cmaes", f"method.start=[reference,{good}]"])
    validate(cfg)
    optimizer = build_optimizer(cfg, 185)
    X = optimizer.ask(2)
    np.testing.assert_array_equal(X[0], reference_theta())
    np.testing.assert_array_equal(X[1], np.full(185, 0.25))


def test_taskset_world_retunes_the_grasp_tasks(hydra_ctx) -> None:
    """``taskset.world`` sets a world field for every grasp type or for one; an unknown
    field is one line naming the allowed ones."""
    cfg = _compose(["taskset=smoke", "+taskset.world.object_friction=0.5",
                    "+taskset.world.object_mass.pinch=2.0"])
    tasks = {t.grasp_type: t for t in build_taskset(cfg).train}
    assert {t.grasp.object_friction for t in tasks.values()} == {0.5}
    assert tasks["pinch"].grasp.object_mass == 2.0
    assert tasks["power"].grasp.object_mass == build_taskset(_compose(["taskset=smoke"])).train[
        0].grasp.object_mass
    with pytest.raises(ConfigError, match=r"taskset.world: world fields are .*object_scale"):
        build_taskset(_compose(["taskset=smoke", "+taskset.world.gravity=1.0"]))


def test_a_checkout_is_its_own_project_and_an_installed_package_is_not(tmp_path: Path) -> None:
    """``src/codesign`` with ``conf/config.yaml`` beside ``src/`` is a checkout (this one
    too); a package in site-packages, or a checkout without its configs, is installed."""
    assert CHECKOUT == Path(__file__).resolve().parents[2] == project_root()
    assert CONF_DIR == CHECKOUT / "conf"
    package = tmp_path / "src" / "codesign"
    package.mkdir(parents=True)
    assert checkout_root(package) is None
    (tmp_path / "conf").mkdir()
    (tmp_path / "conf" / "config.yaml").write_text("")
    assert checkout_root(package) == tmp_path
    site = tmp_path / "lib" / "site-packages" / "codesign"
    (site / "conf").mkdir(parents=True)
    (site / "conf" / "config.yaml").write_text("")
    assert checkout_root(site) is None


def _stated_twice(stated: dict, defaults: dict, path: str = "") -> list[str]:
    """The keys of ``stated`` (a YAML's values) whose value is the schema's default."""
    twice = []
    for key, value in stated.items():
        where, default = f"{path}{key}", defaults.get(key, MISSING)
        if value and isinstance(value, dict) and isinstance(default, dict):
            twice += _stated_twice(value, default, f"{where}.")
        elif value == default and isinstance(value, bool) == isinstance(default, bool):
            twice.append(where)
    return twice


def _schema(path: Path) -> type:
    """The schema a file of ``conf/`` fills in."""
    group = path.parent.name
    if group == "method":
        return method_schema(path.stem)
    return {"executor": ExecutorConfig, "protocol": ProtocolConfig,
            "taskset": TasksetConfig}.get(group, Config)


@pytest.mark.parametrize("path", sorted(CONF_DIR.rglob("*.yaml")),
                         ids=lambda p: str(p.relative_to(CONF_DIR)))
def test_no_yaml_states_a_default_of_the_schema(path: Path) -> None:
    """The schemas (``codesign.optim.configs`` through ``method_schema``, ``Config`` and its
    parts) hold every default; a YAML names only what differs from them."""
    register()
    stated = OmegaConf.to_container(OmegaConf.load(path))
    stated = {k: v for k, v in stated.items() if k not in ("defaults", "hydra")}
    defaults = OmegaConf.to_container(OmegaConf.structured(_schema(path)))
    assert _stated_twice(stated, defaults) == []


def test_a_paper_preset_names_only_what_differs() -> None:
    """The ``_paper`` presets are overrides of their method's defaults."""
    for name, (method, options) in PRESETS.items():
        defaults = config_class(method)().to_dict()
        assert {k: v for k, v in options.items() if defaults[k] == v} == {}, name


USAGE = CHECKOUT / "docs" / "usage.md"
ROW = re.compile(r"^\| `([\w.]+)` \| `([^`]*)`", re.M)


def test_the_usage_reference_states_the_defaults_that_run(
        hydra_ctx, monkeypatch: pytest.MonkeyPatch) -> None:
    """The default column of docs/usage.md's configuration reference is the composed
    default (a group's: its option's name)."""
    monkeypatch.delenv("CODESIGN_RESULTS", raising=False)
    cfg = _compose([])
    rows = dict(ROW.findall(USAGE.read_text().partition("## Configuration reference")[2]
                            .partition("\n## ")[0]))
    assert {"world", "method", "budget", "executor", "executor.workers"} <= set(rows)
    for key, shown in rows.items():
        value = OmegaConf.select(cfg, key)
        if isinstance(value, DictConfig):
            value = value.get("label", value.name)
        elif isinstance(value, ListConfig):
            value = OmegaConf.to_container(value)
        elif key == "results_dir":
            value = f"<project>/{Path(value).relative_to(project_root())}/"
        assert shown == json.dumps(value).strip('"'), key
