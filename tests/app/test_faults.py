"""Fault injection: a seeded run SIGKILLed at several points and resumed each time ends as
the same run left alone; two runs started together into one fresh store, and a sweep
with parallel jobs, keep their files apart."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from mlflow.tracking import MlflowClient

from codesign.app.tracking import ensure_experiment
from codesign.run.faults import fingerprint, run_chain

from .conftest import CHEAP_TRIALS, Store

REPO_ROOT = Path(__file__).resolve().parents[2]  # the checkout

SEEDED = ("taskset=smoke", *CHEAP_TRIALS, "executor=serial", "method=uniform", "budget=4",
          "batch=1", "seed=3")


def _in_process(store: Store, args: list[str]) -> int:
    """``python -m codesign args`` in this process (the store's URI, the job folder in args)."""
    where = "hydra.run.dir="
    out = next(a.removeprefix(where) for a in args if a.startswith(where))
    return store.app(*(a for a in args if not a.startswith((where, "tracking.uri="))), out=out)


@pytest.mark.slow
def test_killed_at_many_points_and_resumed_equals_left_alone(store: Store,
                                                             tmp_path: Path) -> None:
    """Kills between the evaluation and the tell, mid-upload of the optimizer state (which
    is also mid-state-save) and mid-trial; 0 lost, 0 recomputed, 0 duplicated."""
    experiment = ("tracking.experiment=faults",)
    assert store.app(*SEEDED, *experiment, out="faults-alone") == 0
    alone = fingerprint(store.uri, store.run_id("faults-alone"), tmp_path / "alone")

    chain = run_chain([*SEEDED, *experiment], store.uri,
                      ["recorded:2", "state-upload:1", "step:200"], tmp_path,
                      finish=lambda args: _in_process(store, args))
    assert chain.kills == [("recorded:2", True), ("state-upload:1", True), ("step:200", True)]
    assert (chain.lost, chain.recomputed) == (0, 0)
    assert sum(chain.evaluated) == 4, "each evaluation simulated and recorded once"
    resumed = fingerprint(store.uri, chain.run_id, tmp_path / "resumed")
    assert resumed["owners"] == [chain.run_id]
    assert alone["owners"] == [store.run_id("faults-alone")]
    for key in ("status", "records", "metrics", "best_theta", "best_score"):
        assert resumed[key] == alone[key], key
    assert [r["evaluation"] for r in resumed["records"]] == [1, 2, 3, 4]
    assert all(len({s for s, _ in h}) == len(h) for h in resumed["metrics"].values()), \
        "no metric step logged twice"


@pytest.mark.slow
def test_a_run_told_its_re_scores_resumes_as_left_alone(store: Store, tmp_path: Path) -> None:
    """TuRBO told re-scores under ``fast`` (``protocol.rescore``), killed between a batch's
    record and its tell: the resume tells that batch's re-scores again and goes on as the
    run left alone, re-scoring nothing twice."""
    args = ["taskset=smoke", *CHEAP_TRIALS, "executor=serial", "method=turbo",
            "method.options.n_init=2", "method.options.num_restarts=2",
            "method.options.raw_samples=64", "budget=6", "batch=2", "seed=1",
            "protocol.rescore=fast", "tracking.experiment=faults-rescore"]
    assert store.app(*args, out="rescore-alone") == 0
    alone = fingerprint(store.uri, store.run_id("rescore-alone"), tmp_path / "alone")
    assert sum(r["rescore"] is not None for r in alone["records"]) >= 2
    chain = run_chain(args, store.uri, ["recorded:2"], tmp_path,
                      finish=lambda a: _in_process(store, a))
    assert chain.kills == [("recorded:2", True)] and (chain.lost, chain.recomputed) == (0, 0)
    resumed = fingerprint(store.uri, chain.run_id, tmp_path / "resumed")
    for key in ("status", "records", "best_theta", "best_score"):
        assert resumed[key] == alone[key], key


def test_processes_creating_one_fresh_store_at_once(tmp_path: Path) -> None:
    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    code = f"from codesign.app.tracking import ensure_experiment as e; print(e({uri!r}, 'x'))"
    jobs = [subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True) for _ in range(4)]
    outs = [job.communicate(timeout=900) for job in jobs]  # a hang guard
    assert [job.returncode for job in jobs] == [0] * 4, [err[-500:] for _, err in outs]
    assert len({out.strip() for out, _ in outs}) == 1, "one experiment, the same for all"
    assert ensure_experiment(uri, "x") == outs[0][0].strip()


def _own_files(uri: str, folders: list[Path], scratch: Path) -> list[str]:
    """The run ids of ``folders`` after checking each run's ledger and best design are its own."""
    client = MlflowClient(tracking_uri=uri)
    ids = []
    for folder in folders:
        record = json.loads((folder / "run.json").read_text())
        run_id = record["run_id"]
        assert folder.name == run_id and client.get_run(run_id).info.status == "FINISHED"
        ledger = Path(client.download_artifacts(run_id, "ledger", str(scratch / run_id)))
        batches = [json.loads(p.read_text()) for p in sorted(ledger.glob("batch-*.json"))]
        assert {b["run_id"] for b in batches} == {run_id}
        thetas = [r["theta"] for b in batches for r in b["records"]]
        best = json.loads(Path(client.download_artifacts(run_id, "best/theta.json",
                                                         str(scratch / run_id))).read_text())
        assert best["run_id"] == run_id and best["theta"] in thetas
        ids.append(run_id)
    return ids


@pytest.mark.slow
def test_two_runs_started_together_into_one_fresh_store(tmp_path: Path) -> None:
    """Same job folder (as two runs started in the same second get), same fresh store."""
    uri, out = f"sqlite:///{tmp_path / 'mlflow.db'}", tmp_path / "job"
    jobs = [subprocess.Popen([sys.executable, "-m", "codesign", *SEEDED[:-2], "budget=1",
                              f"seed={seed}", f"tracking.uri={uri}", f"hydra.run.dir={out}"],
                             cwd=REPO_ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True) for seed in (0, 1)]
    outs = [job.communicate(timeout=900) for job in jobs]  # a hang guard
    assert [job.returncode for job in jobs] == [0, 0], [err[-1500:] for _, err in outs]
    folders = sorted(p.parent for p in out.glob("runs/*/run.json"))
    assert len(folders) == 2, "each run has its own folder"
    ids = _own_files(uri, folders, tmp_path / "scratch")
    seeds = {MlflowClient(tracking_uri=uri).get_run(i).data.tags["seed"] for i in ids}
    assert seeds == {"0", "1"}


@pytest.mark.slow
def test_sweep_with_parallel_jobs(tmp_path: Path) -> None:
    """Two jobs at once in joblib's worker processes, into a fresh store."""
    store = Store(tmp_path)
    assert store.app(*SEEDED[:-2], "budget=1", "seed=0,1", "hydra/launcher=joblib",
                     "hydra.launcher.n_jobs=2", out="sweep", sweep=True) == 0
    folders = sorted(p.parent for p in (tmp_path / "sweep").glob("*/runs/*/run.json"))
    assert sorted(f.parent.parent.name for f in folders) == ["0", "1"]
    _own_files(store.uri, folders, tmp_path / "scratch")
