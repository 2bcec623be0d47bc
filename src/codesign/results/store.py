"""Records into an MLflow store: a run per record, with its params, tags, ledger, every
evaluation's metrics, the optimizer state, the final metrics, the best hand's files
re-rendered from its theta, its retests (``retests.json`` and metrics ``retest/<rule>/...``)
and its one-screen summary as the run's description. ``sync`` is idempotent: it adds only
what the store lacks.
"""

from __future__ import annotations

import hashlib
import json
import logging
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from mlflow.tracking import MlflowClient
from omegaconf import DictConfig, OmegaConf

from codesign.app import artifacts, inputs
from codesign.app import state as state_file
from codesign.app.config import ConfigError, build_protocol, build_taskset
from codesign.app.lease import holder
from codesign.app.ledger import ARTIFACT_DIR, Ledger, Record
from codesign.app.loop import CHECK_METRIC, STATE_ARTIFACT, metric_rows
from codesign.app.tracking import Run, ensure_experiment, flatten
from codesign.design import decode
from codesign.design.source import design_fields
from codesign.results.describe import NOTE_TAG, of_record
from codesign.results.record import RECORD_TAG, RunRecord
from codesign.results.retest import RETESTS_FILE, RETESTS_TAG

log = logging.getLogger(__name__)

CONFIG_ARTIFACT = "config.yaml"
ENDED = ("FINISHED", "FAILED", "KILLED")


def test_metric(key: str) -> str:
    """The metric of novel-object success for a grasp type or ``overall``."""
    return "test/success" if key == "overall" else f"test/success_{key}"


def final_rows(final: Mapping[str, Any], step: int) -> list[tuple[str, float, int]]:
    """The final metrics of a run (``final`` as a record keeps it) at ``step``."""
    rows = [(test_metric(k), v, step) for k, v in final["test_success"].items()]
    rows += [(f"test/success_class_{k}", v, step) for k, v in final["test_by_class"].items()]
    rows += [("best/score", final["score"], step), ("best/evaluation", final["evaluation"], step),
             ("best/train_success", final["train_success"], step),
             ("best/cost", final["cost"], step), ("best/fingers", final["fingers"], step),
             ("best/segments", final["n_segments"], step)]
    return rows


def retest_rows(entries: Mapping[str, Mapping[str, Any]],
                step: int) -> list[tuple[str, float, int]]:
    """The metrics of a record's retests (``retests.json`` as read) at ``step``: per rule,
    the chosen evaluation, its training success and its success on novel objects."""
    rows = []
    for rule, entry in entries.items():
        rows += [(f"retest/{rule}/evaluation", entry["evaluation"], step),
                 (f"retest/{rule}/train_success", entry["train_success"], step)]
        rows += [(f"retest/{rule}/{test_metric(k).removeprefix('test/')}", v, step)
                 for k, v in entry["test_success"].items()]
    return rows


def best_files(best: Record, fingers: int | None, meta: Mapping[str, Any],
               out: Path) -> list[Path]:
    """The best design's ``theta.json``, ``hand.urdf`` and ``hand.png`` (640x480) in ``out``."""
    from codesign.sim.render import PICTURE_SIZE, render_hand  # only when a hand is drawn

    out.mkdir(parents=True, exist_ok=True)
    theta = np.array(best.theta)
    (out / "hand.urdf").write_text(decode(theta, fingers=fingers).to_urdf())
    return [artifacts.write_theta(best, meta, out / "theta.json"), out / "hand.urdf",
            artifacts.write_png(render_hand(theta, fingers=fingers, size=PICTURE_SIZE),
                                out / "hand.png")]


def held_files(theta: np.ndarray, cfg: DictConfig, out: Path) -> list[Path]:
    """The design (185,) holding one novel object of each grasp type of ``cfg``'s task set
    at the end of its grasp schedule, ``held_<type>.png`` (640x480) in ``out``; none (and
    a warning) when that task set or protocol cannot be built here."""
    from codesign.sim.render import held_picture, picture_tasks  # only when a hand is drawn

    try:
        protocol, taskset = build_protocol(cfg), build_taskset(cfg)
    except ConfigError as err:
        log.warning("no pictures of the hand holding objects: %s", err)
        return []
    return artifacts.write_held({g: held_picture(theta, t, protocol, cfg.fingers)
                                 for g, t in picture_tasks(taskset).items()}, out)


def find_run(uri: str, experiment: str, record_id: str) -> Run | None:
    """The run of ``experiment`` kept in record ``record_id``, None if the store has none."""
    client = MlflowClient(tracking_uri=uri)
    found = client.get_experiment_by_name(experiment)
    if found is None:
        return None
    runs = client.search_runs([found.experiment_id], f"tags.`{RECORD_TAG}` = '{record_id}'",
                              max_results=1)
    return Run(uri, runs[0].info.run_id) if runs else None


def _ledger(run: Run, record: RunRecord, staging: Path) -> bool:
    """Upload the record's batches the run lacks and log their missing metrics; whether
    the record had batches the run lacked."""
    present = {f.path for f in run.client.list_artifacts(run.run_id, ARTIFACT_DIR)}
    ledger, added = Ledger(staging / ARTIFACT_DIR, run.run_id), False
    logged = run.metric_steps(CHECK_METRIC)
    before: list[Record] = []
    for batch in record.batches:
        path = ledger.append(batch)
        if f"{ARTIFACT_DIR}/{path.name}" not in present:
            run.log_artifact(path, ARTIFACT_DIR)
            added = True
        if any(r.evaluation not in logged for r in batch):
            run.log_metrics(metric_rows(batch, before))
        before += batch
    return added


def _final(run: Run, record: RunRecord, staging: Path) -> None:
    """The final metrics and the best hand's files, when the record has them and the run not."""
    final, step = record.meta["final"], len(record.records)
    if not final or run.metric_at("test/success", step) is not None:
        return
    run.log_metrics(final_rows(final, step))
    best = record.records[final["evaluation"] - 1]
    fingers = record.meta["params"]["fingers"]
    meta = {**design_fields(np.array(best.theta), fingers), "test_success": final["test_success"],
            "test_success_by_class": final["test_by_class"], "record": record.id}
    for path in [*best_files(best, fingers, meta, staging / "best"),
                 *held_files(np.array(best.theta), OmegaConf.create(record.meta["params"]),
                             staging / "best")]:
        run.log_artifact(path, "best")
    run.log_artifact(artifacts.write_convergence(record.records, staging / "convergence.png",
                                                 record.meta["name"]))
    train = [t["name"] for t in record.meta["tasks"]["train"]]
    run.log_artifact(artifacts.write_evaluations_csv(record.records, train,
                                                     staging / "evaluations.csv"))


def _retests(run: Run, record: RunRecord) -> None:
    """The record's ``retests.json`` and its metrics, when the run lacks this version."""
    path = record.folder / RETESTS_FILE
    if not path.exists():
        return
    text = path.read_text()
    version = hashlib.sha256(text.encode()).hexdigest()[:16]
    if run.tags.get(RETESTS_TAG) == version:
        return
    run.log_text(text, RETESTS_FILE)
    run.log_metrics(retest_rows(json.loads(text), len(record.records)))
    run.set_tags({RETESTS_TAG: version})


def sync(record: RunRecord, uri: str) -> tuple[Run, bool]:
    """Bring ``record`` into the store at ``uri``: its run, made if the store has none.

    Returns:
        The run, and whether it was made by this call.
    """
    meta = record.meta
    run = find_run(uri, meta["experiment"], record.id)
    made = run is None
    if run is None:
        ensure_experiment(uri, meta["experiment"])
        run = Run.start(uri, meta["experiment"], meta["name"], {**meta["tags"],
                                                                RECORD_TAG: record.id})
        run.log_text(meta["config"], CONFIG_ARTIFACT)
        run.log_text(json.dumps(meta["inputs"], indent=0, sort_keys=True), inputs.ARTIFACT)
        run.log_params(flatten(meta["params"]))
    with tempfile.TemporaryDirectory(prefix="codesign-sync-") as tmp:
        staging = Path(tmp)
        if _ledger(run, record, staging) and record.state is not None:
            told, state = state_file.loads(record.state, record.id)
            path = staging / Path(STATE_ARTIFACT).name
            path.write_text(state_file.dumps(run.run_id, told, state))
            run.log_artifact(path, str(Path(STATE_ARTIFACT).parent))
        _final(run, record, staging)
    _retests(run, record)
    run.set_tags({NOTE_TAG: of_record(record)})
    status = meta["status"] if meta["status"] in ENDED else "KILLED"  # nothing runs it here
    if run.status != status and holder(run.tags) is None:
        run.end(status)
    return run, made
