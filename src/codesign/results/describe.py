"""A run's one-screen summary in markdown, shown as its description in the MLflow UI (the
tag ``mlflow.note.content``): set by the app when a run finishes and by ``sync`` for a
record (finished or not)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from codesign.app.config import protocol_label
from codesign.app.ledger import PAPER_SELECTION
from codesign.app.machine import same_machine
from codesign.project import project_root
from codesign.results.record import RunRecord
from codesign.results.retest import retests

NOTE_TAG = "mlflow.note.content"


def _where(folder: Path | None) -> str:
    """The record's folder, relative to the project root when it lies in it."""
    if folder is None:
        return "none (`results_dir=null`)"
    folder, root = folder.resolve(), project_root()
    return f"`{folder.relative_to(root) if folder.is_relative_to(root) else folder}`"


def _rates(rates: Mapping[str, float]) -> str:
    return ", ".join(f"{k} {v:.2f}" for k, v in rates.items())


def machines(segments: Sequence[Mapping[str, Any]], evaluations: int) -> str:
    """Where a run evaluated: its CPU and kernels, or each segment's where it moved."""
    moved = [s for i, s in enumerate(segments) if i == 0 or not same_machine(s, segments[i - 1])]

    def kind(s: Mapping[str, Any]) -> str:
        return (f"{s['cpu']} (numpy {'/'.join(s['numpy_kernels']) or '?'}, torch "
                f"{s['torch_kernels']}, {'; '.join(s['blas']) or 'no BLAS loaded'})")

    if len(moved) == 1:
        return kind(moved[0])
    ends = [s["from"] - 1 for s in moved[1:]] + [evaluations]
    return "; ".join(f"evaluations {s['from']}-{end} on {kind(s)}"
                     for s, end in zip(moved, ends, strict=True))


def description(params: Mapping[str, Any], status: str, evaluations: int,
                n_tasks: tuple[int, int], best: Mapping[str, Any] | None,
                final: Mapping[str, Any] | None, record: Path | None,
                retested: Mapping[str, Mapping[str, Any]] | None = None,
                segments: Sequence[Mapping[str, Any]] = ()) -> str:
    """The summary of a run.

    Args:
        params: its resolved configuration (``method.label``, ``taskset.name``, ...).
        status: RUNNING, FINISHED, KILLED or FAILED.
        evaluations: how many it has made.
        n_tasks: its training and novel task counts.
        best: the best design so far as a record keeps it (``score``, ``evaluation``,
            ``success``), None before any was scored.
        final: the final evaluation as a record keeps it, None before the run finished.
        record: its record's folder, None without one.
        retested: its record's retests by rule (``codesign.results.retest``), if any.
        segments: its record's machines (``codesign.app.machine.segment``), if any.
    """
    fingers = "free" if params["fingers"] is None else params["fingers"]
    method = params["method"]
    rows = [("method", f"`{method['label']}` (optimizer `{method['name']}`), fingers {fingers}"),
            ("task set", f"`{params['taskset']['name']}`: {n_tasks[0]} training / {n_tasks[1]} "
                         "novel tasks"),
            ("protocol", f"`{protocol_label(params['protocol'])}`"),
            ("budget reached", f"{evaluations} of {params['budget']} evaluations ({status})"),
            ("seed", str(params["seed"]))]
    if final is not None:
        chosen = params.get("best_by", PAPER_SELECTION)
        rows += [("best training score", f"{final['score']:.4f} (evaluation "
                                         f"{final['evaluation']}, training success "
                                         f"{final['train_success']:.2f}"
                                         + ("" if chosen == PAPER_SELECTION else
                                            f"; chosen by {chosen}") + ")"),
                 ("novel objects", f"**{final['test_success']['overall']:.2f}** overall; "
                                   + _rates({k: v for k, v in final["test_success"].items()
                                             if k != "overall"})),
                 ("by complexity class", _rates(final["test_by_class"])),
                 ("morphology cost", f"{final['cost']:.2f}"),
                 ("fingers", f"{final['fingers']} (segments "
                             f"{'-'.join(map(str, final['segments']))})")]
    elif best is not None:
        rows += [("best training score", f"{best['score']:.4f} so far (evaluation "
                                         f"{best['evaluation']}, training success "
                                         f"{best['success']['overall']:.2f}); not yet tested "
                                         "on novel objects")]
    else:
        rows += [("best training score", "none yet (no design scored)")]
    for rule, entry in (retested or {}).items():
        chosen = ("the same design" if entry["same_as_final"] else
                  f"evaluation {entry['evaluation']} (training success "
                  f"{entry['train_success']:.2f})")
        rows.append((f"retest, chosen by {rule}",
                     f"{chosen}: novel objects {entry['test_success']['overall']:.2f}"))
    if segments:
        rows.append(("machine", machines(segments, evaluations)))
    rows.append(("record", _where(record)))
    title = f"### {method['label']}, fingers {fingers}, seed {params['seed']}"
    return "\n".join([title, "", "| | |", "| --- | --- |",
                      *(f"| {k} | {v} |" for k, v in rows)])


def of_record(record: RunRecord) -> str:
    """The summary of the run ``record`` keeps."""
    meta = record.meta
    tasks = meta["tasks"]
    return description(meta["params"], meta["status"], meta["evaluations"],
                       (len(tasks["train"]), len(tasks["test"])), meta.get("best"),
                       meta.get("final"), record.folder, retests(record),
                       meta.get("machines", ()))
