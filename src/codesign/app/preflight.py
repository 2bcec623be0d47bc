"""Checks before Hydra starts any job: every job's configuration, and the MLflow store.

``python -m codesign`` composes the configuration of each job it is about to
run (for a sweep, every combination the basic sweeper will launch) and
validates it, so a bad value fails before any work, with one line; for a
sweep it then creates the MLflow store and experiments once, since parallel
jobs creating a fresh SQLite store race.
"""

from __future__ import annotations

from collections.abc import Sequence

from hydra import compose, initialize_config_dir
from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
from hydra._internal.utils import get_args_parser
from hydra.core.override_parser.overrides_parser import OverridesParser
from omegaconf import DictConfig, OmegaConf

from codesign.app.config import CONF_DIR, build_optimizer, build_protocol, validate
from codesign.app.tracking import ensure_experiment, resolve_uri
from codesign.design import DIM

BASIC_SWEEPER = f"{BasicSweeper.__module__}.{BasicSweeper.__name__}"
_NOT_A_RUN = ("help", "hydra_help", "version", "cfg", "info", "shell_completion",
              "experimental_rerun", "config_path", "config_dir")


def plain_overrides(overrides: Sequence[str]) -> list[str]:
    """``overrides`` less the sweep ones (``a=1,2``): those of a sweep's primary config."""
    return [o.input_line for o in OverridesParser.create().parse_overrides(list(overrides))
            if not o.is_sweep_override()]


def sweep_overrides(primary: DictConfig, overrides: Sequence[str]) -> list[list[str]]:
    """Each job's overrides as the basic sweeper will form them (sweeper params first)."""
    params = primary.hydra.sweeper.get("params") or {}
    arguments = [f"{k}={v}" for k, v in params.items()] + list(overrides)
    parsed = OverridesParser.create().parse_overrides(arguments)
    return [job for batch in BasicSweeper.split_arguments(parsed, None) for job in batch]


def _distinct(jobs: Sequence[DictConfig], key: str) -> list[DictConfig]:
    """One job per distinct value of node ``key`` (building each once is enough to check it)."""
    seen: dict[str, DictConfig] = {}
    for cfg in jobs:
        seen.setdefault(OmegaConf.to_yaml(cfg[key]), cfg)
    return list(seen.values())


def preflight(argv: Sequence[str]) -> None:
    """Validate the jobs that ``argv`` will run; prepare the store for a sweep.

    Does nothing for commands that run no job (``--help``, ``--cfg``, ...) or use
    another config directory.

    Raises:
        ConfigError: a job's value that is not allowed.
        hydra.errors.HydraException: a composition error (unknown option or key, wrong type).
    """
    args, _ = get_args_parser().parse_known_args(list(argv))
    if any(getattr(args, name, None) for name in _NOT_A_RUN):
        return
    overrides = list(args.overrides)
    plain = plain_overrides(overrides)
    name = args.config_name or "config"
    with initialize_config_dir(str(CONF_DIR), version_base="1.3", job_name="preflight"):
        primary = compose(name, overrides=plain if args.multirun else overrides,
                          return_hydra_config=True)
        basic = args.multirun and primary.hydra.sweeper.get("_target_") == BASIC_SWEEPER
        jobs = ([compose(name, overrides=job) for job in sweep_overrides(primary, overrides)]
                if basic else [primary])
    for cfg in jobs:
        validate(cfg)
    for cfg in _distinct(jobs, "protocol"):
        build_protocol(cfg)
    for cfg in _distinct(jobs, "method"):
        build_optimizer(cfg, DIM)
    if not args.multirun:
        return
    for uri, experiment in {(resolve_uri(c.tracking.uri), c.tracking.experiment) for c in jobs}:
        ensure_experiment(uri, experiment)
