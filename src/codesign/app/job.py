"""One job of the app: set up (or reopen) the MLflow run, optimize, evaluate the best
design on the novel objects, leave the artifacts, print the summary.
"""

from __future__ import annotations

import json
import logging
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from omegaconf import DictConfig, OmegaConf

from codesign.app import artifacts
from codesign.app.config import (
    ConfigError,
    build_optimizer,
    build_protocol,
    merge_resumed,
    validate,
)
from codesign.app.ledger import Ledger, Record, class_summary, success_summary
from codesign.app.loop import optimize, restore
from codesign.app.progress import Progress
from codesign.app.tracking import Run, flatten, git_commit, resolve_uri, ui_links
from codesign.design import DIM, GRASP_TYPES, decode
from codesign.sim import (
    Evaluator,
    Protocol,
    TaskSet,
    load_taskset,
    record_grasp,
    render_hand,
)

log = logging.getLogger(__name__)

CONFIG_ARTIFACT = "config.yaml"
RUN_FILE = "run.json"  # in the job's output folder: where its MLflow run lives (for the report)
SUMMARY_FILE = "summary.txt"  # the printed summary, in the job's folder and as an artifact


@dataclass(frozen=True)
class Outcome:
    """What a finished job reports.

    Attributes:
        best: the best training record, None if every design was rejected.
        test_success: the best design's success per grasp type and ``overall`` on novel objects.
        test_by_class: its success per complexity class (low, medium, high) on novel objects.
    """

    best: Record | None
    test_success: dict[str, float]
    test_by_class: dict[str, float] = field(default_factory=dict)


def run_tags(cfg: DictConfig) -> dict[str, str]:
    """The tags that identify a run in the UI and in the report."""
    commit = git_commit()
    fingers = "free" if cfg.fingers is None else str(cfg.fingers)
    return {"method": cfg.method.name, "fingers": fingers, "seed": str(cfg.seed),
            "taskset": cfg.taskset.name, "protocol": cfg.protocol.name,
            "budget": str(cfg.budget), "git_commit": commit,
            "mlflow.source.git.commit": commit.removesuffix("+dirty")}


def run_name(cfg: DictConfig) -> str:
    fingers = "free" if cfg.fingers is None else f"{cfg.fingers}f"
    return f"{cfg.method.name}-{fingers}-s{cfg.seed}"


def _taskset(cfg: DictConfig) -> TaskSet:
    source = cfg.taskset.path if cfg.taskset.name == "folder" else cfg.taskset.name
    try:
        return load_taskset(source, seed=cfg.taskset.seed)
    except (OSError, ValueError) as err:
        raise ConfigError("taskset", str(err)) from err


def resumed_config(cfg: DictConfig, run: Run, explicit: Sequence[str], staging: Path) -> DictConfig:
    """The recorded configuration of the run to resume, with this call's executor and tracking."""
    path = run.download(CONFIG_ARTIFACT, staging)
    if path is None:
        raise ConfigError("resume", f"run {run.run_id} has no {CONFIG_ARTIFACT} to resume from")
    resumed = merge_resumed(cfg, OmegaConf.load(path), list(explicit))
    validate(resumed)
    return resumed


def start_run(cfg: DictConfig, extra_tags: dict[str, str]) -> Run:
    """A new run with its tags, its configuration as params and as ``config.yaml``."""
    run = Run.start(resolve_uri(cfg.tracking.uri), cfg.tracking.experiment, run_name(cfg),
                    {**run_tags(cfg), **extra_tags})
    run.log_text(OmegaConf.to_yaml(cfg), CONFIG_ARTIFACT)
    run.log_params(flatten(OmegaConf.to_container(cfg, resolve=True)))
    return run


def finalize(cfg: DictConfig, run: Run, ledger: Ledger, ts: TaskSet, protocol: Protocol,
             staging: Path, evaluator: Evaluator) -> Outcome:
    """Evaluate the best design on the novel objects; log its metrics and all artifacts."""
    records = ledger.records
    step = len(records)
    plot = artifacts.write_convergence(records, staging / "convergence.png", run_name(cfg))
    run.log_artifact(plot)
    run.log_artifact(artifacts.write_evaluations_csv(
        records, [t.name for t in ts.train], staging / "evaluations.csv"))
    best = ledger.best()
    if best is None:
        log.warning("every design was rejected: no best design to test")
        return Outcome(None, {})
    theta = np.array(best.theta)
    (test,) = evaluator([theta], ts.test)
    test_success = success_summary(test.successes, [t.grasp_type for t in ts.test])
    by_class = class_summary(test.successes, [t.complexity for t in ts.test])
    design = decode(theta, fingers=cfg.fingers)
    rows = [(f"test/success_{k}" if k != "overall" else "test/success", v, step)
            for k, v in test_success.items()]
    rows += [(f"test/success_class_{k}", v, step) for k, v in by_class.items()]
    rows += [("best/score", best.score, step), ("best/evaluation", best.evaluation, step),
             ("best/train_success", best.success["overall"], step),
             ("best/cost", design.cost, step),
             ("best/fingers", design.n_fingers, step), ("best/segments", design.n_segments, step)]
    run.log_metrics(rows)
    run.set_tags({"best_segments": "-".join(map(str, design.segments))})
    meta = {"fingers": design.n_fingers, "segments": list(design.segments),
            "fixed_fingers": cfg.fingers, "test_success": test_success,
            "test_success_by_class": by_class, "run_id": run.run_id}
    out = staging / "best"
    out.mkdir(exist_ok=True)
    (out / "hand.urdf").write_text(design.to_urdf())
    artifacts.write_theta(best, meta, out / "theta.json")
    artifacts.write_png(render_hand(theta, fingers=cfg.fingers), out / "hand.png")
    tasks = {g: next((t for t in (*ts.test, *ts.train) if t.grasp_type == g), None)
             for g in GRASP_TYPES}
    clips = {g: record_grasp(theta, t, protocol, fingers=cfg.fingers, seed=cfg.seed)
             for g, t in tasks.items() if t is not None}
    artifacts.write_grasp_gif(clips, out / "grasps.gif")
    for name in ("theta.json", "hand.urdf", "hand.png", "grasps.gif"):
        run.log_artifact(out / name, "best")
    return Outcome(best, test_success, by_class)


def summary(cfg: DictConfig, run: Run, outcome: Outcome, n_train: int, n_test: int,
            done_here: int, seconds: float) -> str:
    """The lines printed at the end of a run (``done_here`` evaluations took ``seconds``)."""
    fingers = "free" if cfg.fingers is None else cfg.fingers
    lines = [f"codesign: {cfg.method.name}, fingers {fingers}, seed {cfg.seed}, task set "
             f"{cfg.taskset.name} ({n_train} training / {n_test} novel tasks), protocol "
             f"{cfg.protocol.name}",
             f"  evaluations     {cfg.budget} ({done_here} by this call, {seconds / 60:.1f} min)"]
    best = outcome.best
    if best is None:
        lines.append("  best design     none: every design was rejected")
    else:
        design = decode(np.array(best.theta), fingers=cfg.fingers)
        per_type = "  ".join(f"{k} {v:.2f}" for k, v in outcome.test_success.items())
        lines += [f"  best score      {best.score:.4f} (evaluation {best.evaluation}, "
                  f"training success {best.success['overall']:.2f})",
                  f"  novel objects   {per_type} ({n_test} tasks)",
                  "  by complexity   " + "  ".join(f"{k} {v:.2f}"
                                                   for k, v in outcome.test_by_class.items()),
                  f"  cost            {design.cost:.2f} ({design.n_fingers} fingers, segments "
                  f"{'-'.join(map(str, design.segments))})"]
    experiment = run.client.get_experiment(run.experiment_id).name
    table, page = ui_links(run.uri, run.experiment_id, run.run_id)
    how = "" if run.uri.startswith("http") else "make ui, then "
    lines += [f"  MLflow run      {run.run_id} (experiment {experiment!r}, {run.uri})",
              f"  open it         {how}{page}",
              f"  all runs        {table}"]
    return "\n".join(lines)


def run_job(cfg: DictConfig, output_dir: Path, explicit: Sequence[str] = (),
            extra_tags: dict[str, str] | None = None) -> float:
    """Optimize one configuration end to end.

    Args:
        cfg: the composed configuration.
        output_dir: the job's folder (Hydra's output dir): staging files and ``run.json``.
        explicit: the command-line overrides (a resumed run refuses changes to its setup).
        extra_tags: more MLflow tags (the sweep folder).

    Returns:
        The best score, ``-inf`` when every design was rejected.

    Raises:
        ConfigError: a value that is not allowed, before any evaluation or new run.
    """
    validate(cfg)
    staging = output_dir / "run"
    staging.mkdir(parents=True, exist_ok=True)
    run = None
    if cfg.resume is not None:
        try:
            run = Run(resolve_uri(cfg.tracking.uri), cfg.resume)
        except LookupError as err:
            raise ConfigError("resume", str(err)) from err
        cfg = resumed_config(cfg, run, explicit, staging)
    protocol, ts, optimizer = build_protocol(cfg), _taskset(cfg), build_optimizer(cfg, DIM)
    if run is None:
        run = start_run(cfg, extra_tags or {})
    else:
        run.mark_running()
    (output_dir / RUN_FILE).write_text(json.dumps(
        {"run_id": run.run_id, "tracking_uri": run.uri, "experiment_id": run.experiment_id}))
    log.info("MLflow run %s; if stopped, continue it with: python -m codesign resume=%s",
             run.run_id, run.run_id)
    started = time.monotonic()
    evaluator = Evaluator(ts.train, protocol, cfg.executor.name, cfg.executor.workers,
                          seed=cfg.seed, fingers=cfg.fingers, address=cfg.executor.address)
    try:
        ledger = restore(run, optimizer, staging) if cfg.resume else Ledger(staging / "ledger")
        recorded = len(ledger)
        with Progress(cfg.budget, done=len(ledger)) as progress:
            optimize(optimizer, evaluator, ledger, run, cfg.budget, cfg.batch,
                     [t.grasp_type for t in ts.train], progress)
        outcome = finalize(cfg, run, ledger, ts, protocol, staging, evaluator)
    except BaseException as err:
        run.end("KILLED" if isinstance(err, KeyboardInterrupt) else "FAILED")
        raise
    finally:
        evaluator.close()
    text = summary(cfg, run, outcome, len(ts.train), len(ts.test), len(ledger) - recorded,
                   time.monotonic() - started)
    (output_dir / SUMMARY_FILE).write_text(text + "\n")
    run.log_artifact(output_dir / SUMMARY_FILE)
    run.end("FINISHED")
    print(text, flush=True)
    return float("-inf") if outcome.best is None else float(outcome.best.score)
