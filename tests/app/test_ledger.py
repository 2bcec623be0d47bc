"""The ledger's durability rules and the per-evaluation metrics derived from it."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from codesign.app.ledger import Ledger, Record, Rescore, class_summary, select, success_summary
from codesign.app.loop import Rescorer, metric_rows
from codesign.sim.evaluator import Evaluation
from codesign.sim.trial import TrialRecord

TYPES = ("power", "power", "pinch", "lateral")
RUN = "run-a"


def _record(n: int, score: float | None, successes: tuple[int, ...] = (1, 0, 0, 1)) -> Record:
    return Record(evaluation=n, theta=(0.1 * n, 0.5), score=score, cost=1.0 + n,
                  rejection=None if score is not None else "fingers too close",
                  successes=successes, success=success_summary(successes, TYPES))


def test_success_summary_per_type_and_overall() -> None:
    assert success_summary((1, 0, 0, 1), TYPES) == {"power": 0.5, "pinch": 0.0, "lateral": 1.0,
                                                    "overall": 0.5}


def test_class_summary_per_complexity_class_present() -> None:
    assert class_summary((1, 0, 1, 1), ("high", "low", "low", "high")) == {"low": 0.5, "high": 1.0}


def test_round_trip_and_best(tmp_path: Path) -> None:
    ledger = Ledger(tmp_path, RUN)
    ledger.append([_record(1, 0.2), _record(2, None, (0, 0, 0, 0))])
    ledger.append([_record(3, 0.7), _record(4, 0.7)])
    loaded = Ledger.load(tmp_path, RUN)
    assert loaded.records == ledger.records and len(loaded.batches) == 2
    assert loaded.best().evaluation == 3  # the earliest of equal scores
    with pytest.raises(ValueError, match="continue"):
        loaded.append([_record(7, 0.1)])


def test_a_truncated_batch_and_what_follows_are_dropped(tmp_path: Path) -> None:
    ledger = Ledger(tmp_path, RUN)
    for n in (1, 3, 5):
        ledger.append([_record(n, 0.1), _record(n + 1, 0.2)])
    second = tmp_path / "batch-000002.json"
    second.write_text(second.read_text()[:40])  # an upload cut short by SIGKILL
    loaded = Ledger.load(tmp_path, RUN)
    assert [r.evaluation for r in loaded] == [1, 2]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["batch-000001.json"]
    loaded.append([_record(3, 0.3)])
    assert [r.evaluation for r in Ledger.load(tmp_path, RUN)] == [1, 2, 3]


def test_metric_rows_track_the_best_so_far() -> None:
    first = [_record(1, None, (0, 0, 0, 0)), _record(2, 0.3, (1, 0, 0, 0))]
    rows = metric_rows(first, [])
    by_key = {(k, s): v for k, v, s in rows}
    assert ("train/score", 1) not in by_key and ("train/best_score", 1) not in by_key
    assert by_key[("train/rejected", 1)] == 1.0 and by_key[("train/best_score", 2)] == 0.3
    assert by_key[("train/success_power", 2)] == 0.5 and by_key[("train/success", 2)] == 0.25
    later = {(k, s): v for k, v, s in metric_rows([_record(3, 0.1, (0, 0, 0, 0))], first)}
    assert later[("train/best_score", 3)] == 0.3 and later[("train/best_success", 3)] == 0.25


def _rescored(record: Record, score: float, successes: tuple[int, ...]) -> Record:
    return replace(record, rescore=Rescore("fast", score, successes,
                                           success_summary(successes, TYPES), (0.0,) * 4))


def test_a_run_with_re_scores_chooses_among_them_on_the_re_scores(tmp_path: Path) -> None:
    """The best design of a run that re-scored some is the best re-score, whatever the
    search protocol gave the others; both rules choose on the re-scores."""
    records = [_rescored(_record(1, 0.2), 0.1, (1, 0, 0, 0)), _record(2, 0.9),
               _rescored(_record(3, 0.5), 0.4, (0, 0, 0, 0)), _record(4, None, (0, 0, 0, 0))]
    assert select(records, "score").evaluation == 3
    assert select(records, "success").evaluation == 1
    assert select(records, "score").as_rescored().score == 0.4
    ledger = Ledger(tmp_path, RUN)
    ledger.append(records)
    assert Ledger.load(tmp_path, RUN).records == records  # the re-scores survive the files
    assert select([_record(1, 0.2), _record(2, 0.9)], "score").evaluation == 2


def test_the_rescorer_takes_each_design_entering_the_top_once() -> None:
    """``Rescorer.leaders``: the batch's designs among the run's ``top`` by score, a
    re-scored one by its re-score, that have no re-score yet; ties go to the earlier
    design, a rejected one never enters."""
    before = [_rescored(_record(1, 0.9), 0.3, (1, 0, 0, 0)), _record(2, 0.1)]
    top1, top2 = Rescorer(lambda X: [], "fast", 1), Rescorer(lambda X: [], "fast", 2)
    batch = [_record(3, 0.3), _record(4, 0.7), _record(5, None, (0, 0, 0, 0))]
    assert top1.leaders(batch, before) == [1]  # 0.7 beats design 1's re-score, not its 0.9
    assert top2.leaders(batch, before) == [1]  # 3 ties with 1 and loses to the earlier
    assert top2.leaders([_record(3, 0.6), _record(4, 0.7)], before) == [0, 1]
    assert top1.leaders([_record(3, 0.2)], before) == []


def test_a_re_score_that_demotes_a_leader_lets_the_next_design_of_its_batch_in() -> None:
    """The rescorer evaluates again while a re-score lets another of the batch's designs
    into the top: here design 4 leads, falls under fast, and design 3 is checked next."""
    told: list[int] = []

    def fast(X: np.ndarray) -> list[Evaluation]:
        told.extend(len(X) * [0])
        return [Evaluation(np.asarray(x), -1.0 if x[0] > 0.35 else 0.6, 1.0, 2, (2, 2), None,
                           tuple(TrialRecord(f"power/o{j}", "power", f"o{j}", 0.0, j == 0)
                                 for j in range(4)))
                for x in X]

    before = [_rescored(_record(1, 0.5), 0.4, (1, 0, 0, 0))]
    out = Rescorer(fast, "fast", 1)([_record(3, 0.6), _record(4, 0.8)], before, TYPES,
                                    lambda evals, what: 0)
    assert [r.evaluation for r in out if r.rescore is not None] == [3, 4]
    assert [r.rescore.score for r in out] == [0.6, -1.0] and len(told) == 2
    assert select([*before, *out], "score").evaluation == 3
