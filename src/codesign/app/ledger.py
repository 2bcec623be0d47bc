"""The ledger: every completed evaluation, one JSON file per batch, written atomically.

Each batch file (``batch-000007.json``) names the run it belongs to; it is
written to a unique temporary name, flushed to disk and renamed, then uploaded
as a run artifact under ``ledger/``; an upload cut short by a kill leaves a
file that does not parse, and ``load`` keeps only the unbroken run of valid
batches of its own run before it. Files are never rewritten, so a kill can
cost at most the batch being written.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Callable, Iterator, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from codesign.cache import write_atomic
from codesign.design import GRASP_TYPES

if TYPE_CHECKING:
    from codesign.sim.tasksets import Task

log = logging.getLogger(__name__)

ARTIFACT_DIR = "ledger"
_PATTERN = "batch-*.json"


@dataclass(frozen=True)
class Rescore:
    """A design evaluated again on the training tasks under the run's reference protocol
    (``protocol.rescore``), which then chooses the run's best design.

    Attributes:
        protocol: the reference protocol's name.
        score: the objective under it.
        successes: 0/1 per training task, in task order.
        success: success rate per grasp type and ``overall``.
        rewards: each training task's episodic reward, in task order.
        cpu_seconds: CPU seconds of its trials; not part of equality.
    """

    protocol: str
    score: float
    successes: tuple[int, ...]
    success: dict[str, float]
    rewards: tuple[float, ...]
    cpu_seconds: float | None = field(default=None, compare=False)

    @classmethod
    def from_json(cls, data: dict) -> Rescore:
        return cls(protocol=str(data["protocol"]), score=float(data["score"]),
                   successes=tuple(map(int, data["successes"])),
                   success={k: float(v) for k, v in data["success"].items()},
                   rewards=tuple(map(float, data["rewards"])),
                   cpu_seconds=_optional_float(data.get("cpu_seconds")))


@dataclass(frozen=True)
class Record:
    """One evaluated design.

    Attributes:
        evaluation: its number, 1-based, in the order evaluated.
        theta: the design vector.
        score: the objective, None when the design was rejected unsimulated.
        cost: the morphology cost.
        rejection: why the design was rejected, or None.
        successes: 0/1 per training task, in task order.
        success: success rate per grasp type and ``overall``.
        failures: why each training task's trial failed (None for a success), in task
            order; empty for a rejected design and in batches written before it was kept.
        infra_errors: the (0-based) task indices whose trial is scored as failed after
            its infrastructure errors (``executor.max_infra_retries``); mostly empty.
        rewards: each training task's episodic reward, in task order (``score`` is their
            mean less the cost term); empty for a rejected design and in batches written
            before it was kept.
        seconds: wall seconds per design of its batch (the optimizer's ask and the
            evaluation, divided by the batch's designs); None in batches written before it
            was kept, and in those a run took over from a shorter one (``resume=auto``).
            Not part of a record's equality: two runs of the same designs match.
        cpu_seconds: CPU seconds of the design: its trials' (in whichever processes ran
            them) plus its share of the optimizer's ask; other load on the machine inflates it
            far less than ``seconds``. None in batches written before it was kept. Not
            part of a record's equality.
        rescore: its evaluation under the reference protocol, for a design the run
            re-scored (``protocol.rescore``: it entered the top designs by ``score``);
            None otherwise.
    """

    evaluation: int
    theta: tuple[float, ...]
    score: float | None
    cost: float
    rejection: str | None
    successes: tuple[int, ...]
    success: dict[str, float]
    failures: tuple[str | None, ...] = ()
    infra_errors: tuple[int, ...] = ()
    rewards: tuple[float, ...] = ()
    seconds: float | None = field(default=None, compare=False)
    cpu_seconds: float | None = field(default=None, compare=False)
    rescore: Rescore | None = None

    @property
    def total_cpu_seconds(self) -> float | None:
        """CPU seconds of the design with its re-score, None where not measured."""
        if self.cpu_seconds is None:
            return None
        extra = self.rescore.cpu_seconds if self.rescore is not None else 0.0
        return self.cpu_seconds + (extra or 0.0)

    def as_rescored(self) -> Record:
        """This record with the score and success of its re-score (itself if none)."""
        if self.rescore is None:
            return self
        return replace(self, score=self.rescore.score, successes=self.rescore.successes,
                       success=self.rescore.success, rewards=self.rescore.rewards)

    @classmethod
    def from_json(cls, data: dict) -> Record:
        return cls(evaluation=int(data["evaluation"]), theta=tuple(map(float, data["theta"])),
                   score=None if data["score"] is None else float(data["score"]),
                   cost=float(data["cost"]), rejection=data["rejection"],
                   successes=tuple(map(int, data["successes"])),
                   success={k: float(v) for k, v in data["success"].items()},
                   failures=tuple(None if f is None else str(f)
                                  for f in data.get("failures", ())),
                   infra_errors=tuple(map(int, data.get("infra_errors", ()))),
                   rewards=tuple(map(float, data.get("rewards", ()))),
                   seconds=_optional_float(data.get("seconds")),
                   cpu_seconds=_optional_float(data.get("cpu_seconds")),
                   rescore=None if data.get("rescore") is None
                   else Rescore.from_json(data["rescore"]))


def _optional_float(value: object) -> float | None:
    return None if value is None else float(value)


def success_summary(successes: np.ndarray, grasp_types: Sequence[str]) -> dict[str, float]:
    """Success rate per grasp type (those present) and ``overall`` from 0/1 per task."""
    successes = np.asarray(successes, dtype=float)
    kinds = np.asarray(grasp_types)
    out = {g: float(successes[kinds == g].mean()) for g in GRASP_TYPES if (kinds == g).any()}
    out["overall"] = float(successes.mean()) if successes.size else 0.0
    return out


def class_summary(successes: np.ndarray, complexities: Sequence[str]) -> dict[str, float]:
    """Success rate per complexity class present (low, medium, high) from 0/1 per task."""
    from codesign.sim.objects import COMPLEXITY_CLASSES  # the simulator: not for the config

    successes = np.asarray(successes, dtype=float)
    kinds = np.asarray(complexities)
    return {c: float(successes[kinds == c].mean()) for c in COMPLEXITY_CLASSES
            if (kinds == c).any()}


def novel_outcome(successes: np.ndarray, tasks: Sequence[Task]) -> dict[str, dict]:
    """A design's final evaluation from its 0/1 per task, shape (n_tasks,): success per
    grasp type (``test_success``), per complexity class (``test_by_class``) and per task
    by name (``test_tasks``)."""
    return {"test_success": success_summary(successes, [t.grasp_type for t in tasks]),
            "test_by_class": class_summary(successes, [t.complexity for t in tasks]),
            "test_tasks": {t.name: int(s) for t, s in zip(tasks, successes, strict=True)}}


def _by_score(r: Record) -> tuple[float, ...]:
    return (r.score, -r.evaluation)  # ties: the earlier


def _by_success(r: Record) -> tuple[float, ...]:
    return (r.success["overall"], r.score, -r.evaluation)  # ties: the higher score, earlier


# How a run's best design is chosen among its scored records (``select``).
SELECTIONS: dict[str, Callable[[Record], tuple[float, ...]]] = {
    "score": _by_score, "success": _by_success}
PAPER_SELECTION = "score"  # the paper's rule: the default, and that of runs made before best_by


def select(records: Sequence[Record], rule: str) -> Record | None:
    """The record ``rule`` chooses among the scored ones (None: every design rejected);
    in a run that re-scored designs (``protocol.rescore``), among the re-scored ones, by
    their re-scores.

    Raises:
        ValueError: an unknown rule, naming the rules there are.
    """
    if rule not in SELECTIONS:
        raise ValueError(f"selection {rule!r} is not one of {', '.join(SELECTIONS)}")
    scored = [r for r in records if r.score is not None]
    rescored = [r for r in scored if r.rescore is not None]
    if rescored:
        key = SELECTIONS[rule]
        return max(rescored, key=lambda r: key(r.as_rescored()))
    return max(scored, key=SELECTIONS[rule]) if scored else None


class Ledger:
    """Batches of records of one run, appended in order and mirrored to a local folder.

    Args:
        folder: where batch files are written (created if needed).
        run_id: the run the batches belong to (written into each batch file).
    """

    def __init__(self, folder: Path, run_id: str) -> None:
        self.folder = folder
        self.run_id = run_id
        self.folder.mkdir(parents=True, exist_ok=True)
        self.batches: list[tuple[Record, ...]] = []

    @property
    def records(self) -> list[Record]:
        return [r for batch in self.batches for r in batch]

    def __len__(self) -> int:
        return sum(len(b) for b in self.batches)

    def __iter__(self) -> Iterator[Record]:
        return iter(self.records)

    def best(self, rule: str = PAPER_SELECTION) -> Record | None:
        """The record ``rule`` chooses (``SELECTIONS``; ``score``: the highest score, the
        earliest on ties), None if all were rejected."""
        return select(self.records, rule)

    def append(self, batch: Sequence[Record]) -> Path:
        """Record a batch; return the batch file, durably on disk."""
        expected = len(self) + 1
        numbers = [r.evaluation for r in batch]
        if not batch or numbers != list(range(expected, expected + len(batch))):
            raise ValueError(f"a batch must continue the evaluations from {expected}")
        index = len(self.batches) + 1
        path = self.folder / f"batch-{index:06d}.json"
        payload = {"batch": index, "run_id": self.run_id, "records": [asdict(r) for r in batch]}
        write_atomic(path, lambda tmp: tmp.write_text(json.dumps(payload)))
        self.batches.append(tuple(batch))
        return path

    @classmethod
    def load(cls, folder: Path, run_id: str) -> Ledger:
        """Read the batch files in ``folder``: the valid, contiguous ones of run ``run_id``
        from the first (a batch without a run id, written before they had one, counts as
        the run's); later files and leftover temporary files are deleted."""
        ledger = cls(folder, run_id)
        for path in sorted(folder.glob(_PATTERN)):
            try:
                payload = json.loads(path.read_text())
                batch = tuple(Record.from_json(r) for r in payload["records"])
            except (ValueError, KeyError, TypeError):
                break
            owner = payload.get("run_id", run_id)
            if owner != run_id:
                log.warning("%s belongs to run %s, not %s: ignoring it and what follows",
                            path.name, owner, run_id)
                break
            first = len(ledger) + 1
            if payload["batch"] != len(ledger.batches) + 1 or not batch or \
                    [r.evaluation for r in batch] != list(range(first, first + len(batch))):
                break
            ledger.batches.append(batch)
        for stale in [*sorted(folder.glob(_PATTERN))[len(ledger.batches):],
                      *folder.glob(".batch-*.tmp")]:
            stale.unlink()
        return ledger
