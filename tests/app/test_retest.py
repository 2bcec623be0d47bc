"""Another choice of a run's best design, tried on its novel objects: the rules on known
ledgers, and real retests of the sweep's finished records (copied: the shared records stay
as they are), reproducing the run's own evaluation, reported beside it and carried into
MLflow by ``results load``."""

from __future__ import annotations

import json
import shutil
from dataclasses import replace
from pathlib import Path

import pytest
from mlflow.tracking import MlflowClient

from codesign.app.ledger import Record, select
from codesign.report.cli import main as report
from codesign.report.collect import from_experiments, from_records
from codesign.report.stats import selections
from codesign.results.cli import main as results_cli
from codesign.results.record import RecordError, find
from codesign.results.retest import RETESTS_FILE, RETESTS_TAG, retest, retests
from codesign.results.store import find_run

from .conftest import Store


def _record(evaluation: int, score: float | None, success: float) -> Record:
    return Record(evaluation=evaluation, theta=(0.5,), score=score, cost=1.0,
                  rejection=None if score is not None else "too heavy", successes=(),
                  success={"overall": success})


def test_the_rules_choose_by_score_or_by_success_with_ties_to_the_score() -> None:
    records = [_record(1, -3.0, 0.5), _record(2, -1.0, 0.25), _record(3, None, 0.0),
               _record(4, -2.0, 0.5), _record(5, -1.0, 0.0)]
    assert select(records, "score").evaluation == 2, "the earliest of the highest score"
    assert select(records, "success").evaluation == 4, "of success 0.5, the higher score"
    assert select([_record(1, None, 0.0)], "success") is None
    with pytest.raises(ValueError, match="selection 'best' is not one of score, success"):
        select(records, "best")


@pytest.fixture
def copied(store: Store, sweep: Path, tmp_path: Path) -> Path:
    """The sweep's records (uniform and CMA-ES, seeds 0 and 1, budget 4), copied."""
    for record in find(store.results / "paper"):
        if record.meta["name"].startswith(("uniform", "cmaes")):
            shutil.copytree(record.folder, tmp_path / "paper" / record.folder.name)
    return tmp_path


@pytest.mark.slow
def test_a_retest_by_score_reproduces_the_runs_own_evaluation(
        copied: Path, capsys: pytest.CaptureFixture) -> None:
    """Rule ``score`` evaluates the run's own best design again: the same 0/1 on every
    novel task. Rule ``success`` keeps the design it chose, and the report pairs it."""
    folders = [r.folder for r in find(copied) if r.meta["name"].startswith("uniform")]
    assert results_cli(["retest", str(folders[0]), "--select", "score"]) == 0
    (record,) = find(folders[0])
    entry = retests(record)["score"]
    final = record.meta["final"]
    assert entry["evaluation"] == final["evaluation"] and not entry["same_as_final"]
    assert entry["test_tasks"] == final["test_tasks"] and entry["test_success"] == \
        pytest.approx(final["test_success"])
    assert f"0 of {len(final['test_tasks'])} novel tasks differ" in capsys.readouterr().out

    assert results_cli(["retest", str(copied), "--select", "success"]) == 0
    printed = capsys.readouterr().out
    for record in find(copied):
        entry = retests(record)["success"]
        chosen = select(record.records, "success")
        assert entry["evaluation"] == chosen.evaluation
        assert entry["same_as_final"] == (chosen.evaluation == record.meta["final"]["evaluation"])
        assert set(entry["test_tasks"]) == {t["name"] for t in record.meta["tasks"]["test"]}
        assert entry["test_success"]["overall"] == pytest.approx(
            sum(entry["test_tasks"].values()) / len(entry["test_tasks"]))
    assert results_cli(["retest", str(copied), "--select", "success"]) == 0
    assert printed.count("by success") == 4 and "already; skipped" in capsys.readouterr().out

    results = from_records(copied).results
    (*rows, everything) = selections(results)
    assert [r.label for r in rows] == ["Uniform", "CMA-ES"] and everything.runs == 4
    assert selections([replace(r, best_by="success") for r in results]) == [], \
        "only runs that chose by score pair the two rules"
    assert everything.by_score == pytest.approx(sum(r.test["overall"] for r in results) / 4)
    out = copied / "results.md"
    assert report([str(copied), "--out", str(out), "--no-gallery"]) == 0
    assert "## Choosing the best design: by score or by training success" in out.read_text()
    assert f"| All | 4 | {everything.same} |" in out.read_text()


@pytest.mark.slow
def test_a_record_of_other_code_is_refused_and_the_others_are_retested(
        copied: Path, capsys: pytest.CaptureFixture) -> None:
    """A design to evaluate (rule ``score`` always evaluates) meets other code in
    ``codesign.sim``: one line names the record and the file; other code in
    ``codesign.optim`` (which designs a run asks) is no reason; the other records go on."""
    first, second, *others = find(copied)

    def edit_code(record_folder: Path, prefix: str) -> dict:
        meta = json.loads((record_folder / "record.json").read_text())
        name = next(k for k in sorted(meta["inputs"]["code"]) if k.startswith(prefix))
        meta["inputs"]["code"][name] = "0" * 64
        (record_folder / "record.json").write_text(json.dumps(meta))
        return meta

    meta = edit_code(first.folder, "sim/")
    edit_code(second.folder, "optim/")
    assert results_cli(["retest", str(copied), "--select", "score"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"{first.folder} was evaluated with other code (1 changed (sim/" \
        in err[0]
    assert "--changed-code" in err[0]
    others.append(second)
    assert not (first.folder / RETESTS_FILE).exists()
    assert all("score" in retests(r) for r in others)
    with pytest.raises(RecordError, match="only a finished run can be retested"):
        first.meta["status"] = "KILLED"
        retest(first, "success")
    meta["status"] = "KILLED"
    (first.folder / "record.json").write_text(json.dumps(meta))
    assert results_cli(["retest", str(first.folder), "--select", "success"]) == 0
    assert f"not finished (KILLED, {meta['evaluations']} of {meta['params']['budget']} " \
        "evaluations); skipped" in capsys.readouterr().out
    assert not (first.folder / RETESTS_FILE).exists()


@pytest.mark.slow
def test_retests_load_into_mlflow_and_report_the_same(copied: Path, tmp_path: Path) -> None:
    """``results load`` carries each record's retests into its run (the file, metrics
    ``retest/<rule>/...``, a row of the description): the store's runs pair the same
    designs as the records; a second load changes nothing; a later retest is carried."""
    assert results_cli(["retest", str(copied), "--select", "success"]) == 0
    uri = f"sqlite:///{tmp_path / 'loaded.db'}"
    assert results_cli(["load", str(copied), "--tracking-uri", uri]) == 0
    records, mlflow = from_records(copied).results, from_experiments(["paper"], uri).results

    def ordered(results: tuple) -> list:
        return sorted(results, key=lambda r: (r.method, r.seed))

    assert len(records) == 4
    assert [r.retested for r in ordered(records)] == [r.retested for r in ordered(mlflow)]
    assert selections(ordered(records)) == selections(ordered(mlflow))
    first = find(copied)[0]
    run = find_run(uri, "paper", first.id)
    assert run is not None
    entry = retests(first)["success"]
    assert run.metric_at("retest/success/success", len(first.records)) == \
        pytest.approx(entry["test_success"]["overall"])
    assert "| retest, chosen by success |" in run.tags["mlflow.note.content"]
    version = run.tags[RETESTS_TAG]

    assert results_cli(["load", str(copied), "--tracking-uri", uri]) == 0
    assert find_run(uri, "paper", first.id).tags[RETESTS_TAG] == version
    assert results_cli(["retest", str(first.folder), "--select", "score"]) == 0
    assert results_cli(["load", str(first.folder), "--tracking-uri", uri]) == 0
    run = find_run(uri, "paper", first.id)
    assert run.tags[RETESTS_TAG] != version
    assert run.metric_at("retest/score/success", len(first.records)) == \
        pytest.approx(first.meta["final"]["test_success"]["overall"])
    client = MlflowClient(tracking_uri=uri)
    assert [f.path for f in client.list_artifacts(run.run_id) if f.path == RETESTS_FILE] == \
        [RETESTS_FILE]
