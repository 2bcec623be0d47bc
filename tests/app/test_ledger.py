"""The ledger's durability rules and the per-evaluation metrics derived from it."""

from __future__ import annotations

from pathlib import Path

import pytest

from codesign.app.ledger import Ledger, Record, class_summary, success_summary
from codesign.app.loop import metric_rows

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
