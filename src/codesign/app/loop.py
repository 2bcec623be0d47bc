"""The optimization loop: ask, evaluate, record, tell; and rebuilding it on resume.

Per batch, in this order: the evaluations are appended to the ledger (a local
file, then a run artifact), their metrics are logged, the optimizer is told,
and its state is saved as a run artifact (strict JSON, ``codesign.app.state``:
loading it runs no code). A kill anywhere loses at most the batch being
evaluated: ``restore`` re-logs metrics the kill cut off, loads the last saved
optimizer state and re-tells the batches recorded after it.

A batch with infrastructure errors (trials that raised, lost their worker or ran
past their deadline: ``TrialRecord.infra_error``) is neither recorded nor told:
its count is logged (``train/infra_errors``) and ``InfrastructureError`` stops the
run, so a resume evaluates that batch again. ``InfraRetries`` remembers every such
error of the run; a trial (one design on one task) that has had
``executor.max_infra_retries`` of them already is scored as a failed trial instead
(its task's index in ``Record.infra_errors``, counted in ``train/infra_errors``), so
a design that always breaks its trial cannot block the run on every resume. An
executor that is gone as a whole (``ExecutorLost``: a Ray cluster vanished) stops the
run the same way (``executor_lost_stops``).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import AbstractContextManager, contextmanager, nullcontext
from dataclasses import dataclass, field, replace
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from codesign.app import state as state_file
from codesign.app.ledger import ARTIFACT_DIR, Ledger, Record, Rescore, success_summary
from codesign.app.progress import Progress
from codesign.app.tracking import Run
from codesign.cache import key_digest, write_atomic
from codesign.sim.executors import ExecutorLost

if TYPE_CHECKING:
    from codesign.sim import Evaluation

log = logging.getLogger(__name__)

STATE_ARTIFACT = "optimizer/state.json"
PICKLED_STATE = "optimizer/state.pkl"  # written before state.json; never loaded (it could run code)
CHECK_METRIC = "train/cost"  # logged for every evaluation, rejected or not
INFRA_METRIC = "train/infra_errors"  # per batch, at its last evaluation: those it scored (mostly 0)
SECONDS_METRIC = "train/seconds"  # wall seconds of each timed design
CPU_METRIC = "train/cpu_seconds"  # CPU seconds of each design (its trials, ask share, re-score)
RESCORE_METRIC = "train/rescore"  # a re-scored design's score under the reference protocol
ATTEMPTS_ARTIFACT = "infra/attempts.json"  # every infrastructure error of the run (InfraRetries)


class InfrastructureError(RuntimeError):
    """Trials failed for reasons outside their designs; nothing of their batch was recorded."""


def _stopped(run: Run, what: str, detail: str) -> InfrastructureError:
    """The one-line error of a run stopped on ``what`` (a batch) because of ``detail``."""
    return InfrastructureError(
        f"run {run.run_id} stopped: {what} {detail}; nothing of that batch was recorded (the "
        f"run is FAILED); fix the cause and continue it with: "
        f"python -m codesign resume={run.run_id}")


@contextmanager
def executor_lost_stops(run: Run, what: str) -> Iterator[None]:
    """Turn an ``ExecutorLost`` raised in the block (evaluating ``what``) into the run's
    ``InfrastructureError``: FAILED, one line, resumable."""
    try:
        yield
    except ExecutorLost as err:
        raise _stopped(run, what, f"lost its executor: {err}") from err


def design_key(theta: Sequence[float]) -> str:
    """A digest of a design vector (rounded to 9 decimals: the same design re-asked on
    resume after a state round trip has the same key)."""
    return key_digest({"theta": [round(float(v), 9) for v in theta]})


@dataclass
class InfraRetries:
    """The run's infrastructure errors so far, and when one stops the run.

    A trial whose design and task have had ``limit`` infrastructure errors before (over
    every call of the run) is scored as a failed trial with its reason; any other stops
    the run (``screen``). ``limit`` 0 scores every one at once.

    Attributes:
        limit: ``executor.max_infra_retries``: the resumes that retry such a trial.
        attempts: one dict per infrastructure error seen: ``design`` (``design_key``),
            ``task``, ``reason``, ``where`` (the batch, as the message names it).
        save: persists ``attempts`` (the job's: a run artifact and the run record).
    """

    limit: int
    attempts: list[dict[str, str]] = field(default_factory=list)
    save: Callable[[list[dict[str, str]]], None] = lambda attempts: None

    def seen(self, theta: Sequence[float], task: str) -> int:
        """Infrastructure errors recorded so far of design ``theta`` on ``task``."""
        key = design_key(theta)
        return sum(a["design"] == key and a["task"] == task for a in self.attempts)

    def screen(self, run: Run, evals: Sequence[Evaluation], metric: str, step: int,
               what: str) -> int:
        """Record the infrastructure errors of ``evals``, and stop the run unless each is a
        trial out of retries; return how many are scored (0 when there are none).

        Args:
            run: the run (its id goes into the message).
            evals: the evaluations of one batch.
            metric: where their count is logged at ``step`` when they stop the run.
            what: the batch, as the message names it (``evaluations 3-4``).

        Raises:
            InfrastructureError: one line naming the first task to retry, its reason and
                how to resume.
        """
        errors = [(ev, t) for ev in evals for t in ev.infra_errors]
        if not errors:
            return 0
        retried = [(ev, t) for ev, t in errors if self.seen(ev.theta, t.task) < self.limit]
        self.attempts += [{"design": design_key(ev.theta), "task": t.task,
                           "reason": str(t.failure), "where": what} for ev, t in errors]
        self.save(self.attempts)
        if not retried:
            log.warning("%s: %d trial(s) scored as failed, out of retries for their "
                        "infrastructure errors (executor.max_infra_retries=%d), first %s: %s",
                        what, len(errors), self.limit, errors[0][1].task,
                        " ".join(str(errors[0][1].failure).split()))
            return len(errors)
        run.log_metrics([(metric, float(len(errors)), step)])
        first = retried[0][1]
        raise _stopped(run, what, f"had {len(errors)} infrastructure error(s), first task "
                                  f"{first.task}: {' '.join(str(first.failure).split())} (a "
                                  f"trial failing so {self.limit + 1} times is scored as "
                                  f"failed: executor.max_infra_retries={self.limit})")


class Optimizer(Protocol):
    """What the loop needs of a ``codesign.optim`` optimizer."""

    def ask(self, n: int) -> np.ndarray: ...
    wants_rewards: bool

    def tell(self, X: np.ndarray, scores: Sequence[float | None],
             labels: np.ndarray | None = None) -> None: ...
    def state_dict(self) -> dict[str, Any]: ...
    def load_state_dict(self, state: dict[str, Any]) -> None: ...


Evaluator = Callable[[np.ndarray], "list[Evaluation]"]


def _outcome(ev: Evaluation, task_types: Sequence[str]) -> dict[str, Any]:
    """An evaluation's 0/1 per task, success summary and rewards (a rejected design: 0 on
    every task, no rewards), as ``Record`` and ``Rescore`` keep them."""
    successes = ev.successes.astype(int) if ev.trials else np.zeros(len(task_types), int)
    return {"successes": tuple(int(s) for s in successes),
            "success": success_summary(successes, task_types),
            "rewards": tuple(float(t.reward) for t in ev.trials)}


def to_records(X: np.ndarray, evals: Sequence[Evaluation], first: int,
               task_types: Sequence[str], seconds: float | None = None,
               ask_cpu_seconds: float | None = None) -> list[Record]:
    """Ledger records of a batch whose first evaluation is number ``first``.

    Args:
        X: the batch's designs.
        evals: their evaluations on the training tasks.
        first: the number of the batch's first evaluation.
        task_types: the grasp type of each training task (a rejected design scores 0 on each).
        seconds: wall seconds per design of the batch (ask and evaluation), if timed.
        ask_cpu_seconds: CPU seconds per design of the optimizer's ask, if timed: with
            each design's trials, its ``cpu_seconds``.
    """
    records = []
    for i, (theta, ev) in enumerate(zip(X, evals, strict=True)):
        records.append(Record(evaluation=first + i, theta=tuple(float(v) for v in theta),
                              score=ev.score, cost=float(ev.cost), rejection=ev.rejection,
                              **_outcome(ev, task_types),
                              failures=tuple(t.failure for t in ev.trials),
                              infra_errors=tuple(i for i, t in enumerate(ev.trials)
                                                 if t.infra_error),
                              seconds=seconds,
                              cpu_seconds=None if ask_cpu_seconds is None
                              else ask_cpu_seconds + ev.cpu_seconds))
    return records


@dataclass
class Rescorer:
    """Re-scores, under the run's reference protocol (``protocol.rescore``), each design of
    a batch that enters the run's ``top`` designs by score, a re-scored design counting
    with its re-score: the run's best design is then chosen among these on their re-scores
    (``ledger.select``), and the optimizer is told a re-scored design's re-score in place
    of its search score, so that a search protocol's optimism about a region is corrected
    where it matters (each new leader is checked, and loses its place if the reference
    protocol disagrees).

    Attributes:
        evaluator: designs (n, DIM) -> one ``Evaluation`` each, on the training tasks under
            the reference protocol.
        protocol: the reference protocol's name.
        top: how many of the best designs by score are re-scored as they enter.
    """

    evaluator: Evaluator
    protocol: str
    top: int = 1

    def leaders(self, batch: Sequence[Record], before: Sequence[Record]) -> list[int]:
        """Indices into ``batch`` of its designs among the run's ``top`` by score, a
        re-scored design by its re-score (ties: the earlier), that have no re-score yet."""
        scored = [r.as_rescored() for r in [*before, *batch] if r.score is not None]
        best = sorted(scored, key=lambda r: (-r.score, r.evaluation))[:self.top]
        numbers = {r.evaluation for r in best}
        return [i for i, r in enumerate(batch) if r.evaluation in numbers and r.rescore is None]

    def __call__(self, batch: list[Record], before: Sequence[Record], task_types: Sequence[str],
                 screen: Callable[[Sequence[Evaluation], str], int]) -> list[Record]:
        """``batch`` with its leaders re-scored, again while a re-score lets another of
        its designs in; ``screen`` stops the run on their infrastructure errors as on a
        batch's (``InfraRetries.screen``)."""
        out = list(batch)
        while picked := self.leaders(out, before):
            evals = self.evaluator(np.array([out[i].theta for i in picked]))
            screen(evals, f"re-scores under {self.protocol} of evaluations "
                          f"{', '.join(str(out[i].evaluation) for i in picked)}")
            for i, ev in zip(picked, evals, strict=True):
                out[i] = replace(out[i], rescore=Rescore(
                    protocol=self.protocol, score=float(ev.score), **_outcome(ev, task_types),
                    cpu_seconds=ev.cpu_seconds))
        return out


def _screen_at(retries: InfraRetries, run: Run, step: int, evals: Sequence[Evaluation],
               what: str) -> int:
    return retries.screen(run, evals, INFRA_METRIC, step, what)


def _tell(optimizer: Optimizer, batch: Sequence[Record]) -> None:
    """Tell the batch's scores and successes, and its per-task rewards (NaN for a
    rejected design) to an optimizer that ``wants_rewards``; a re-scored design's
    re-score."""
    batch = [r.as_rescored() for r in batch]
    X = np.array([r.theta for r in batch])
    successes = np.array([r.successes for r in batch])
    if not optimizer.wants_rewards:
        optimizer.tell(X, [r.score for r in batch], successes)
        return
    rewards = np.array([r.rewards if len(r.rewards) == successes.shape[1]
                        else (np.nan,) * successes.shape[1] for r in batch], dtype=float)
    optimizer.tell(X, [r.score for r in batch], successes, rewards=rewards)  # type: ignore


def metric_rows(batch: Sequence[Record], before: Sequence[Record]) -> list[tuple[str, float, int]]:
    """Per-evaluation metrics of ``batch``, ``before`` being the records that precede it.

    Step is the evaluation number. ``train/best_score`` is the best score so far
    (absent until a design is simulated), ``train/best_success`` the best-of-all
    overall training success so far (the paper's convergence curve);
    ``train/infra_errors`` at the batch's last evaluation counts its trials scored as
    failed after their infrastructure errors (``InfraRetries``; mostly 0);
    ``train/seconds`` is the wall time of the design (its batch's over its designs), where
    it was timed, ``train/cpu_seconds`` its CPU time (``Record.total_cpu_seconds``);
    ``train/rescore`` and ``train/rescore_success`` the score and success of
    a design re-scored under the reference protocol.
    """
    history = list(before)
    rows: list[tuple[str, float, int]] = []
    for r in batch:
        history.append(r)
        step = r.evaluation
        rows += [("train/cost", r.cost, step),
                 ("train/rejected", float(r.rejection is not None), step)]
        if r.seconds is not None:
            rows.append((SECONDS_METRIC, r.seconds, step))
        if r.total_cpu_seconds is not None:
            rows.append((CPU_METRIC, r.total_cpu_seconds, step))
        rows += [(f"train/success_{k}" if k != "overall" else "train/success", v, step)
                 for k, v in r.success.items()]
        if r.score is not None:
            rows.append(("train/score", r.score, step))
        if r.rescore is not None:
            rows += [(RESCORE_METRIC, r.rescore.score, step),
                     (f"{RESCORE_METRIC}_success", r.rescore.success["overall"], step)]
        scores = [h.score for h in history if h.score is not None]
        if scores:
            rows.append(("train/best_score", max(scores), step))
        rows.append(("train/best_success", max(h.success["overall"] for h in history), step))
    if batch:
        rows.append((INFRA_METRIC, float(sum(len(r.infra_errors) for r in batch)),
                     batch[-1].evaluation))
    return rows


def _loss_rows(optimizer: Optimizer, step: int) -> list[tuple[str, float, int]]:
    """The optimizer's last training losses (LABO's ``last_losses``), if it has any."""
    losses = getattr(optimizer, "last_losses", None) or {}
    return [(f"labo/{k}", float(v), step) for k, v in losses.items() if np.isfinite(v)]


def _save_state(run: Run, optimizer: Optimizer, evaluations: int, staging: Path) -> None:
    path = staging / Path(STATE_ARTIFACT).name
    text = state_file.dumps(run.run_id, evaluations, optimizer.state_dict())
    write_atomic(path, lambda tmp: tmp.write_text(text))
    run.log_artifact(path, str(Path(STATE_ARTIFACT).parent))


# What a state that cannot be loaded raises: an upload cut short by a kill, or a state
# the optimizer refuses (``load_state_dict``'s ValueError).
REFUSED_STATE = (state_file.StateError, UnicodeDecodeError, KeyError, TypeError, ValueError)


def _load_state(run: Run, optimizer: Optimizer, staging: Path, ledger: Ledger) -> int:
    """Load the run's saved optimizer state; return the evaluations it has been told (0: none).

    A state is used only when it was saved at a batch boundary of ``ledger``. A state
    refused partway through its load (CMA-ES replays its log before it checks the mean it
    reaches) leaves ``optimizer`` as it was before, for the replay of every evaluation.
    """
    if run.has_artifact(PICKLED_STATE):
        log.warning("ignoring %s (pickle can run code when loaded); replaying the ledger instead",
                    PICKLED_STATE)
    path = run.download(STATE_ARTIFACT, staging)
    if path is None:
        return 0
    before = optimizer.state_dict()
    try:
        told, saved = state_file.loads(path.read_text(), run.run_id)
        boundaries = {sum(len(b) for b in ledger.batches[:i])
                      for i in range(len(ledger.batches) + 1)}
        if told not in boundaries:
            raise ValueError(f"it was saved after {told} evaluations, not at a batch boundary "
                             f"of the {len(ledger)} recorded")
        optimizer.load_state_dict(saved)
    except REFUSED_STATE as err:
        log.warning("optimizer state unreadable (%s); replaying all evaluations", err)
        optimizer.load_state_dict(before)
        return 0
    return told


def restore(run: Run, optimizer: Optimizer, staging: Path) -> Ledger:
    """Bring a resumed run's ledger, metrics and optimizer back to its last recorded batch.

    Args:
        run: the reopened MLflow run.
        optimizer: a fresh optimizer built from the run's configuration.
        staging: this run's local folder for the downloaded ledger and state.

    Returns:
        The ledger of the evaluations recorded so far.
    """
    run.download(ARTIFACT_DIR, staging)
    ledger = Ledger.load(staging / ARTIFACT_DIR, run.run_id)
    logged = run.metric_steps(CHECK_METRIC)
    for i, batch in enumerate(ledger.batches):
        if any(r.evaluation not in logged for r in batch):
            before = [r for b in ledger.batches[:i] for r in b]
            run.log_metrics(metric_rows(batch, before))
    told = _load_state(run, optimizer, staging, ledger)
    done = 0
    for batch in ledger.batches:
        if done >= told:
            asked = optimizer.ask(len(batch))  # keeps a seeded optimizer's stream in step
            if not np.allclose(asked, np.array([r.theta for r in batch])):
                log.info("replayed designs differ from the recorded ones; telling the recorded")
            _tell(optimizer, batch)
        done += len(batch)
    log.info("resumed with %d recorded evaluations (%d restored from optimizer state)",
             len(ledger), told)
    return ledger


def optimize(optimizer: Optimizer, evaluator: Evaluator, ledger: Ledger, run: Run, budget: int,
             batch: int, task_types: Sequence[str], progress: Progress, retries: InfraRetries,
             recording: Callable[[], AbstractContextManager[object]] = nullcontext,
             rescorer: Rescorer | None = None) -> Ledger:
    """Ask, evaluate, record and tell until the ledger holds ``budget`` evaluations.

    Args:
        optimizer: a ``codesign.optim`` optimizer (already restored on resume).
        evaluator: designs (n, DIM) -> one ``Evaluation`` each, on the training tasks.
        ledger: the evaluations so far (empty for a new run).
        run: the MLflow run receiving metrics and artifacts.
        budget: total evaluations.
        batch: designs per iteration (the last one may be smaller).
        task_types: grasp type of each training task, in task order.
        progress: the progress display.
        retries: the run's infrastructure errors so far, and when one stops it.
        recording: a context entered around the recording of each evaluated batch (the
            job's: check the run is still ours, and hold SIGTERM/SIGINT until the batch,
            the optimizer's tell and its state are all saved).
        rescorer: re-scores the batch's designs that enter the run's top ones under the
            reference protocol (``protocol.rescore``), None: no re-scores.

    Returns:
        The ledger, now of ``budget`` evaluations.

    Raises:
        InfrastructureError: a batch had infrastructure errors of trials not yet out of
            retries, or the executor was lost (the batch is not recorded).
    """
    while len(ledger) < budget:
        started, cpu_started = time.perf_counter(), time.process_time()
        X = np.asarray(optimizer.ask(min(batch, budget - len(ledger))), dtype=float)
        ask_cpu = (time.process_time() - cpu_started) / len(X)
        before = ledger.records
        first, last = len(before) + 1, len(before) + len(X)
        what = f"evaluations {first}-{last}"
        with executor_lost_stops(run, what):
            evals = evaluator(X)
        retries.screen(run, evals, INFRA_METRIC, last, what)
        records = to_records(X, evals, first, task_types,
                             seconds=(time.perf_counter() - started) / len(X),
                             ask_cpu_seconds=ask_cpu)
        if rescorer is not None:
            with executor_lost_stops(run, f"the re-scores of {what}"):
                records = rescorer(records, before, task_types,
                                   partial(_screen_at, retries, run, last))
        with recording():
            run.log_artifact(ledger.append(records), ARTIFACT_DIR)
            run.log_metrics(metric_rows(records, before))
            _tell(optimizer, records)
            run.log_metrics(_loss_rows(optimizer, len(ledger)))
            _save_state(run, optimizer, len(ledger), ledger.folder.parent)
        best = ledger.best()
        progress.update(len(records), None if best is None else best.as_rescored().score,
                        records[-1].score)
    return ledger
