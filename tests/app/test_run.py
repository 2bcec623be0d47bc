"""An end-to-end run, and configuration errors, through ``python -m codesign``."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path
from unittest.mock import patch

import numpy as np
import pytest
from PIL import Image

from codesign.app.ledger import select
from codesign.design import GRASP_TYPES, decode, reference_theta
from codesign.design.source import LAYOUT_VERSION, read_source
from codesign.report.collect import from_records
from codesign.report.tables import split_setups
from codesign.results.cli import main as results_cli
from codesign.results.record import find
from codesign.run.main import cli
from codesign.sim import evaluate, get_protocol, load_taskset
from codesign.sim.evaluator import COST_WEIGHT

from .conftest import SMOKE, Store

REPO_ROOT = Path(__file__).resolve().parents[2]  # the checkout

ARTIFACTS = {"config.yaml", "summary.txt", "convergence.png", "evaluations.csv",
             "ledger/batch-000001.json", "ledger/batch-000002.json", "optimizer/state.json",
             "inputs.json", "best/theta.json", "best/hand.urdf", "best/hand.png", "best/grasps.gif",
             "best/view.html"}


def _artifacts(store: Store, run_id: str, path: str | None = None) -> set[str]:
    out = set()
    for info in store.client.list_artifacts(run_id, path):
        out |= _artifacts(store, run_id, info.path) if info.is_dir else {info.path}
    return out


@pytest.mark.slow
def test_end_to_end_run_logs_metrics_and_artifacts(store: Store, labo_run: str,
                                                   tmp_path: Path) -> None:
    client = store.client
    run = client.get_run(labo_run)
    assert run.info.status == "FINISHED"
    tags, params, metrics = run.data.tags, run.data.params, run.data.metrics
    assert {k: tags[k] for k in ("method", "fingers", "seed", "taskset", "protocol")} == {
        "method": "labo", "fingers": "3", "seed": "0", "taskset": "smoke",
        "protocol": "rapid(solver_iterations=50)"}
    assert tags["git_commit"]
    assert params["method.name"] == "labo" and params["budget"] == "4"
    assert params["method.options.n_init"] == "2" and params["executor.name"] == "serial"

    for key in ("train/cost", "train/success", "train/best_success", "train/rejected",
                *(f"train/success_{g}" for g in GRASP_TYPES)):
        assert sorted(m.step for m in client.get_metric_history(labo_run, key)) == [1, 2, 3, 4], key
    best = [m.value for m in client.get_metric_history(labo_run, "train/best_success")]
    assert best == sorted(best)
    assert any(k.startswith("labo/") for k in metrics), "LABO's losses are logged"
    for key in ("test/success", *(f"test/success_{g}" for g in GRASP_TYPES),
                "test/success_class_low"):  # smoke's objects are all of the low class
        assert 0.0 <= metrics[key] <= 1.0
    assert metrics["best/fingers"] == 3 and metrics["best/cost"] > 0
    assert metrics["best/score"] == max(m.value for m in
                                        client.get_metric_history(labo_run, "train/score"))

    assert ARTIFACTS <= _artifacts(store, labo_run)
    local = Path(client.download_artifacts(labo_run, "", str(tmp_path)))
    theta = json.loads((local / "best/theta.json").read_text())
    assert len(theta["theta"]) == 185 and theta["fingers"] == 3
    assert (theta["fixed_fingers"], theta["layout_version"]) == (3, LAYOUT_VERSION)
    assert read_source(str(local / "best/theta.json")).design == \
        decode(np.array(theta["theta"]), fingers=3)
    assert "<robot" in (local / "best/hand.urdf").read_text()
    assert Image.open(local / "best/hand.png").size[0] > 0
    gif = Image.open(local / "best/grasps.gif")
    assert gif.n_frames > 1
    view = (local / "best/view.html").read_text()  # the films' trials, in 3-D
    assert [f'"grasp":"{g}"' in view for g in GRASP_TYPES] == [True] * 3
    assert view.count('"frames":') == 3 and "https://" not in view
    summary = (local / "summary.txt").read_text()
    assert summary == (store.run_folder("labo") / "summary.txt").read_text()
    for text in ("best score", "novel objects", "by complexity   low", "cost", labo_run, "make ui",
                 "workflowType=machine_learning"):
        assert text in summary
    scored = [r for r in json.loads((local / "ledger/batch-000001.json").read_text())["records"]
              if r["score"] is not None]
    assert scored
    for record in scored:  # the score splits into its tasks' rewards and the cost term
        assert len(record["rewards"]) == len(record["successes"]) == 3
        assert record["score"] == pytest.approx(
            sum(record["rewards"]) / 3 - COST_WEIGHT * record["cost"])
    rows = list(csv.DictReader((local / "evaluations.csv").open()))
    assert [r["evaluation"] for r in rows] == ["1", "2", "3", "4"]
    assert {"theta_000", "theta_184", "score", "cost"} <= set(rows[0])


@pytest.mark.parametrize(("override", "key"), [("fingers=7", "fingers"), ("method=foo", "method"),
                                               ("budget=-1", "budget")])
def test_bad_values_fail_with_one_line(store: Store, capsys: pytest.CaptureFixture, override: str,
                                       key: str) -> None:
    fresh = Store(store.root / f"bad-{key}")
    assert fresh.app(override) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"codesign: error: {key}")
    assert not (fresh.root / "mlflow.db").exists(), "failed before any work"


@pytest.mark.parametrize("bad", ["key", "store"])
def test_a_key_past_the_schema_or_a_store_under_a_file_is_refused_before_any_work(
        tmp_path: Path, capsys: pytest.CaptureFixture, bad: str) -> None:
    """``+foo=bar`` adds a key the schema does not have; a SQLite store whose folder is a
    file cannot be made: one line naming the key or the path, exit status 2, and no store,
    no record and no job folder."""
    (tmp_path / "a-file").write_text("")
    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    extra = ["+foo=bar"]
    if bad == "store":
        uri, extra = f"sqlite:///{tmp_path / 'a-file' / 'mlflow.db'}", []
    argv = ["codesign", *extra, "taskset=smoke", "budget=2", f"tracking.uri={uri}",
            f"results_dir={tmp_path / 'results'}", f"hydra.run.dir={tmp_path / 'job'}"]
    with patch.object(sys, "argv", argv):
        assert cli() == 2
    err = capsys.readouterr().err.strip().splitlines()
    if bad == "key":
        assert err == ["codesign: error: foo: no such key; use one of batch, best_by, budget, "
                       "deadline, executor, fingers, keep_going, method, protocol, results_dir, "
                       "resume, resume_changed_code, resume_finished, seed, taskset, tracking, "
                       "world"]
    else:
        assert err == [f"codesign: error: tracking.uri: {uri!r}: {tmp_path / 'a-file'} is a "
                       "file, so the store cannot be made under it; use "
                       "sqlite:////<folder>/<name>.db with a folder that is one or can be made"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a-file"]


def test_bad_value_as_typed_on_the_command_line() -> None:
    done = subprocess.run([sys.executable, "-m", "codesign", "fingers=7"], cwd=REPO_ROOT,
                          capture_output=True, text=True, timeout=900)  # a hang guard
    assert done.returncode == 2
    assert done.stderr.strip() == ("codesign: error: fingers: 7 is not allowed; "
                                   "use null (free) or an integer 2..6")


@pytest.mark.slow
def test_turbo_from_the_reference_design_runs_and_is_tracked(store: Store) -> None:
    assert store.app(*SMOKE, "method=turbo", "method.options.n_init=2",
                     "method.options.num_restarts=2", "method.options.raw_samples=32",
                     "method.start=[reference]", "budget=4", out="turbo") == 0
    run = store.client.get_run(store.run_id("turbo"))
    assert run.info.status == "FINISHED" and run.data.tags["method"] == "turbo"
    assert run.data.params["method.start"] == "['reference']"
    steps = sorted(m.step for m in store.client.get_metric_history(run.info.run_id, "train/cost"))
    assert steps == [1, 2, 3, 4]
    rows = list(csv.DictReader(open(store.client.download_artifacts(
        run.info.run_id, "evaluations.csv", str(store.root / "turbo-artifacts")))))
    assert [float(rows[0][f"theta_{i:03d}"]) for i in range(185)] == pytest.approx(
        reference_theta().tolist())


@pytest.mark.slow
def test_structured_is_told_each_design_s_per_task_rewards_and_resumes_them(
        store: Store) -> None:
    assert store.app(*SMOKE, "method=structured", "method.options.n_init=2",
                     "method.options.n_candidates=50", "method.options.restart_candidates=50",
                     "budget=4", out="structured") == 0
    (record,) = [r for r in find(store.results / "codesign")
                 if r.meta["params"]["method"]["name"] == "structured"]
    told, state = record.optimizer_state()
    assert told == 4
    np.testing.assert_allclose(state["history"]["rewards"].numpy(),
                               [r.rewards for r in record.records])
    assert all(decode(np.array(r.theta)).rejection is None for r in record.records)


def test_a_mistyped_method_option_fails_with_one_line(store: Store,
                                                      capsys: pytest.CaptureFixture) -> None:
    fresh = Store(store.root / "bad-option")
    assert fresh.app("method=bo", "method.options.beta=abc") == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["codesign: error: method.options.beta: 'abc' is not allowed; use a number"]
    assert fresh.app("fingers=abc") == 2
    assert capsys.readouterr().err.strip() == (
        "codesign: error: fingers: 'abc' is not allowed; use an integer or null")
    assert fresh.app("method=foo") == 2
    assert capsys.readouterr().err.strip() == (
        "codesign: error: method=foo: no such option; use one of bo, bo_paper, cmaes, "
        "cmaes_paper, labo, labo_paper, ngopt, structured, tpe, turbo, uniform")


@pytest.mark.slow
def test_the_novel_objects_are_tested_under_protocol_test(store: Store) -> None:
    """Searched with the cheap schedule, the reference design is tested on the novel
    objects under ``fast`` (``protocol.test=fast``): its metrics are what ``fast`` gives
    those tasks, and the run's protocol tag says both."""
    assert store.app(*SMOKE, "method=uniform", "method.start=[reference]", "budget=1",
                     "batch=1", "protocol.test=fast", out="tested-fast") == 0
    run = store.client.get_run(store.run_id("tested-fast"))
    assert run.data.tags["protocol"] == "rapid(solver_iterations=50), tested fast"
    smoke = load_taskset("smoke")
    (fast,) = evaluate([reference_theta()], smoke.test, "fast", seed=0)
    (cheap,) = evaluate([reference_theta()], smoke.test, get_protocol("rapid",
                                                                      solver_iterations=50))
    assert [t.success for t in fast.trials] != [t.success for t in cheap.trials], \
        "the two protocols must tell apart on these tasks for this test to mean anything"
    for grasp, trial in zip([t.grasp_type for t in smoke.test], fast.trials, strict=True):
        assert run.data.metrics[f"test/success_{grasp}"] == float(trial.success)


@pytest.mark.slow
def test_re_scores_under_fast_choose_the_best_design(store: Store) -> None:
    """``protocol.rescore=fast``: each design whose cheap score beats the best score so far
    (a re-scored design counting with its re-score) is evaluated again under ``fast``,
    exactly as a ``fast`` evaluation of it gives; the best design is the best of those
    re-scores, and its record, summary, tag, metrics and CPU seconds say so."""
    assert store.app(*SMOKE, "method=uniform", "budget=6", "seed=3", "protocol.rescore=fast",
                     "tracking.experiment=rescore", out="rescore") == 0
    (record,) = find(store.results / "rescore")
    records, final = record.records, record.meta["final"]
    leaders, best = [], float("-inf")
    for batch in record.batches:
        for r in sorted([r for r in batch if r.score is not None],
                        key=lambda r: (-r.score, r.evaluation)):
            if r.score <= best:
                break
            leaders.append(r.evaluation)
            best = max(best, r.rescore.score)
    assert [r.evaluation for r in records if r.rescore is not None] == sorted(leaders)
    assert len(leaders) >= 2, "a second leader must be checked for this test to mean anything"
    smoke = load_taskset("smoke")
    rescored = [r for r in records if r.rescore is not None]
    fast = evaluate([np.array(r.theta) for r in rescored], smoke.train, "fast", seed=3)
    assert [r.rescore.score for r in rescored] == [e.score for e in fast]
    chosen = max(rescored, key=lambda r: (r.rescore.score, -r.evaluation))
    assert final["evaluation"] == chosen.evaluation and final["score"] == chosen.rescore.score
    assert final["search_score"] == chosen.score and final["rescore_protocol"] == "fast"
    assert record.meta["tags"]["protocol"] == "rapid(solver_iterations=50), re-scored fast"
    assert "re-scored under fast" in record.meta["summary"]
    run = store.client.get_run(record.meta["mlflow"]["run_id"])
    assert run.data.metrics["train/rescore"] == rescored[-1].rescore.score
    assert all(r.cpu_seconds > 0 for r in records if r.score is not None)
    assert all(r.rescore.cpu_seconds > 0 for r in rescored)


def test_an_unknown_test_protocol_fails_with_one_line(store: Store,
                                                     capsys: pytest.CaptureFixture) -> None:
    fresh = Store(store.root / "bad-test-protocol")
    assert fresh.app("protocol.test=slow") == 2
    assert capsys.readouterr().err.strip() == (
        "codesign: error: protocol.test: 'slow' is not a protocol; use one of paper, fast, "
        "rapid, or null (the run's own)")


@pytest.mark.slow
def test_best_by_success_tests_the_design_of_highest_training_success(
        store: Store, capsys: pytest.CaptureFixture) -> None:
    """``best_by=success``: the run tests (and reports) the design of highest training
    success, says so in its tag, summary and table label, and a retest by its own rule
    reproduces that evaluation (in world v2, where this run's two rules choose apart)."""
    assert store.app(*SMOKE, "method=uniform", "budget=8", "seed=4", "best_by=success", "world=v2",
                     "tracking.experiment=best-by", out="best-by") == 0
    (record,) = find(store.results / "best-by")
    final, records = record.meta["final"], record.records
    by_success, by_score = select(records, "success"), select(records, "score")
    assert by_success.evaluation != by_score.evaluation, \
        "the two rules must choose apart on this run for this test to mean anything"
    assert final["evaluation"] == by_success.evaluation
    assert final["train_success"] == by_success.success["overall"]
    assert record.meta["tags"]["best_by"] == "success"
    assert "chosen by success" in record.meta["summary"]
    (result,) = from_records(store.results / "best-by").results
    ((label, _),) = split_setups([result])
    assert result.best_by == "success" and label.endswith(", budget 8, best by success")
    capsys.readouterr()
    assert results_cli(["retest", str(record.folder), "--select", "success"]) == 0
    assert f"0 of {len(final['test_tasks'])} novel tasks differ" in capsys.readouterr().out
