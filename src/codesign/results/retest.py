"""Another choice of a finished run's best design, tried on the run's novel objects.

A run reports the design of highest training score; the score is dense where success is
binary, so the design with the highest training success may be another one. ``retest``
chooses a finished record's design by a rule (``codesign.app.ledger.SELECTIONS``),
evaluates it on the record's novel tasks exactly as the run's final evaluation did (its
task set, test protocol, seed and finger count, with today's code, whose ``design`` and
``sim`` packages must be the record's), and keeps the outcome in ``retests.json`` beside
the record, one entry per rule. The record itself is not touched. The run's own rule
(``best_by``, the paper's ``score`` by default) evaluates its own choice again: the
outcome must equal the record's, which checks that the evaluation is reproducible.
``python -m codesign.results load`` carries the file into MLflow (an artifact, metrics
``retest/<rule>/...`` and a row of the run's description).
"""

from __future__ import annotations

import json
from datetime import UTC, datetime
from typing import Any

import numpy as np
from omegaconf import OmegaConf

from codesign.app.inputs import changes
from codesign.app.ledger import PAPER_SELECTION, novel_outcome, select
from codesign.cache import write_atomic
from codesign.results.record import RecordError, RunRecord

RETESTS_FILE = "retests.json"
RETESTS_TAG = "codesign.retests"  # MLflow tag: the digest of the retests.json a run holds


def retests(record: RunRecord) -> dict[str, dict[str, Any]]:
    """The record's retests by rule (``{}`` when it has none)."""
    path = record.folder / RETESTS_FILE
    return json.loads(path.read_text()) if path.exists() else {}


def own_rule(record: RunRecord) -> str:
    """The rule that chose the record's best design (``score`` for runs made before
    ``best_by``)."""
    return record.meta["params"].get("best_by", PAPER_SELECTION)


#: The packages whose code decides how a given design scores (``optim`` decides only which
#: designs a run asks, so a change there leaves a retest's outcome as it was).
EVALUATION_PACKAGES = ("design", "sim")


def _evaluation_code_changes(record: RunRecord, now: dict[str, str]) -> str | None:
    """What differs in ``EVALUATION_PACKAGES`` between the record's code manifest
    (``inputs.json``'s ``code``) and ``now``; None: nothing."""
    def evaluating(manifest: dict[str, str]) -> dict[str, str]:
        return {k: v for k, v in manifest.items() if k.split("/")[0] in EVALUATION_PACKAGES}

    return changes(evaluating(record.meta["inputs"]["code"]), evaluating(now))


def retest(record: RunRecord, rule: str, changed_code: bool = False) -> dict[str, Any]:
    """Evaluate the design ``rule`` chooses on the record's novel tasks; keep and return the
    entry (its evaluation number, score, training success, cost, success per grasp type
    and per class on the novel tasks, 0/1 per novel task, and the code digest).

    The run's own rule (its ``best_by``, ``score`` before that option) evaluates the run's
    design again; another rule that chooses that design reuses the run's own outcome
    (``same_as_final``) instead of evaluating it again.

    Raises:
        RecordError: the record is not finished, or a design to evaluate meets code or a
            task set that is not the record's (``changed_code`` allows the code), or its
            evaluation had infrastructure errors.
        ValueError: an unknown rule.
    """
    from codesign.app.config import build_protocol, build_taskset, build_test_protocol
    from codesign.app.inputs import CODE_TAG, TASKSET_TAG, code_manifest, digest, taskset_manifest
    from codesign.sim import Evaluator

    final = record.meta.get("final")
    if not record.finished or not final:
        raise RecordError(f"{record.folder} is {record.meta['status']} without a final "
                          "evaluation; only a finished run can be retested")
    chosen = select(record.records, rule)
    if chosen is None:
        raise RecordError(f"{record.folder}: every design was rejected; nothing to retest")
    entry: dict[str, Any] = {"evaluation": chosen.evaluation, "score": chosen.score,
                             "train_success": chosen.success["overall"], "cost": chosen.cost,
                             "created": datetime.now(UTC).isoformat(timespec="seconds")}
    if chosen.evaluation == final["evaluation"] and rule != own_rule(record):
        entry |= {"same_as_final": True, "code_digest": record.meta["tags"].get(CODE_TAG),
                  "test_success": final["test_success"],
                  "test_by_class": final["test_by_class"], "test_tasks": final["test_tasks"]}
    else:
        now = code_manifest()
        what = _evaluation_code_changes(record, now)
        if what and not changed_code:
            raise RecordError(f"{record.folder} was evaluated with other code ({what}); "
                              "check that code out, or pass --changed-code and say so "
                              "beside the figures")
        code = digest(now)
        cfg = OmegaConf.create(record.meta["config"])
        ts = build_taskset(cfg)
        if digest(taskset_manifest(ts)) != record.meta["tags"].get(TASKSET_TAG):
            raise RecordError(f"{record.folder}: the task set {cfg.taskset.name!r} is not the "
                              "one the run was evaluated on; check out the run's objects")
        protocol = build_test_protocol(cfg) or build_protocol(cfg)
        with Evaluator(ts.test, protocol, "serial", seed=cfg.seed, fingers=cfg.fingers) as run:
            (test,) = run([np.array(chosen.theta)], ts.test)
        if test.infra_errors:
            raise RecordError(f"{record.folder}: {len(test.infra_errors)} novel trials had "
                              "infrastructure errors; nothing kept, run it again")
        entry |= {"same_as_final": False, "code_digest": code,
                  **novel_outcome(test.successes, ts.test)}
    text = json.dumps(retests(record) | {rule: entry}, indent=1, sort_keys=True) + "\n"
    write_atomic(record.folder / RETESTS_FILE, lambda tmp: tmp.write_text(text))
    return entry
