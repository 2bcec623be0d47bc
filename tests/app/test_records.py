"""Run records under ``results/``: the format round-trips, a run resumes from its record into
an empty store with nothing recomputed, records load into MLflow idempotently, and the
report from records equals the report from MLflow for the same runs."""

from __future__ import annotations

import gzip
import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hydra import compose, initialize_config_dir
from mlflow.tracking import MlflowClient
from omegaconf import OmegaConf

from codesign import campaign
from codesign.app import machine
from codesign.app import state as state_file
from codesign.app.config import CONF_DIR, register
from codesign.app.ledger import Record
from codesign.design import DIM
from codesign.optim import make_optimizer
from codesign.optim.cmaes import CMAESOptimizer
from codesign.report.cli import left_out_markdown
from codesign.report.cli import main as report
from codesign.report.collect import from_experiments, from_records
from codesign.report.tables import split_setups, table1, table2, to_markdown
from codesign.results.cli import main as results_cli
from codesign.results.describe import of_record
from codesign.results.record import (
    DIGEST_TAG,
    LEDGER_FILE,
    RUNTIME_KEYS,
    STATE_FILE,
    RecordError,
    RunRecord,
    config_digest,
    find,
    lineage_digest,
    matching,
    read,
)
from codesign.results.store import sync
from codesign.run import job
from codesign.sim import Evaluator

from .conftest import SMOKE, Store


def _records(first: int, X: np.ndarray, rng: np.random.Generator) -> tuple[Record, ...]:
    return tuple(Record(evaluation=first + i, theta=tuple(map(float, x)),
                        score=None if i == 1 else float(rng.normal()), cost=2.5,
                        rejection="too heavy" if i == 1 else None, successes=(1, 0, 1),
                        success={"power": 1.0, "pinch": 0.0, "overall": 2 / 3})
                 for i, x in enumerate(X))


def test_a_record_round_trips_and_stays_small(tmp_path: Path) -> None:
    """What a checkpoint writes reads back equal (records, state, best); the same content
    gives the same bytes; a broken ledger is refused in one line."""
    rng = np.random.default_rng(0)
    optimizer = make_optimizer("bo", 185, 0)
    X = optimizer.ask(4)
    batches = [_records(1, X[:2], rng), _records(3, X[2:], rng)]
    optimizer.tell(X, [0.1, None, 0.3, 0.2], np.ones((4, 3)))
    record = RunRecord.new(tmp_path / "r1", "r1", name="bo-free-s0", experiment="x",
                           params={"budget": 200})
    text = state_file.dumps("r1", 4, optimizer.state_dict())
    record.checkpoint(batches, text)
    back = read(tmp_path / "r1")
    assert back.records == [r for b in batches for r in b] and back.batches == batches
    assert back.state == text  # the told designs, kept as a reference to the ledger
    kept = gzip.decompress((tmp_path / "r1" / STATE_FILE).read_bytes())
    assert b"__ledger_theta__" in kept and len(kept) < len(text) - 4 * 185 * 8
    told, state = back.optimizer_state()
    fresh = make_optimizer("bo", 185, 0)
    fresh.load_state_dict(state)
    assert told == 4 and np.array_equal(fresh.ask(2), optimizer.ask(2))
    best = max((r for r in back.records if r.score is not None), key=lambda r: r.score)
    assert back.meta["best"]["theta"] == list(best.theta) and back.meta["evaluations"] == 4
    ledger_bytes = (tmp_path / "r1" / LEDGER_FILE).read_bytes()
    record.checkpoint(batches, None)
    assert (tmp_path / "r1" / LEDGER_FILE).read_bytes() == ledger_bytes
    # a 185-d design costs about 1.5 kB compressed: a budget-200 ledger stays near 0.3 MB
    assert len(ledger_bytes) / 4 < 2000
    (tmp_path / "r1" / LEDGER_FILE).write_bytes(gzip.compress(b'{"batch": 1, "records": [{}]}'))
    with pytest.raises(RecordError, match="broken ledger.jsonl.gz"):
        read(tmp_path / "r1")


def test_the_results_folder_may_come_before_or_after_the_options(
        tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    empty = tmp_path / "nothing here"
    empty.mkdir()
    for argv in (["retest", str(empty), "--select", "score"],
                 ["retest", "--select", "score", str(empty)]):
        assert results_cli(argv) == 1
        assert f"no run records under {empty}" in capsys.readouterr().err


def test_matching_picks_the_most_advanced_record_of_a_digest(tmp_path: Path) -> None:
    """``resume=auto``'s lookup: of the records with the digest, the finished one, else
    the one with most evaluations; the others' ledgers are not read (a broken one there
    does not stop it), and an unreadable ``record.json`` is refused in one line."""
    rng = np.random.default_rng(0)
    X = rng.random((3, 185))

    def record(name: str, digest: str, n: int, **changes: str) -> RunRecord:
        run = RunRecord.new(tmp_path / "x" / name, name, name=name, experiment="x",
                            tags={DIGEST_TAG: digest})
        run.checkpoint([_records(1, X[:n], rng)], None)
        run.save(**changes)
        return run

    record("a", "d1", 1)
    record("b", "d1", 2)
    record("c", "d2", 3)
    assert matching(tmp_path, "x", "d1").id == "b" and matching(tmp_path, "x", "d9") is None
    assert matching(tmp_path, "y", "d1") is None
    record("e", "d1", 1, status="FINISHED")
    assert matching(tmp_path, "x", "d1").id == "e"
    (tmp_path / "x" / "c" / LEDGER_FILE).write_bytes(b"not gzip")
    assert len(matching(tmp_path, "x", "d1").records) == 1
    with pytest.raises(RecordError, match="broken ledger.jsonl.gz"):
        matching(tmp_path, "x", "d2")
    (tmp_path / "x" / "a" / "record.json").write_text("{")
    with pytest.raises(RecordError, match="holds no readable record.json"):
        matching(tmp_path, "x", "d1")


class _Counting(Evaluator):
    """The real evaluator, counting the designs it simulates."""

    designs = 0

    def __call__(self, thetas, tasks=None):  # noqa: ANN001, ANN204 - Evaluator's signature
        _Counting.designs += len(thetas)
        return super().__call__(thetas, tasks)


@pytest.mark.slow
def test_resume_from_a_record_into_an_empty_store(tmp_path: Path,
                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    """A run stopped at its deadline after one batch (1 of 2) continues from its record on
    a "new machine" (the records copied, an empty MLflow store; its CPU and numpy kernels
    another's): evaluation 1 is kept as it was and only 1 more design (and the final test)
    is simulated; the record notes both machines, from where on each; loading the record
    twice into another store makes one run."""
    store = Store(tmp_path)
    passed = iter([False, True])  # not at the job's start, then after the first batch
    with monkeypatch.context() as patched:
        patched.setattr(job, "_past", lambda deadline: next(passed, True))
        assert store.app(*SMOKE, "method=uniform", "budget=2", "batch=1", "seed=3",
                         out="first") == 0
    (folder,) = (store.results / "codesign").iterdir()
    stopped = read(folder)
    assert (stopped.meta["status"], stopped.meta["stopped"]) == ("KILLED", "deadline")
    assert len(stopped.records) == 1 and stopped.optimizer_state()[0] == 1
    left_out = from_records(store.results).left_out  # the report's "Runs not in the tables"
    assert left_out == from_experiments(["codesign"], store.uri).left_out
    assert [(r.run_id, r.name, r.experiment, r.evaluations, r.budget, r.status)
            for r in left_out] == [(stopped.id, "uniform-free-s3", "codesign", 1, 2, "KILLED")]
    assert f"| uniform-free-s3 | codesign | 1 of 2 | KILLED | `{stopped.id}` |" in \
        left_out_markdown(left_out)
    # a new machine: a clone with the records (results/) and an empty MLflow store
    elsewhere = Store(tmp_path / "elsewhere")
    shutil.copytree(store.results, elsewhere.results)
    shutil.rmtree(store.root / "mlruns")
    folder = elsewhere.results / "codesign" / folder.name

    monkeypatch.setattr(job, "Evaluator", _Counting)
    here = machine.segment
    monkeypatch.setattr(machine, "segment", lambda first: {
        **here(first), "cpu": "Another CPU", "numpy_kernels": ["X86_V3", "X86_V4"]})
    assert elsewhere.app(*SMOKE, "method=uniform", f"resume={folder}", out="again") == 0
    done = read(folder)
    assert done.meta["status"] == "FINISHED" and [r.evaluation for r in done.records] == [1, 2]
    first, second = done.meta["machines"]
    assert (first["from"], second["from"]) == (1, 2) and second["cpu"] == "Another CPU"
    assert first["cpu"] == machine.cpu_model() and first["libraries"]["numpy"] == np.__version__
    assert set(first["libraries"]) == set(machine.LIBRARIES)  # all are dependencies
    assert "| machine | evaluations 1-1 on " in of_record(done)
    assert "; evaluations 2-2 on Another CPU (numpy X86_V3/X86_V4, torch " in of_record(done)
    assert done.records[:1] == stopped.records
    assert _Counting.designs == 1 + 1  # one new design on the training tasks, one test
    assert set(done.meta["final"]["test_tasks"]) == {t["name"] for t in done.meta["tasks"]["test"]}
    client = elsewhere.client
    (run,) = client.search_runs([client.get_experiment_by_name("codesign").experiment_id])
    history = client.get_metric_history(run.info.run_id, "train/cost")
    assert sorted(m.step for m in history) == [1, 2]
    assert run.data.tags["codesign.record"] == folder.name

    other = f"sqlite:///{tmp_path / 'other.db'}"
    for _ in range(2):  # the second load finds the run and adds nothing
        assert results_cli(["load", str(elsewhere.results), "--tracking-uri", other]) == 0
    assert sync(done, other)[1] is False
    client = MlflowClient(tracking_uri=other)
    (copy,) = client.search_runs([client.get_experiment_by_name("codesign").experiment_id])
    def setup(params: dict[str, str]) -> dict[str, str]:  # without where and how it ran
        return {k: v for k, v in params.items() if k.split(".")[0] not in RUNTIME_KEYS}

    assert copy.info.status == "FINISHED" and setup(copy.data.params) == setup(run.data.params)
    assert setup(copy.data.params)["budget"] == "2"
    assert len(client.get_metric_history(copy.info.run_id, "train/cost")) == 2
    assert copy.data.metrics["test/success"] == run.data.metrics["test/success"]
    best = {f.path for f in client.list_artifacts(copy.info.run_id, "best")}
    assert {"best/hand.urdf", "best/hand.png", "best/theta.json"} <= best


@pytest.mark.slow
def test_a_longer_run_continues_a_finished_shorter_one(tmp_path: Path,
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    """``resume=auto`` at budget 4 after a finished budget-2 CMA-ES run of the same setup
    simulates only designs 3 and 4 (and the test), in a new record whose evaluations equal
    a fresh budget-4 run's; the campaign's plan counts the head start, unless the code
    changed or the record's optimizer state does not load here (the job would start
    afresh, and the plan says why); a changed setup, or a run of the same budget, starts
    nothing from it."""
    store, fresh = Store(tmp_path / "here"), Store(tmp_path / "fresh")
    setup = (*SMOKE, "method=cmaes", "batch=1", "seed=2", "resume=auto")
    assert store.app(*setup, "budget=2", out="short") == 0
    (short,) = find(store.results)
    resolved = short.meta["params"]
    job4 = campaign.Job("cmaes-free-s2", str(store.results), "codesign", "-", "cmaes", 4,
                        lineage=lineage_digest({**resolved, "budget": 4}),
                        inputs=short.meta["inputs"],
                        optimizer=lambda: make_optimizer("cmaes", DIM, 2,
                                                         **resolved["method"]["options"]))
    assert job4.head_start() == 2 and replace(job4, budget=2).head_start() == 0
    assert replace(job4, inputs=None).head_start() == 0, "unknown inputs claim nothing"
    assert replace(job4, optimizer=None).head_start() == 0, "an unknown optimizer neither"
    refusing = Store(tmp_path / "refusing")  # a copy of the records, as another machine has
    shutil.copytree(store.results, refusing.results)

    def replays_elsewhere(self: CMAESOptimizer, state: dict) -> None:  # noqa: ARG001
        raise ValueError("the CMA-ES log does not replay to the saved mean")

    with monkeypatch.context() as patch:  # what pycma does under another BLAS thread count
        patch.setattr(CMAESOptimizer, "_load_extra_state", replays_elsewhere)
        why = "its optimizer state does not load here (the CMA-ES log does not replay to " \
              "the saved mean)"
        assert job4.extension() == (short, why) and job4.head_start() == 0
        patch.setattr(job, "Evaluator", _Counting)
        _Counting.designs = 0
        assert refusing.app(*setup, "budget=4", out="refused") == 0
        assert _Counting.designs == 4 + 1, "afresh: all four designs and the test"
        (afresh,) = [r for r in find(refusing.results) if r.id != short.id]
        assert job.EXTENDS_TAG not in afresh.meta["tags"]
    code = {**short.meta["inputs"]["code"], "design/hand.py": "0" * 16}
    edited = replace(job4, inputs={**short.meta["inputs"], "code": code})
    assert edited.head_start() == 0 and edited.extension() == \
        (short, "1 changed (design/hand.py)")
    assert campaign.progress([edited])[0].endswith(
        f"not started (starts afresh: not continuing the finished 2-evaluation record "
        f"{short.id}: 1 changed (design/hand.py))")
    monkeypatch.setattr(job, "Evaluator", _Counting)
    _Counting.designs = 0
    assert store.app(*setup, "budget=4", out="long") == 0
    assert _Counting.designs == 2 + 1  # designs 3 and 4 on the training tasks, one test
    (longer,) = [r for r in find(store.results) if r.id != short.id]
    assert longer.meta["status"] == "FINISHED" and longer.meta["params"]["budget"] == 4
    assert longer.meta["tags"][job.EXTENDS_TAG] == f"{short.id} (2 evaluations)"
    assert longer.records[:2] == short.records
    assert [r.seconds is None for r in longer.records] == [True, True, False, False]
    monkeypatch.undo()
    assert fresh.app(*setup, "budget=4", out="fresh") == 0
    (alone,) = find(fresh.results)
    assert alone.records == longer.records and alone.meta["final"] == longer.meta["final"]
    assert afresh.records == alone.records
    _Counting.designs = 0
    monkeypatch.setattr(job, "Evaluator", _Counting)
    assert store.app(*setup, "budget=4", out="again") == 0  # finished: skipped
    assert store.app(*setup, "budget=2", "seed=3", out="other") == 0  # another seed
    assert _Counting.designs == 2 + 1 and len(find(store.results)) == 3


def test_only_a_budget_independent_method_shares_its_lineage_across_budgets() -> None:
    """Uniform's and CMA-ES's configs at budgets 100 and 200 differ in the budget alone;
    a GP method's do not (its initial design grows with the budget)."""
    register()
    with initialize_config_dir(str(CONF_DIR), version_base="1.3", job_name="test"):
        def lineage(*overrides: str) -> str:
            return lineage_digest(OmegaConf.to_container(compose("config", list(overrides)),
                                                         resolve=True))

        for method in ("uniform", "cmaes_paper", "cmaes"):
            assert lineage(f"method={method}", "budget=100") == \
                lineage(f"method={method}", "budget=200")
        for method in ("bo", "bo_paper", "turbo", "labo"):
            assert lineage(f"method={method}", "budget=100") != \
                lineage(f"method={method}", "budget=200")
        assert lineage("method=uniform", "seed=1") != lineage("method=uniform", "seed=2")


@pytest.mark.slow
def test_report_from_records_equals_report_from_mlflow(store: Store, sweep: Path,
                                                       tmp_path: Path) -> None:
    """The same finished runs, read from their records or from the MLflow store, give the
    same results run by run and the same tables, and ``python -m codesign.report`` writes
    the same tables from either."""
    mlflow = from_experiments(["paper"], store.uri)
    records = from_records(store.results / "paper")
    assert len(records.results) == len(mlflow.results) >= 5
    by_id = {r.run_id: r for r in mlflow.results}
    for ours in records.results:
        theirs = by_id[ours.run_id]
        assert (ours.method, ours.fingers, ours.seed, ours.budget, ours.test, ours.cost) == \
            (theirs.method, theirs.fingers, theirs.seed, theirs.budget, theirs.test, theirs.cost)
        assert np.array_equal(ours.curve, theirs.curve)

    def tables(results: tuple) -> list[str]:
        ordered = sorted(results, key=lambda r: r.run_id)
        return [to_markdown(t) for _, group in split_setups(ordered)
                for t in (table1(group), table2(group)) if t]

    assert tables(records.results) == tables(mlflow.results)

    written = {}
    for name, source in (("records", [str(store.results / "paper")]),
                         ("mlflow", ["paper", "--tracking-uri", store.uri, "--no-mlflow"])):
        written[name] = tmp_path / f"{name}.md"
        assert report([*source, "--out", str(written[name]), "--no-gallery"]) == 0
    text = {k: v.read_text() for k, v in written.items()}
    assert "run records" in text["records"] and "tracking store" in text["mlflow"]
    assert all("## What the runs cost" in t for t in text.values()), "the runs were timed"
    assert [line for line in text["records"].splitlines() if line.startswith("|")] == \
        [line for line in text["mlflow"].splitlines() if line.startswith("|")]


def test_a_key_added_later_keeps_the_old_digests_while_it_behaves_as_before() -> None:
    old = {"method": {"name": "uniform"}, "protocol": {"name": "fast", "overrides": {}},
           "seed": 0, "deadline": 123.0}
    new = {**old, "protocol": {**old["protocol"], "test": None}, "keep_going": True}
    assert config_digest(new) == config_digest(old)
    tested = {**old, "protocol": {**old["protocol"], "test": "paper"}}
    assert config_digest(tested) != config_digest(old)
    assert config_digest({**new, "best_by": "score"}) == config_digest(old)
    assert config_digest({**new, "best_by": "success"}) != config_digest(old)
