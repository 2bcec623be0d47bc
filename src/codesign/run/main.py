"""The Hydra entry point ``python -m codesign`` and its one-line error reporting."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from hydra.errors import HydraException, MissingConfigException
from hydra.types import RunMode
from omegaconf import DictConfig
from omegaconf.errors import OmegaConfBaseException, ValidationError

from codesign.app.config import CONF_DIR, ConfigError, register, validate
from codesign.app.lease import Stopped
from codesign.app.preflight import preflight

register()

REFUSED_PREFIX = "codesign: error: "  # how a refused job's line starts (the campaign reads it)


class _Refused(BaseException):  # noqa: N818 - carries a job's error past Hydra's job logging
    """A job's ConfigError (exit status 2) or InfrastructureError (exit status 3), raised
    past Hydra (which would log it as a failed job with its traceback)."""

    def __init__(self, error: Exception, status: int) -> None:
        super().__init__(str(error))
        self.error = error
        self.status = status


@hydra.main(version_base="1.3", config_path=str(CONF_DIR), config_name="config")
def main(cfg: DictConfig) -> float:
    """One optimization run (one job of a sweep); returns its best score for sweepers (NaN
    for a job refused in a ``keep_going`` sweep)."""
    hc = HydraConfig.get()
    try:
        validate(cfg)
    except ConfigError as err:
        return _refuse(err, 2, cfg, hc)
    from codesign.app.loop import InfrastructureError
    from codesign.run.job import run_job  # the simulator and torch: only once a job is valid

    tags = {}
    if hc.mode == RunMode.MULTIRUN:
        tags = {"sweep": str(Path(hc.sweep.dir).resolve()), "sweep_job": sweep_job(hc)}
    try:
        return run_job(cfg, Path(hc.runtime.output_dir), explicit=list(hc.overrides.task),
                       extra_tags=tags)
    except ConfigError as err:
        return _refuse(err, 2, cfg, hc)
    except InfrastructureError as err:
        return _refuse(err, 3, cfg, hc)


def sweep_job(hc: DictConfig) -> str:
    """A sweep's job as its folder under the sweep's: its number (``hydra.job.num``) unless
    ``hydra.sweep.subdir`` says otherwise (the campaign runs each job as a one-job sweep
    with its place in the campaign's queue as the folder)."""
    return str(hc.sweep.subdir)


def _refuse(error: Exception, status: int, cfg: DictConfig, hc: DictConfig) -> float:
    """Raise a job's error past Hydra; in a sweep with ``keep_going``, print it as one line
    that names the job instead, and return NaN so that the sweep goes on."""
    if hc.mode != RunMode.MULTIRUN or not cfg.get("keep_going", False):
        raise _Refused(error, status) from error
    job = " ".join(hc.overrides.task)
    print(f"{REFUSED_PREFIX}job {sweep_job(hc)} ({job}): {error}; the sweep goes on",
          file=sys.stderr, flush=True)
    return float("nan")


# What a typed config node allows, for a value that does not convert (OmegaConf's node class).
TYPE_NAMES = {"FloatNode": "a number", "IntegerNode": "an integer", "BooleanNode": "true or false"}


def error_line(err: BaseException) -> str | None:
    """One line saying which key is wrong and what it allows; None for a non-config error."""
    if isinstance(err, ConfigError):
        return str(err)
    if isinstance(err, MissingConfigException) and err.missing_cfg_file and err.options:
        group, _, option = err.missing_cfg_file.rpartition("/")
        return f"{group}={option}: no such option; use one of {', '.join(sorted(err.options))}"
    cause = err.__cause__
    if isinstance(cause, OmegaConfBaseException) and getattr(cause, "full_key", None):
        node = getattr(cause, "child_node", None)
        allowed = TYPE_NAMES.get(type(node).__name__)
        if isinstance(cause, ValidationError) and allowed:
            null = " or null" if node._is_optional() else ""
            return f"{cause.full_key}: {cause.value!r} is not allowed; use {allowed}{null}"
        return f"{cause.full_key}: {str(cause.msg).splitlines()[0]}"
    if isinstance(err, HydraException | OmegaConfBaseException):
        lines = [line.strip() for line in str(err).splitlines() if line.strip()]
        return "; ".join(lines[:2]) if lines else type(err).__name__
    return None


def cli() -> int:
    """Run the app; print configuration errors as one line and return 2 for them; print
    a run stopped by infrastructure errors as one line and return 3; return 128 + the
    signal's number when SIGTERM or SIGINT stopped it."""
    previous = os.environ.get("HYDRA_FULL_ERROR")
    os.environ["HYDRA_FULL_ERROR"] = "1"  # let errors reach us instead of Hydra's report
    # a resume's downloads would draw progress bars around the one-line messages
    os.environ.setdefault("MLFLOW_ENABLE_ARTIFACTS_PROGRESS_BAR", "false")
    try:
        preflight(sys.argv[1:])
        main()
    except Stopped as stop:
        if not stop.reported:
            print(f"codesign: stopped by {stop}", file=sys.stderr)
        return 128 + stop.signum
    except _Refused as refused:
        print(f"{REFUSED_PREFIX}{refused.error}", file=sys.stderr)
        return refused.status
    except Exception as err:
        line = error_line(err)
        if line is None:
            raise
        print(f"{REFUSED_PREFIX}{line}", file=sys.stderr)
        return 2
    finally:
        if previous is None:
            os.environ.pop("HYDRA_FULL_ERROR", None)
        else:
            os.environ["HYDRA_FULL_ERROR"] = previous
    return 0
