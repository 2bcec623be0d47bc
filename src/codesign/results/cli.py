"""``python -m codesign.results {list,load,retest} [FOLDER]``: the run records under ``results/``.

``list`` prints one line per record (its progress); ``retest --select success`` tries the
design of highest training success of each finished record on its novel objects
(``codesign.results.retest``); ``load`` brings the records into an
MLflow store (``--tracking-uri``, default the repository's ``mlflow.db``) so that the
UI shows them: a run per record with its params, tags, per-evaluation metrics, final
metrics, the best hand (``theta.json``, ``hand.urdf``, ``hand.png`` and
``held_<type>.png``, re-rendered from its theta) and its one-screen summary as the run's
description. A second ``load`` adds only what the store lacks.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from codesign.app.ledger import SELECTIONS
from codesign.app.tracking import default_uri
from codesign.project import project_root
from codesign.results.record import RecordError, RunRecord, find
from codesign.results.retest import own_rule, retest, retests


def progress_line(record: RunRecord) -> str:
    """``table1/labo-free-s0  12/200  best score -3.2100  41 s/design  KILLED (deadline)``
    (the pace: the mean wall seconds per design of its timed batches, when it has some)."""
    meta = record.meta
    best = meta.get("best")
    score = "n/a" if best is None else f"{best['score']:.4f}"
    status = meta["status"] + (f" ({meta['stopped']})" if meta.get("stopped") else "")
    test = ""
    if meta.get("final"):
        test = f"  novel {meta['final']['test_success']['overall']:.2f}"
    seconds = record.seconds
    pace = f"  {sum(seconds) / len(seconds):.0f} s/design" if seconds else ""
    budget = meta["params"]["budget"]
    return (f"{meta['experiment']}/{meta['name']:<18} {meta['evaluations']:>4}/{budget:<4} "
            f"best score {score}{test}{pace}  {status}  [{record.folder.name}]")


def retest_all(found: Sequence[RunRecord], rule: str, changed_code: bool, again: bool) -> int:
    """Retest each finished record by ``rule`` (those done before skipped unless ``again``),
    one line each, and name each unfinished one skipped; 1 when one was refused (the others
    are kept)."""
    refused = 0
    for record in found:
        name = f"{record.meta['experiment']}/{record.meta['name']}"
        if not record.finished:
            meta = record.meta
            print(f"{name}: not finished ({meta['status']}, {meta['evaluations']} of "
                  f"{meta['params']['budget']} evaluations); skipped (only a finished run "
                  "can be retested)")
            continue
        if rule in retests(record) and not again:
            print(f"{name}: retested by {rule} already; skipped (--again evaluates it again)")
            continue
        try:
            entry = retest(record, rule, changed_code)
        except RecordError as err:
            print(f"codesign.results: error: {err}", file=sys.stderr)
            refused += 1
            continue
        final = record.meta["final"]
        how = ("the run's own design" if entry["same_as_final"]
               else f"evaluation {entry['evaluation']}")
        line = (f"{name}: by {rule}, {how} (training success {entry['train_success']:.2f}, "
                f"score {entry['score']:.2f}): novel {entry['test_success']['overall']:.2f}; "
                f"the run's (evaluation {final['evaluation']}): "
                f"{final['test_success']['overall']:.2f}")
        if rule == own_rule(record) and final.get("test_tasks"):
            differ = sum(entry["test_tasks"][k] != v for k, v in final["test_tasks"].items())
            line += f"; {differ} of {len(final['test_tasks'])} novel tasks differ from the run's"
        print(line, flush=True)
    return 1 if refused else 0


def main(argv: Sequence[str] | None = None) -> int:
    """List or load records; 1 (with one line) when the folder holds none or a bad one."""
    parser = argparse.ArgumentParser(prog="python -m codesign.results", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("command", choices=("list", "load", "retest"))
    parser.add_argument("folder", nargs="?", type=Path, default=project_root() / "results",
                        help="records, or a folder above them (default: results/)")
    parser.add_argument("--tracking-uri", default=None,
                        help="for load (default: the repository's mlflow.db)")
    parser.add_argument("--select", default="success", choices=tuple(SELECTIONS),
                        help="for retest: the rule that chooses the design (default success; "
                             "the run's own best_by, score by default: its own choice again, "
                             "a reproducibility check)")
    parser.add_argument("--changed-code", action="store_true",
                        help="for retest: allow records evaluated with other design or sim code")
    parser.add_argument("--again", action="store_true",
                        help="for retest: evaluate records that have a retest by this rule")
    args = parser.parse_intermixed_args(argv)  # the folder may follow the options
    try:
        found = find(args.folder)
    except RecordError as err:
        print(f"codesign.results: error: {err}", file=sys.stderr)
        return 1
    if not found:
        print(f"codesign.results: error: no run records under {args.folder}", file=sys.stderr)
        return 1
    if args.command == "list":
        for record in found:
            print(progress_line(record))
        return 0
    if args.command == "retest":
        return retest_all(found, args.select, args.changed_code, args.again)
    from codesign.results.store import sync  # MLflow and the renderer: only to load

    uri = args.tracking_uri or default_uri()
    for record in found:
        run, made = sync(record, uri)
        print(f"{'made' if made else 'updated'} run {run.run_id} from {record.folder}")
    print(f"{len(found)} records in {uri}")
    return 0
