"""The configuration schema of ``python -m codesign`` and its validation.

The dataclasses below are stored in Hydra's ConfigStore and listed first in
``conf/config.yaml``, so composition rejects unknown keys and wrong types. The options of
each method are typed by that method's own config dataclass (``codesign.optim.configs``):
``register`` stores one schema per named configuration (``codesign.optim.PRESETS``) in
the ``method_schema`` group, its defaults the library's with the preset's options, which
``conf/method/<name>.yaml`` extends (``- /method_schema/bo_paper@_here_``), so
``method.options.beta=abc`` or an unknown option fails at composition, and a null option
is allowed only where the method allows None. ``validate`` adds what a schema cannot say
(ranges, required paths, known names) and raises ``ConfigError``, which the command line
prints as one line. The known method, task set, protocol and executor names come from
their modules' registries.
"""

from __future__ import annotations

import dataclasses
import json
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from hydra.core.config_store import ConfigStore
from omegaconf import MISSING, DictConfig, ListConfig, OmegaConf

from codesign.app.ledger import PAPER_SELECTION, SELECTIONS
from codesign.optim.configs import initial_design_size
from codesign.optim.presets import PRESETS
from codesign.optim.registry import OPTIMIZERS, config_class, optimizer_class
from codesign.project import CHECKOUT, PACKAGE_DIR, project_root

if TYPE_CHECKING:
    from codesign.optim import Optimizer
    from codesign.optim.start import StartFrom
    from codesign.optim.structured import HandStructure
    from codesign.sim import Protocol, TaskSet

#: The configs: the checkout's ``conf/``, else the copy the wheel carries (``codesign/conf``).
CONF_DIR = (CHECKOUT or PACKAGE_DIR) / "conf"

SCHEMA_NAME = "codesign_schema"
#: The ConfigStore group of the method schemas (``conf/method/*.yaml`` extend them).
SCHEMA_GROUP = "method_schema"

METHODS = OPTIMIZERS
FINGER_RANGE = (2, 6)
#: ``method.start`` entry that stands for ``codesign.design.reference_theta()``.
REFERENCE = "reference"
MAX_BUDGET = 10_000  # evaluations: 50 times the paper's 200
MAX_BATCH = 256  # designs per iteration
MAX_WORKERS = 1024  # evaluation workers (processes or Ray actors)
MAX_INFRA_RETRIES = 100  # resumes that retry a trial with an infrastructure error


class ConfigError(ValueError):
    """A configuration value that is not allowed.

    Attributes:
        key: the dotted config key at fault (``fingers``, ``method.options.lr``).
    """

    def __init__(self, key: str, message: str) -> None:
        super().__init__(f"{key}: {message}")
        self.key = key


def names(kind: str) -> tuple[str, ...]:
    """The known names of one kind, from the registry that defines them.

    Args:
        kind: ``method``, ``taskset``, ``protocol`` or ``executor``. The last three import
            the simulator (PyBullet), so they are read only when asked for.
    """
    if kind == "method":
        return METHODS
    if kind == "taskset":
        from codesign.sim.tasksets import TASKSET_NAMES

        return tuple(TASKSET_NAMES)
    if kind == "protocol":
        from codesign.sim.protocol import PROTOCOLS

        return tuple(PROTOCOLS)
    if kind == "executor":
        from codesign.sim.executors import EXECUTORS

        return tuple(EXECUTORS)
    raise ValueError(f"unknown kind {kind!r}; use method, taskset, protocol or executor")


def options_schema(cls: type, options: dict[str, Any]) -> type:
    """A mutable dataclass with the fields and types of a frozen method config, its
    defaults the config's with ``options`` (Hydra overrides need a mutable node)."""
    hints = typing.get_type_hints(cls)
    defaults = cls(**options).to_dict()
    fields = [(f.name, hints[f.name], field(default=defaults[f.name]))
              for f in dataclasses.fields(cls)]
    return dataclasses.make_dataclass(f"{cls.__name__}Options", fields)


def method_schema(preset: str) -> type:
    """The schema of ``method=<preset>``, a name of ``codesign.optim.PRESETS``: its
    method's name, its ``label`` (the preset's name) and its typed options, their defaults
    the method's with the preset's options; ``start`` is empty (docs/usage.md explains
    each key)."""
    method, options = PRESETS[preset]
    schema = options_schema(config_class(method), options)
    title = "".join(part.capitalize() for part in preset.split("_"))
    return dataclasses.make_dataclass(f"{title}Method", [
        ("name", str, field(default=method)),
        ("label", str, field(default=preset)),
        ("options", schema, field(default_factory=schema)),
        ("start", list[str], field(default_factory=list)),
    ])


@dataclass
class TasksetConfig:
    """The grasp tasks (``taskset.*``; docs/usage.md explains each key)."""

    name: str = MISSING
    path: str | None = None
    seed: int = 0
    world: dict[str, Any] = field(default_factory=dict)


@dataclass
class ProtocolConfig:
    """How grasp trials are simulated (``protocol.*``; docs/usage.md explains each key)."""

    name: str = MISSING
    overrides: dict[str, Any] = field(default_factory=dict)
    test: str | None = None
    rescore: str | None = None
    rescore_top: int = 1


@dataclass
class ExecutorConfig:
    """Where evaluations run (``executor.*``; docs/usage.md explains each key); the defaults
    are those of ``process``, the default executor."""

    name: str = MISSING
    workers: int = 2
    address: str | None = None
    max_trials_per_worker: int = 500
    max_infra_retries: int = 2


@dataclass
class TrackingConfig:
    """MLflow (``tracking.*``; docs/usage.md explains each key; a null ``uri`` is the
    SQLite store ``mlflow.db`` at ``project_root()``)."""

    uri: str | None = None
    experiment: str = "codesign"


@dataclass
class Config:
    """One optimization run: every key's default (the groups' are ``conf/config.yaml``'s
    list); docs/usage.md ("Configuration reference") explains each key."""

    world: str = "v3"
    method: Any = MISSING  # typed by the method's schema (see ``method_schema``)
    taskset: TasksetConfig = MISSING
    protocol: ProtocolConfig = MISSING
    executor: ExecutorConfig = MISSING
    tracking: TrackingConfig = field(default_factory=TrackingConfig)
    fingers: int | None = None
    seed: int = 0
    budget: int = 40
    batch: int = 2
    best_by: str = PAPER_SELECTION
    resume: str | None = None
    resume_finished: bool = False
    resume_changed_code: bool = False
    results_dir: str | None = "${oc.env:CODESIGN_RESULTS,${project_root:}/results}"
    deadline: float | None = None
    keep_going: bool = False


def register() -> None:
    """Store the schemas and register the ``project_root`` and ``initial_design`` resolvers
    (idempotent); ``${initial_design:${budget},${batch}}`` is the GP methods' ``n_init``."""
    store = ConfigStore.instance()
    store.store(name=SCHEMA_NAME, node=Config)
    for preset in PRESETS:
        store.store(group=SCHEMA_GROUP, name=preset, node=method_schema(preset))
    for name in ("project_root", "repo_root"):  # repo_root: in the configs of older records
        OmegaConf.register_new_resolver(name, lambda: str(project_root()), replace=True)
    OmegaConf.register_new_resolver("initial_design", initial_design_size, replace=True)
    OmegaConf.register_new_resolver("in_world", experiment_in_world, replace=True)


def experiment_in_world(name: str, *, _root_: DictConfig) -> str:
    """``${in_world:table1}``: an experiment's name in the configuration's world, ``table1``
    in the legacy world (whose records hold that name), ``table1-v3`` in world v3."""
    from codesign.sim.grasps import LEGACY_WORLD

    world = _root_.get("world") or LEGACY_WORLD
    return name if world == LEGACY_WORLD else f"{name}-{world}"


SQLITE_PREFIX = "sqlite:///"


def _require(cond: bool, key: str, message: str) -> None:
    if not cond:
        raise ConfigError(key, message)


def unknown_key(node: DictConfig, path: str = "") -> ConfigError | None:
    """The first key under ``node`` that its schema does not have (Hydra's ``+key=value``
    adds one past the schema), as the error to raise; None when there is none. Nodes typed
    as free dicts (``protocol.overrides``, ``taskset.world``) take any key; Hydra's own
    ``hydra`` node is Hydra's to check."""
    kind = OmegaConf.get_type(node)
    fields = {f.name for f in dataclasses.fields(kind)} if dataclasses.is_dataclass(kind) \
        else None
    for key in node:
        if not path and key == "hydra":
            continue
        where = f"{path}.{key}" if path else str(key)
        if fields is not None and key not in fields:
            return ConfigError(where, "no such key; use one of " + ", ".join(sorted(fields)))
        child = node._get_node(key)
        if isinstance(child, DictConfig):
            found = unknown_key(child, where)
            if found is not None:
                return found
    return None


def validate(cfg: DictConfig) -> None:
    """Check what the schema cannot: keys added past it, ranges, names and the ``folder``
    task set's path.

    Args:
        cfg: the composed configuration (a ``Config``).

    Raises:
        ConfigError: naming the first key at fault and what it allows.
    """
    unknown = unknown_key(cfg)
    if unknown is not None:
        raise unknown
    lo, hi = FINGER_RANGE
    fingers = cfg.fingers
    _require(fingers is None or lo <= fingers <= hi, "fingers",
             f"{fingers} is not allowed; use null (free) or an integer {lo}..{hi}")
    _require(1 <= cfg.budget <= MAX_BUDGET, "budget",
             f"{cfg.budget} is not allowed; use an integer 1..{MAX_BUDGET}")
    _require(1 <= cfg.batch <= MAX_BATCH, "batch",
             f"{cfg.batch} is not allowed; use an integer 1..{MAX_BATCH}")
    _require(cfg.seed >= 0, "seed", f"{cfg.seed} is not allowed; use an integer >= 0")
    _require(cfg.best_by in SELECTIONS, "best_by",
             f"{cfg.best_by!r} is not a rule; use one of {', '.join(SELECTIONS)}")
    _require(cfg.method.name in METHODS, "method.name",
             f"{cfg.method.name!r} is not a method; use one of {', '.join(METHODS)}")
    for entry in cfg.method.get("start", []):
        _require(entry == REFERENCE or Path(entry).expanduser().is_file(), "method.start",
                 f"{entry!r} is neither {REFERENCE!r} nor a theta JSON file")
    from codesign.sim.grasps import WORLDS  # imports PyBullet

    _require(cfg.world in WORLDS, "world",
             f"{cfg.world!r} is not a world; use one of {', '.join(WORLDS)}")
    tasksets, protocols, executors = names("taskset"), names("protocol"), names("executor")
    _require(cfg.taskset.name in tasksets, "taskset.name",
             f"{cfg.taskset.name!r} is not a task set; use one of {', '.join(tasksets)}")
    if cfg.taskset.name == "folder":
        path = cfg.taskset.path
        _require(path is not None, "taskset.path",
                 "taskset=folder needs taskset.path=/path/to/folder")
        _require(Path(path).expanduser().is_dir(), "taskset.path", f"{path} is not a folder")
    _require(cfg.protocol.name in protocols, "protocol.name",
             f"{cfg.protocol.name!r} is not a protocol; use one of {', '.join(protocols)}")
    test = cfg.protocol.get("test")
    _require(test is None or test in protocols, "protocol.test",
             f"{test!r} is not a protocol; use one of {', '.join(protocols)}, or null (the "
             "run's own)")
    rescore = cfg.protocol.get("rescore")
    _require(rescore is None or rescore in protocols, "protocol.rescore",
             f"{rescore!r} is not a protocol; use one of {', '.join(protocols)}, or null (no "
             "re-scores)")
    _require(rescore is None or rescore != cfg.protocol.name or bool(cfg.protocol.overrides),
             "protocol.rescore", f"{rescore!r} is the search's own protocol, so a re-score "
             "would repeat each trial; name another protocol, or null")
    top = cfg.protocol.get("rescore_top", 1)
    _require(1 <= top <= cfg.budget, "protocol.rescore_top",
             f"{top} is not allowed; use an integer 1..budget ({cfg.budget})")
    _require(cfg.executor.name in executors, "executor.name",
             f"{cfg.executor.name!r} is not an executor; use one of {', '.join(executors)}")
    _require(1 <= cfg.executor.workers <= MAX_WORKERS, "executor.workers",
             f"{cfg.executor.workers} is not allowed; use an integer 1..{MAX_WORKERS}")
    _require(cfg.executor.max_trials_per_worker >= 0, "executor.max_trials_per_worker",
             f"{cfg.executor.max_trials_per_worker} is not allowed; use an integer >= 0 "
             "(0: never replace a worker)")
    _require(0 <= cfg.executor.max_infra_retries <= MAX_INFRA_RETRIES,
             "executor.max_infra_retries",
             f"{cfg.executor.max_infra_retries} is not allowed; use an integer "
             f"0..{MAX_INFRA_RETRIES} (0: score an infrastructure error as a failed trial "
             "at once)")
    _require(cfg.resume is None or bool(str(cfg.resume).strip()), "resume",
             "must be an MLflow run id, a run record's folder, auto, or null for a new run")
    _require(bool(cfg.tracking.experiment), "tracking.experiment", "must not be empty")
    uri = cfg.tracking.uri
    if uri and str(uri).startswith(SQLITE_PREFIX):
        db = Path(str(uri).removeprefix(SQLITE_PREFIX)).expanduser()
        blocked = next((p for p in reversed(db.parents) if p.exists() and not p.is_dir()), None)
        _require(blocked is None, "tracking.uri",
                 f"{uri!r}: {blocked} is a file, so the store cannot be made under it; use "
                 "sqlite:////<folder>/<name>.db with a folder that is one or can be made")
        _require(not db.is_dir(), "tracking.uri",
                 f"{uri!r}: {db} is a folder; name the SQLite file, e.g. {db / 'mlflow.db'}")


def protocol_label(protocol: Any) -> str:
    """The protocol as runs are grouped and shown: its name, with its field overrides when
    it has any (``fast`` or ``fast(solver_iterations=100)``) and the protocol of the novel
    objects when it is another (``rapid, tested fast``), and the reference protocol of its
    re-scores (``rapid, re-scored fast, tested fast``), so that runs of different physics
    never share a table cell; ``protocol`` is ``cfg.protocol`` or its resolved dict."""
    overrides = protocol["overrides"] or {}
    label = str(protocol["name"])
    if overrides:
        label += f"({','.join(f'{k}={overrides[k]}' for k in sorted(overrides))})"
    rescore, top = protocol.get("rescore"), protocol.get("rescore_top", 1)
    if rescore is not None:
        label += f", re-scored {rescore}" + (f" (top {top})" if top != 1 else "")
    test = protocol.get("test")
    return label if test is None else f"{label}, tested {test}"


def build_protocol(cfg: DictConfig) -> Protocol:
    """The trial protocol ``cfg.protocol`` names, with its field overrides.

    Raises:
        ConfigError: an unknown field or a value the protocol refuses.
    """
    from codesign.sim import get_protocol  # imports PyBullet

    try:
        return get_protocol(cfg.protocol.name, **OmegaConf.to_container(cfg.protocol.overrides))
    except (TypeError, ValueError) as err:
        raise ConfigError("protocol.overrides", str(err)) from err


def build_test_protocol(cfg: DictConfig) -> Protocol | None:
    """The protocol of the final evaluation on the novel objects, ``cfg.protocol.test``
    by name; None when that is null (the run's own protocol)."""
    if cfg.protocol.get("test") is None:
        return None
    from codesign.sim import get_protocol  # imports PyBullet

    return get_protocol(cfg.protocol.test)


def build_rescore_protocol(cfg: DictConfig) -> Protocol | None:
    """The reference protocol of the re-scores, ``cfg.protocol.rescore`` by name; None
    when that is null (no re-scores)."""
    if cfg.protocol.get("rescore") is None:
        return None
    from codesign.sim import get_protocol  # imports PyBullet

    return get_protocol(cfg.protocol.rescore)


def with_world(cfg: DictConfig) -> DictConfig:
    """``cfg`` naming its world: a configuration that names none was made before worlds had
    versions, in ``codesign.sim.grasps.LEGACY_WORLD`` (a recorded run's config)."""
    from codesign.sim.grasps import LEGACY_WORLD

    if cfg.get("world") is not None:
        return cfg
    named = OmegaConf.merge(cfg, {"world": LEGACY_WORLD})
    assert isinstance(named, DictConfig)
    return named


def build_taskset(cfg: DictConfig) -> TaskSet:
    """The task set ``cfg.taskset`` names (a name, or ``folder`` with ``path``) in the world
    ``cfg.world`` names (see ``with_world``), retuned by ``cfg.taskset.world``.

    Raises:
        ConfigError: an unknown set, a folder without usable objects, a bad world field.
    """
    from codesign.sim import load_taskset, retuned_taskset  # imports PyBullet

    source = cfg.taskset.path if cfg.taskset.name == "folder" else cfg.taskset.name
    try:
        taskset = load_taskset(source, seed=cfg.taskset.seed, world=with_world(cfg).world)
    except (OSError, ValueError) as err:
        raise ConfigError("taskset", str(err)) from err
    world = OmegaConf.to_container(cfg.taskset.world)
    try:
        return retuned_taskset(taskset, world) if world else taskset
    except (TypeError, ValueError) as err:
        raise ConfigError("taskset.world", str(err)) from err


def start_designs(entries: list[str] | ListConfig, dim: int) -> np.ndarray:
    """The designs ``method.start`` names, shape (m, dim).

    Args:
        entries: ``reference`` and/or paths of theta JSON files (``{"theta": [...]}``, as a
            run's ``best/theta.json``, or a plain list of numbers).
        dim: Dimension of the design space.

    Raises:
        ConfigError: for an unreadable file or a theta that is not ``dim`` numbers in [0, 1].
    """
    from codesign.design import reference_theta

    rows = []
    for entry in entries:
        if entry == REFERENCE:
            rows.append(np.asarray(reference_theta(), dtype=float))
            continue
        try:
            data = json.loads(Path(entry).expanduser().read_text())
            theta = np.asarray(data["theta"] if isinstance(data, dict) else data, dtype=float)
        except (OSError, ValueError, KeyError, TypeError) as err:
            raise ConfigError("method.start", f"{entry}: not a theta JSON file ({err})") from err
        if theta.shape != (dim,) or not np.isfinite(theta).all() or not (
                (theta >= 0).all() and (theta <= 1).all()):
            raise ConfigError("method.start", f"{entry}: theta must be {dim} numbers in [0, 1], "
                                              f"got shape {theta.shape}")
        rows.append(theta)
    return np.stack(rows)


def hand_structure(cfg: DictConfig) -> HandStructure:
    """What a structure-aware method (``structured``) knows of the run's problem: the
    grasp type of each training task, the fixed finger count and the cost's weight."""
    from codesign.optim.structured import HandStructure
    from codesign.sim.evaluator import COST_WEIGHT

    task_types = [task.grasp_type for task in build_taskset(cfg).train]
    return HandStructure(task_types, cfg.fingers, COST_WEIGHT)


def build_optimizer(cfg: DictConfig, dim: int) -> Optimizer | StartFrom:
    """The optimizer ``cfg.method`` describes, seeded with ``cfg.seed``, started from
    ``cfg.method.start`` if that names designs; a structure-aware method also gets the
    run's ``hand_structure``.

    Raises:
        ConfigError: an unknown option, a value the method refuses or a bad start design.
    """
    from codesign.optim import make_optimizer  # imports torch
    from codesign.optim.start import StartFrom

    options = OmegaConf.to_container(cfg.method.options, resolve=True)
    try:
        if optimizer_class(cfg.method.name).uses_structure:
            options["structure"] = hand_structure(cfg)
        optimizer = make_optimizer(cfg.method.name, dim, cfg.seed, **options)
    except (TypeError, ValueError) as err:
        raise ConfigError("method.options", str(err)) from err
    start = cfg.method.get("start", [])
    return StartFrom(optimizer, start_designs(start, dim)) if start else optimizer


LOCKED_KEYS = ("world", "method", "taskset", "protocol", "fingers", "seed", "budget", "batch",
               "best_by")
RUNTIME_KEYS = ("executor", "tracking", "resume", "resume_finished", "resume_changed_code",
                "results_dir", "deadline", "keep_going")  # where and how a run runs, not what


def override_key(override: str) -> str:
    """The key of a command-line override: ``+method.options.x=1`` -> ``method.options.x``."""
    return override.lstrip("+~").split("=", 1)[0]


def merge_resumed(current: DictConfig, recorded: DictConfig, explicit: list[str]) -> DictConfig:
    """The configuration of a resumed run: the recorded one, with this call's executor,
    tracking, records folder and deadline.

    Args:
        current: the configuration composed for this call.
        recorded: the run's ``config.yaml`` artifact.
        explicit: this call's command-line overrides.

    Raises:
        ConfigError: an explicit override changes what the run was made with.
    """
    recorded = OmegaConf.merge(OmegaConf.structured(Config), with_world(recorded))
    for key in map(override_key, explicit):
        if key.split(".")[0] not in LOCKED_KEYS:
            continue
        now, then = OmegaConf.select(current, key), OmegaConf.select(recorded, key)
        plain = [OmegaConf.to_container(v) if isinstance(v, DictConfig) else v for v in (now, then)]
        if plain[0] != plain[1]:
            shown = then.get("name", then) if isinstance(then, DictConfig) else then
            raise ConfigError(key, f"the run {current.resume} was made with {key}={shown}; "
                                   "drop the override or start a new run")
    merged = OmegaConf.merge(recorded, {key: current[key] for key in RUNTIME_KEYS})
    assert isinstance(merged, DictConfig)
    return merged
