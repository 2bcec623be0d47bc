"""A real run killed with SIGKILL mid-way, then resumed: nothing lost, nothing recomputed."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import pytest

from codesign.app.config import REPO_ROOT
from codesign.app.ledger import Ledger
from codesign.app.loop import STATE_ARTIFACT, restore, to_records
from codesign.app.tracking import Run
from codesign.optim import make_optimizer
from codesign.sim import Evaluation

from .conftest import SMOKE, Store

BUDGET, KILL_AFTER = 10, 4


def _ledger(store: Store, run_id: str, tmp: Path) -> list[dict]:
    """The run's recorded evaluations, from its ledger artifacts."""
    folder = Path(store.client.download_artifacts(run_id, "ledger", str(tmp)))
    records = []
    for path in sorted(folder.glob("batch-*.json")):
        records += json.loads(path.read_text())["records"]
    return records


@pytest.mark.slow
def test_sigkill_then_resume_continues_the_same_run(store: Store, tmp_path: Path) -> None:
    out = store.root / "killed"
    command = [sys.executable, "-m", "codesign", *SMOKE, "method=cmaes", f"budget={BUDGET}",
               "tracking.experiment=resume", f"tracking.uri={store.uri}", f"hydra.run.dir={out}"]
    job = subprocess.Popen(command, cwd=REPO_ROOT, stdout=subprocess.DEVNULL,
                           stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120
        while not (out / "run.json").exists() and time.monotonic() < deadline:
            time.sleep(0.2)
        run_id = json.loads((out / "run.json").read_text())["run_id"]
        while time.monotonic() < deadline and job.poll() is None:
            if len(store.client.get_metric_history(run_id, "train/cost")) >= KILL_AFTER:
                break
            time.sleep(0.1)
        job.kill()  # SIGKILL: no handler runs
    finally:
        job.kill()
        job.wait()
    assert job.returncode == -9, "the run was killed before it finished"
    assert store.client.get_run(run_id).info.status == "RUNNING"
    before = _ledger(store, run_id, tmp_path / "before")
    assert KILL_AFTER <= len(before) < BUDGET

    assert store.app(f"resume={run_id}", out="resumed") == 0
    run = store.client.get_run(run_id)
    assert run.info.status == "FINISHED" and run.data.tags["method"] == "cmaes"
    steps = [m.step for m in store.client.get_metric_history(run_id, "train/cost")]
    assert sorted(steps) == list(range(1, BUDGET + 1)), "each evaluation logged exactly once"
    after = _ledger(store, run_id, tmp_path / "after")
    assert [r["evaluation"] for r in after] == list(range(1, BUDGET + 1))
    assert after[:len(before)] == before, "recorded evaluations are kept, not recomputed"
    assert "test/success" in run.data.metrics


def test_restore_without_optimizer_state_replays_the_ledger(store: Store, tmp_path: Path) -> None:
    """No state saved (or an unreadable one): the recorded batches are re-told in order,
    missing metrics are logged, and a seeded optimizer ends where it was."""
    run = Run.start(store.uri, "restore", "replay", {})
    original, ledger = make_optimizer("uniform", 185, 3), Ledger(tmp_path / "written")
    for first in (1, 3):
        X = original.ask(2)
        evals = [Evaluation(x, None, 1.0, 3, (2, 2, 2), "rejected", ()) for x in X]
        run.log_artifact(ledger.append(to_records(X, evals, first, ["power", "pinch"])), "ledger")
        original.tell(X, [None, None])
    (tmp_path / "state.pkl").write_bytes(b"\x80truncated")
    run.log_artifact(tmp_path / "state.pkl", str(Path(STATE_ARTIFACT).parent))

    fresh = make_optimizer("uniform", 185, 3)
    restored = restore(run, fresh, tmp_path / "staging")
    assert restored.records == ledger.records
    assert sorted(run.metric_steps("train/cost")) == [1, 2, 3, 4]
    assert (fresh.ask(2) == original.ask(2)).all()
