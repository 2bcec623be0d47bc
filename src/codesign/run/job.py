"""One job of the app: set up (or reopen) the MLflow run, optimize, evaluate the best
design on the novel objects, leave the artifacts, print the summary.
"""

from __future__ import annotations

import contextlib
import json
import logging
import sys
import time
import uuid
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from omegaconf import DictConfig, OmegaConf

from codesign.app import artifacts, inputs, machine
from codesign.app import state as state_file
from codesign.app.config import (
    ConfigError,
    build_optimizer,
    build_protocol,
    build_rescore_protocol,
    build_taskset,
    build_test_protocol,
    merge_resumed,
    protocol_label,
    validate,
)
from codesign.app.lease import HEARTBEAT_TAG, OWNER_TAG, Lease, RunHeld, Stopped, StopSignals
from codesign.app.ledger import (
    PAPER_SELECTION,
    Ledger,
    Record,
    class_summary,
    novel_outcome,
    success_summary,
)
from codesign.app.loop import (
    ATTEMPTS_ARTIFACT,
    REFUSED_STATE,
    InfraRetries,
    Optimizer,
    Rescorer,
    executor_lost_stops,
    optimize,
    restore,
)
from codesign.app.progress import Progress
from codesign.app.tracking import Run, flatten, git_commit, resolve_uri, ui_links
from codesign.cache import write_atomic
from codesign.design import DIM, Design, decode
from codesign.design.source import LAYOUT_VERSION, design_fields
from codesign.project import CHECKOUT
from codesign.results.describe import NOTE_TAG, description, of_record
from codesign.results.record import (
    DIGEST_TAG,
    RECORD_TAG,
    RecordError,
    RunRecord,
    config_digest,
    is_record,
    lineage_digest,
    matching,
    shorter,
)
from codesign.results.record import read as read_record
from codesign.results.store import CONFIG_ARTIFACT, best_files, final_rows, sync, test_metric
from codesign.sim import Evaluator, Protocol, TaskSet, picture_tasks
from codesign.view import film_and_track, write_view

log = logging.getLogger(__name__)

AUTO = "auto"  # resume=auto: this configuration's record, if results_dir holds one
RUNS_DIR = "runs"  # in the job's output folder: one folder per MLflow run id
RUN_FILE = "run.json"  # in the run's folder: where its MLflow run lives (for the report)
VIEW_FILE = "view.html"  # the 3-D view of the best design, under best/
SUMMARY_FILE = "summary.txt"  # the printed summary, in the run's folder and as an artifact
TEST_INFRA_METRIC = "test/infra_errors"  # the novel-object evaluation's infrastructure errors
ATTEMPTS_KEY = "infra_attempts"  # in a run record's record.json: InfraRetries.attempts
EXTENDS_TAG = "extends_record"  # a run that continues a shorter one: its record id, evaluations


@dataclass(frozen=True)
class Outcome:
    """What a finished job reports.

    Attributes:
        best: the best training record, None if every design was rejected.
        test_success: the best design's success per grasp type and ``overall`` on novel objects.
        test_by_class: its success per complexity class (low, medium, high) on novel objects.
        final: what a run record keeps of it (``codesign.results.record``); its
            ``test_tasks`` (0/1 per novel task) is None when reused from logged metrics.
    """

    best: Record | None
    test_success: dict[str, float]
    test_by_class: dict[str, float] = field(default_factory=dict)
    final: dict | None = None


class PastDeadline(Exception):  # noqa: N818 - a clean stop, not an error
    """The run's ``deadline`` passed; it stops at a batch boundary."""


def run_tags(cfg: DictConfig) -> dict[str, str]:
    """The tags that identify a run in the UI and in the report."""
    commit = git_commit()
    fingers = "free" if cfg.fingers is None else str(cfg.fingers)
    return {"method": cfg.method.label, "optimizer": cfg.method.name, "fingers": fingers,
            "seed": str(cfg.seed), "world": cfg.world, "taskset": cfg.taskset.name,
            "protocol": protocol_label(cfg.protocol), "budget": str(cfg.budget),
            "best_by": cfg.best_by, "git_commit": commit,
            "mlflow.source.git.commit": commit.removesuffix("+dirty"),
            DIGEST_TAG: config_digest(OmegaConf.to_container(cfg, resolve=True))}


def run_name(cfg: DictConfig) -> str:
    """``turbo-free-s0``; ``turbo-free-s0-rescored-fast`` for a run with re-scores."""
    fingers = "free" if cfg.fingers is None else f"{cfg.fingers}f"
    rescore = cfg.protocol.get("rescore")
    return f"{cfg.method.label}-{fingers}-s{cfg.seed}" + (f"-rescored-{rescore}" if rescore else "")


def resumed_config(cfg: DictConfig, run: Run, explicit: Sequence[str], staging: Path) -> DictConfig:
    """The recorded configuration of the run to resume, with this call's executor and tracking."""
    path = run.download(CONFIG_ARTIFACT, staging)
    if path is None:
        raise ConfigError("resume", f"run {run.run_id} has no {CONFIG_ARTIFACT} to resume from")
    resumed = merge_resumed(cfg, OmegaConf.load(path), list(explicit))
    validate(resumed)
    return resumed


def run_folder(output_dir: Path, run_id: str) -> Path:
    """The run's own local folder (staging, ``run.json``, summary) in the job's folder;
    two runs sharing a job folder (started in the same second) never share files."""
    folder = output_dir / RUNS_DIR / run_id
    folder.mkdir(parents=True, exist_ok=True)
    return folder


def start_run(cfg: DictConfig, extra_tags: dict[str, str],
              recorded: dict[str, dict[str, str]]) -> Run:
    """A new run with its tags, its configuration as params and as ``config.yaml``, and the
    digests of its inputs (``inputs.json``)."""
    run = Run.start(resolve_uri(cfg.tracking.uri), cfg.tracking.experiment, run_name(cfg),
                    {**run_tags(cfg), **inputs.tags(recorded), **extra_tags})
    run.log_text(OmegaConf.to_yaml(cfg), CONFIG_ARTIFACT)
    run.log_text(json.dumps(recorded, indent=0, sort_keys=True), inputs.ARTIFACT)
    run.log_params(flatten(OmegaConf.to_container(cfg, resolve=True)))
    run.set_tags({RECORD_TAG: run.run_id})
    return run


def check_inputs(cfg: DictConfig, run: Run, now: dict[str, dict[str, str]], folder: Path) -> None:
    """Refuse to resume a run whose task set (or, unless allowed, code) has changed.

    Raises:
        ConfigError: one line naming what changed.
    """
    path = run.download(inputs.ARTIFACT, folder)
    if path is None:
        log.warning("run %s recorded no %s (made before it was recorded): its task set and "
                    "code cannot be checked", run.run_id, inputs.ARTIFACT)
        return
    try:
        then = json.loads(path.read_text())
        then_tasks, then_code = dict(then["taskset"]), dict(then["code"])
    except (ValueError, KeyError, TypeError) as err:
        raise ConfigError("resume", f"run {run.run_id} has a broken {inputs.ARTIFACT} "
                                    f"({err}); start a new run") from err
    what = inputs.changes(then_tasks, now["taskset"])
    if what:
        raise ConfigError("taskset", f"{cfg.taskset.name} changed since run {run.run_id} was "
                                     f"made: {what}; start a new run for the new tasks")
    what = inputs.changes(then_code, now["code"])
    if what and not cfg.resume_changed_code:
        commit = run.tags.get("git_commit", "unknown")
        raise ConfigError("resume_changed_code",
                          f"the code changed since run {run.run_id} was made (at {commit}): "
                          f"{what}; check out that code, or add resume_changed_code=true")
    if what:
        log.warning("resuming run %s with changed code: %s", run.run_id, what)
        run.set_tags({"resumed_with_code": run_tags(cfg)["git_commit"]})


def finalize(cfg: DictConfig, run: Run, ledger: Ledger, ts: TaskSet, protocol: Protocol,
             staging: Path, evaluator: Evaluator, retries: InfraRetries) -> Outcome:
    """Evaluate the best design on the novel objects with ``evaluator`` (its protocol is
    ``protocol.test``'s); log its metrics and all artifacts (the films under ``protocol``).

    Its infrastructure errors stop the run as a batch's do (``retries``).

    Run again on a resume (a kill during it, or ``resume_finished=true``), it reuses the
    novel-object results already logged and logs no metric twice.
    """
    records = ledger.records
    step = len(records)
    plot = artifacts.write_convergence(records, staging / "convergence.png", run_name(cfg))
    run.log_artifact(plot)
    run.log_artifact(artifacts.write_evaluations_csv(
        records, [t.name for t in ts.train], staging / "evaluations.csv"))
    best = ledger.best(cfg.best_by)
    if best is None:
        log.warning("every design was rejected: no best design to test")
        return Outcome(None, {})
    theta = np.array(best.theta)
    test_types = [t.grasp_type for t in ts.test]
    test_classes = [t.complexity for t in ts.test]
    zeros = np.zeros(len(ts.test))
    names = {k: test_metric(k) for k in success_summary(zeros, test_types)}
    class_names = {k: f"test/success_class_{k}" for k in class_summary(zeros, test_classes)}
    logged = {key: run.metric_at(key, step) for key in [*names.values(), *class_names.values()]}
    test_tasks = None
    if all(v is not None for v in logged.values()):  # a resume after the final evaluation
        test_success = {k: float(logged[key]) for k, key in names.items()}
        by_class = {k: float(logged[key]) for k, key in class_names.items()}
    else:
        what = "the best design's novel-object evaluation"
        with executor_lost_stops(run, what):
            (test,) = evaluator([theta], ts.test)
        scored = retries.screen(run, [test], TEST_INFRA_METRIC, step, what)
        if scored:
            run.log_metrics([(TEST_INFRA_METRIC, float(scored), step)])
        outcome = novel_outcome(test.successes, ts.test)
        test_success, by_class, test_tasks = (outcome[k] for k in
                                              ("test_success", "test_by_class", "test_tasks"))
    design = decode(theta, fingers=cfg.fingers)
    shown = best.as_rescored()
    final = {"evaluation": best.evaluation, "score": shown.score,
             "train_success": shown.success["overall"], "cost": design.cost,
             "fingers": design.n_fingers, "segments": list(design.segments),
             "n_segments": design.n_segments, "layout_version": LAYOUT_VERSION,
             "theta": list(best.theta),
             "test_success": test_success, "test_by_class": by_class, "test_tasks": test_tasks}
    if best.rescore is not None:  # score and train_success are the reference protocol's
        final |= {"rescore_protocol": best.rescore.protocol, "search_score": best.score,
                  "search_success": best.success["overall"]}
    run.log_metrics([row for row in final_rows(final, step) if run.metric_at(row[0], step) is None])
    run.set_tags({"best_segments": "-".join(map(str, design.segments))})
    meta = {**design_fields(theta, cfg.fingers), "test_success": test_success,
            "test_success_by_class": by_class, "run_id": run.run_id}
    out = staging / "best"
    for path in [*best_files(best, cfg.fingers, meta, out),
                 *film_files(cfg, design, ts, protocol, out)]:
        run.log_artifact(path, "best")
    return Outcome(best, test_success, by_class, final)


def film_files(cfg: DictConfig, design: Design, ts: TaskSet, protocol: Protocol,
               out: Path) -> list[Path]:
    """One trial of ``design`` per grasp type of ``ts`` (``picture_tasks``) under
    ``protocol``, as ``grasps.gif``, ``held_<type>.png`` and the 3-D view ``view.html``
    in ``out``, all from the same simulations."""
    filmed = {g: film_and_track(design, t, protocol, seed=cfg.seed)
              for g, t in picture_tasks(ts).items()}
    films = {g: film for g, (film, _) in filmed.items()}
    title = f"{run_name(cfg)}: {design.n_fingers} fingers, segments " \
            f"{'-'.join(map(str, design.segments))}"
    about = [f"best design of {cfg.method.label}, seed {cfg.seed}, task set {cfg.taskset.name}",
             *design.summary().splitlines(),
             f"trials: world {cfg.world}, search protocol {protocol_label(cfg.protocol)}, "
             f"seed {cfg.seed}"]
    return [artifacts.write_grasp_gif({g: f.frames for g, f in films.items()},
                                      out / "grasps.gif"),
            *artifacts.write_held({g: f.held for g, f in films.items()}, out),
            write_view(design, [view for _, view in filmed.values()], out / VIEW_FILE,
                       title, about)]


def summary(cfg: DictConfig, run: Run, outcome: Outcome, n_train: int, n_test: int,
            done_here: int, seconds: float) -> str:
    """The lines printed at the end of a run (``done_here`` evaluations took ``seconds``)."""
    fingers = "free" if cfg.fingers is None else cfg.fingers
    lines = [f"codesign: {cfg.method.label}, fingers {fingers}, seed {cfg.seed}, task set "
             f"{cfg.taskset.name} ({n_train} training / {n_test} novel tasks), protocol "
             f"{protocol_label(cfg.protocol)}",
             f"  evaluations     {cfg.budget} ({done_here} by this call, {seconds / 60:.1f} min)"]
    best = outcome.best
    if best is None:
        lines.append("  best design     none: every design was rejected")
    else:
        design = decode(np.array(best.theta), fingers=cfg.fingers)
        per_type = "  ".join(f"{k} {v:.2f}" for k, v in outcome.test_success.items())
        chosen = "" if cfg.best_by == PAPER_SELECTION else f", chosen by {cfg.best_by}"
        shown = best.as_rescored()
        if best.rescore is not None:
            chosen += (f"; re-scored under {best.rescore.protocol}, {cfg.protocol.name} gave "
                       f"{best.score:.4f} and {best.success['overall']:.2f}")
        lines += [f"  best score      {shown.score:.4f} (evaluation {best.evaluation}, "
                  f"training success {shown.success['overall']:.2f}{chosen})",
                  f"  novel objects   {per_type} ({n_test} tasks)",
                  "  by complexity   " + "  ".join(f"{k} {v:.2f}"
                                                   for k, v in outcome.test_by_class.items()),
                  f"  cost            {design.cost:.2f} ({design.n_fingers} fingers, segments "
                  f"{'-'.join(map(str, design.segments))})"]
    experiment = run.client.get_experiment(run.experiment_id).name
    table, page = ui_links(run.uri, run.experiment_id, run.run_id)
    serve = "make ui" if CHECKOUT else "python -m codesign.tracking ui"  # installed: no Makefile
    how = "" if run.uri.startswith("http") else f"{serve}, then "
    lines += [f"  MLflow run      {run.run_id} (experiment {experiment!r}, {run.uri})",
              f"  open it         {how}{page}",
              f"  all runs        {table}"]
    return "\n".join(lines)


def _save_final(kept: RunRecord, outcome: Outcome, text: str) -> None:
    """Mark the record FINISHED with the final evaluation (its per-task results kept from
    an earlier call when this one reused the logged metrics)."""
    final = outcome.final
    if final is not None and final["test_tasks"] is None and kept.meta.get("final"):
        final = {**final, "test_tasks": kept.meta["final"].get("test_tasks")}
    kept.save(status="FINISHED", stopped=None, final=final, summary=text)


def _reopen(cfg: DictConfig, output_dir: Path, explicit: Sequence[str]) -> tuple[Run, DictConfig]:
    """The run ``cfg.resume`` names and its recorded configuration.

    Raises:
        ConfigError: no such run, or a FINISHED run without ``resume_finished=true``.
    """
    try:
        run = Run(resolve_uri(cfg.tracking.uri), cfg.resume)
    except LookupError as err:
        raise ConfigError("resume", str(err)) from err
    if run.status == "FINISHED" and not cfg.resume_finished:
        raise ConfigError("resume", f"run {run.run_id} is FINISHED; add resume_finished=true "
                                    "to make its final artifacts again")
    return run, resumed_config(cfg, run, explicit, run_folder(output_dir, run.run_id))


def _find_record(cfg: DictConfig) -> RunRecord | None:
    """The record ``resume`` names: a record folder, or with ``auto`` this configuration's
    record under ``results_dir``; None for an MLflow run id or when ``auto`` finds none.

    Raises:
        ConfigError: a record that cannot be read.
    """
    try:
        if cfg.resume == AUTO:
            digest = config_digest(OmegaConf.to_container(cfg, resolve=True))
            return matching(cfg.results_dir, cfg.tracking.experiment, digest) \
                if cfg.results_dir else None
        return read_record(cfg.resume) if is_record(cfg.resume) else None
    except RecordError as err:
        raise ConfigError("resume", str(err)) from err


def not_continued(source: RunRecord, now: Mapping[str, Mapping[str, str]],
                  optimizer: Callable[[], Optimizer]) -> str | None:
    """Why a run whose inputs are ``now`` (``inputs.manifests``) and whose optimizer
    ``optimizer()`` builds fresh cannot continue the finished record ``source`` of a
    smaller budget (no optimizer state, no recorded inputs, the task set's or code's files
    changed, or its state does not load into that optimizer), None when it can."""
    then = source.meta.get("inputs", {})
    return ("it has no optimizer state" if source.state is None
            else "it recorded no inputs" if not {"taskset", "code"} <= set(then)
            else inputs.changes(then["taskset"], now["taskset"])
            or inputs.changes(then["code"], now["code"])
            or state_refused(source, optimizer()))


def state_refused(source: RunRecord, optimizer: Optimizer) -> str | None:
    """Why ``source``'s optimizer state does not load into ``optimizer`` (CMA-ES replays
    its log to another mean where BLAS runs on another number of threads, and then treats
    its own designs as foreign: the run would go on from another distribution), None when
    it loads."""
    try:
        _, state = source.optimizer_state()
        optimizer.load_state_dict(state)
    except REFUSED_STATE as err:
        return f"its optimizer state does not load here ({err})"
    return None


def _extension(cfg: DictConfig) -> RunRecord | None:
    """With ``resume=auto`` and no record of this configuration: a new record under
    ``results_dir`` that continues the finished record of the same configuration at the
    largest smaller budget (``shorter``), None when there is none to continue.

    Its evaluations are exactly a fresh run's first ones, so they are not made again: the
    configurations differ in the budget alone (uniform, CMA-ES; a GP method's ``n_init``
    grows with the budget), every batch of the shorter run is full (a fresh run asks the
    same batches), and the task set and code are those it was made with.
    """
    resolved = OmegaConf.to_container(cfg, resolve=True)
    experiment = cfg.tracking.experiment
    try:
        source = shorter(cfg.results_dir, experiment, lineage_digest(resolved), cfg.budget)
    except RecordError as err:
        raise ConfigError("resume", str(err)) from err
    if source is None:
        return None
    now = inputs.manifests(build_taskset(cfg))
    why = not_continued(source, now, lambda: build_optimizer(cfg, DIM))
    if why:
        log.info("not continuing the finished record %s: %s", source.folder, why)
        return None
    record_id = uuid.uuid4().hex
    n = len(source.records)
    tags = {k: v for k, v in run_tags(cfg).items() if not k.startswith("mlflow.")}
    extended = source.extended(
        Path(cfg.results_dir).expanduser() / experiment / record_id, record_id,
        name=run_name(cfg), experiment=experiment,
        config=OmegaConf.to_yaml(OmegaConf.merge(cfg, {"resume": None})), params=resolved,
        tags={**tags, **inputs.tags(now), EXTENDS_TAG: f"{source.id} ({n} evaluations)"},
        inputs=now, tasks=source.meta["tasks"], mlflow=None,
        stopped=f"continues record {source.id}", **{ATTEMPTS_KEY: source.meta.get(
            ATTEMPTS_KEY, [])})
    print(f"codesign: {run_name(cfg)} continues the finished {source.meta['params']['budget']}"
          f"-evaluation record {source.folder}: its {n} evaluations are this run's first "
          f"(record {extended.folder})", flush=True)
    return extended


def _past(deadline: float | None) -> bool:
    return deadline is not None and time.time() >= deadline


def run_job(cfg: DictConfig, output_dir: Path, explicit: Sequence[str] = (),
            extra_tags: dict[str, str] | None = None) -> float:
    """Optimize one configuration end to end.

    The job holds the run's lease (``codesign.app.lease``) throughout; SIGTERM or
    SIGINT abandon a batch being evaluated (or finish one being recorded), mark the
    run KILLED, print how to resume it and raise ``Stopped``.

    Args:
        cfg: the composed configuration.
        output_dir: the job's folder (Hydra's output dir); the run's files go to
            ``runs/<run id>/`` in it.
        explicit: the command-line overrides (a resumed run refuses changes to its setup).
        extra_tags: more MLflow tags (the sweep folder).

    Returns:
        The best score, ``-inf`` when every design was rejected.

    Raises:
        ConfigError: a value that is not allowed, before any evaluation or new run.
        Stopped: SIGTERM or SIGINT.
        InfrastructureError: a batch had infrastructure errors; the run is FAILED with what
            it recorded before that batch, and resumable.
    """
    validate(cfg)
    if _past(cfg.deadline):
        print(f"codesign: {run_name(cfg)} not started: its deadline has passed", flush=True)
        return float("nan")
    with StopSignals() as signals:
        run = None
        found = _find_record(cfg) if cfg.resume is not None else None
        if found is None and cfg.resume == AUTO and cfg.results_dir:
            found = _extension(cfg)
        if found is not None and found.finished and cfg.resume == AUTO:
            print(f"codesign: {run_name(cfg)} is finished (record {found.folder}); skipped",
                  flush=True)
            return float(found.meta["final"]["score"]) if found.meta["final"] else float("-inf")
        if found is not None:  # into this call's store, then resumed from there
            cfg = OmegaConf.merge(cfg, {"resume": sync(found, resolve_uri(cfg.tracking.uri))[0]
                                        .run_id})
        elif cfg.resume == AUTO:
            cfg = OmegaConf.merge(cfg, {"resume": None})
        if cfg.resume is not None:
            run, cfg = _reopen(cfg, output_dir, explicit)
        protocol, ts = build_protocol(cfg), build_taskset(cfg)
        protocols = (protocol, build_test_protocol(cfg) or protocol)
        optimizer = build_optimizer(cfg, DIM)
        recorded_inputs = inputs.manifests(ts)
        if run is None:
            run = start_run(cfg, extra_tags or {}, recorded_inputs)
        else:
            check_inputs(cfg, run, recorded_inputs, run_folder(output_dir, run.run_id))
        lease = Lease(run)
        try:
            lease.claim()
        except RunHeld as err:
            raise ConfigError("resume", str(err)) from err
        try:
            kept = open_record(cfg, run, ts, recorded_inputs)
            return _work(cfg, run, run_folder(output_dir, run.run_id), protocols, ts, optimizer,
                         lease, signals, kept)
        finally:
            lease.release()


def open_record(cfg: DictConfig, run: Run, ts: TaskSet,
                recorded_inputs: dict[str, dict[str, str]]) -> RunRecord | None:
    """The run's record under ``results_dir`` (made, or reopened to be continued), None
    when ``results_dir`` is null; its id is the run's ``codesign.record`` tag."""
    if not cfg.results_dir:
        return None
    record_id = run.tags.get(RECORD_TAG, run.run_id)
    folder = Path(cfg.results_dir).expanduser() / cfg.tracking.experiment / record_id
    tags = {k: v for k, v in run.tags.items()
            if not k.startswith("mlflow.") and k not in (OWNER_TAG, HEARTBEAT_TAG, RECORD_TAG)}
    meta = {"name": run_name(cfg), "experiment": cfg.tracking.experiment,
            "config": OmegaConf.to_yaml(cfg), "params": OmegaConf.to_container(cfg, resolve=True),
            "tags": tags, "inputs": recorded_inputs,
            "tasks": {split: [{"name": t.name, "grasp_type": t.grasp_type,
                               "complexity": t.complexity} for t in tasks]
                      for split, tasks in (("train", ts.train), ("test", ts.test))},
            "mlflow": {"uri": run.uri, "run_id": run.run_id}, "status": "RUNNING",
            "stopped": None}
    try:
        kept = read_record(folder) if is_record(folder) else None
    except RecordError as err:
        log.warning("%s; writing the run's record afresh", err)
        kept = None
    if kept is None:
        return RunRecord.new(folder, record_id, **meta)
    kept.meta.update(meta)
    return kept


def infra_retries(cfg: DictConfig, run: Run, staging: Path,
                  kept: RunRecord | None) -> InfraRetries:
    """The run's infrastructure errors so far and how new ones are saved (as the run's
    ``infra/attempts.json`` artifact and in its record).

    The list only grows, so of the artifact's and the record's the longer is the newer
    (a record resumed into a fresh store brings only its own).
    """
    found: object = []
    path = run.download(ATTEMPTS_ARTIFACT, staging) if cfg.resume else None
    if path is not None:
        try:
            found = json.loads(path.read_text())
        except (OSError, ValueError) as err:
            log.warning("%s unreadable (%s); counting infrastructure errors afresh",
                        ATTEMPTS_ARTIFACT, err)
    recorded = kept.meta.get(ATTEMPTS_KEY, []) if kept is not None else []
    lists = [x for x in (found, recorded) if isinstance(x, list)]
    attempts = [a for a in max(lists, key=len, default=[])
                if isinstance(a, dict) and all(isinstance(a.get(k), str)
                                               for k in ("design", "task"))]

    def save(now: list[dict[str, str]]) -> None:
        target = staging / ATTEMPTS_ARTIFACT
        text = json.dumps(now, indent=0)
        write_atomic(target, lambda tmp: tmp.write_text(text))
        run.log_artifact(target, str(Path(ATTEMPTS_ARTIFACT).parent))
        if kept is not None:
            kept.save(**{ATTEMPTS_KEY: list(now)})

    return InfraRetries(cfg.executor.max_infra_retries, attempts, save)


def _stop(run: Run, kept: RunRecord | None, status: str, why: str) -> None:
    """End an unfinished run as ``status`` (KILLED or FAILED): its record first (local, so
    nothing computed is lost if the store is down), then its description from that record
    (how far it came, its best design so far) and its MLflow status."""
    if kept is not None:
        kept.save(status=status, stopped=why)
        run.set_tags({NOTE_TAG: of_record(kept)})
    run.end(status)


def _work(cfg: DictConfig, run: Run, staging: Path, protocols: tuple[Protocol, Protocol],
          ts: TaskSet, optimizer: Optimizer, lease: Lease, signals: StopSignals,
          kept: RunRecord | None) -> float:
    """The body of ``run_job`` once the run is ours; ``protocols``: the search's and the
    novel objects'; ``kept`` is its record (None: none)."""
    protocol, test_protocol = protocols
    run.mark_running()
    run_file = json.dumps(
        {"run_id": run.run_id, "tracking_uri": run.uri, "experiment_id": run.experiment_id})
    write_atomic(staging / RUN_FILE, lambda tmp: tmp.write_text(run_file))
    log.info("MLflow run %s; if stopped, continue it with: python -m codesign resume=%s",
             run.run_id, run.run_id)

    def checkpoint() -> None:
        if kept is not None:
            kept.checkpoint(ledger.batches, state_file.dumps(kept.id, len(ledger),
                                                             optimizer.state_dict()))

    @contextlib.contextmanager
    def recording() -> Iterator[None]:
        lease.check()
        with signals.held():
            yield
            checkpoint()
        if _past(cfg.deadline) and len(ledger) < cfg.budget:
            raise PastDeadline


    started = time.monotonic()
    evaluator = Evaluator(ts.train, protocol, cfg.executor.name, cfg.executor.workers,
                          seed=cfg.seed, fingers=cfg.fingers, address=cfg.executor.address,
                          max_trials_per_worker=cfg.executor.max_trials_per_worker)
    ledger = None
    try:
        ledger = restore(run, optimizer, staging) if cfg.resume else \
            Ledger(staging / "ledger", run.run_id)
        recorded = len(ledger)
        retries = infra_retries(cfg, run, staging, kept)
        if kept is not None:
            kept.meta.setdefault("machines", []).append(machine.segment(recorded + 1))
        checkpoint()
        reference = build_rescore_protocol(cfg)
        rescorer = None if reference is None else Rescorer(
            Evaluator(ts.train, reference, evaluator.executor, seed=cfg.seed,
                      fingers=cfg.fingers), cfg.protocol.rescore, cfg.protocol.rescore_top)
        with Progress(cfg.budget, done=len(ledger)) as progress:
            optimize(optimizer, evaluator, ledger, run, cfg.budget, cfg.batch,
                     [t.grasp_type for t in ts.train], progress, retries, recording, rescorer)
        tester = evaluator if test_protocol == protocol else Evaluator(
            ts.test, test_protocol, evaluator.executor, seed=cfg.seed, fingers=cfg.fingers)
        outcome = finalize(cfg, run, ledger, ts, protocol, staging, tester, retries)
        text = summary(cfg, run, outcome, len(ts.train), len(ts.test), len(ledger) - recorded,
                       time.monotonic() - started)
        (staging / SUMMARY_FILE).write_text(text + "\n")
        with signals.held(last=True):
            if kept is not None:
                _save_final(kept, outcome, text)
            run.log_artifact(staging / SUMMARY_FILE)
            run.set_tags({NOTE_TAG: description(
                OmegaConf.to_container(cfg, resolve=True), "FINISHED", len(ledger),
                (len(ts.train), len(ts.test)), None, outcome.final,
                None if kept is None else kept.folder,
                segments=() if kept is None else kept.meta.get("machines", ()))})
            run.end("FINISHED")
    except PastDeadline:
        _stop(run, kept, "KILLED", "deadline")
        print(f"codesign: {run_name(cfg)} stopped at its deadline with {len(ledger)} of "
              f"{cfg.budget} evaluations; continue it with: python -m codesign "
              f"resume={kept.folder if kept else run.run_id}", flush=True)
        best = ledger.best()
        return float("-inf") if best is None else float(best.score)
    except Stopped as stop:
        _stop(run, kept, "KILLED", str(stop))
        done = "?" if ledger is None else str(len(ledger))
        print(f"codesign: stopped by {stop}: run {run.run_id} keeps {done} of {cfg.budget} "
              f"evaluations (a batch in progress is dropped); continue it with: "
              f"python -m codesign resume={run.run_id}", file=sys.stderr, flush=True)
        stop.reported = True
        raise
    except RunHeld as err:  # another process took the run over: it is theirs to mark
        raise ConfigError("run", f"{err}; this process stops without touching it") from err
    except BaseException as err:
        _stop(run, kept, "FAILED", f"{type(err).__name__}: {err}"[:500])
        raise
    finally:
        evaluator.close()
    print(text, flush=True)
    return float("-inf") if outcome.best is None else float(outcome.best.score)
