"""Restoring a run's ledger and optimizer: what a resume trusts and what it refuses."""

from __future__ import annotations

import pickle
from pathlib import Path

import numpy as np

from codesign.app import state as state_file
from codesign.app.ledger import Ledger
from codesign.app.loop import PICKLED_STATE, STATE_ARTIFACT, _save_state, restore, to_records
from codesign.app.tracking import Run
from codesign.optim import make_optimizer
from codesign.sim import Evaluation

from .conftest import Store


class _Planted:
    """Unpickling this runs ``Path.touch`` on a marker: code run by loading a state."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self) -> tuple:
        return (Path.touch, (self.marker,))


def _two_batches(run: Run, folder: Path) -> tuple:
    """A seeded uniform optimizer told two recorded batches (its run's ledger artifacts)."""
    original, ledger = make_optimizer("uniform", 185, 3), Ledger(folder, run.run_id)
    for first in (1, 3):
        X = original.ask(2)
        evals = [Evaluation(x, None, 1.0, 3, (2, 2, 2), "rejected", ()) for x in X]
        run.log_artifact(ledger.append(to_records(X, evals, first, ["power", "pinch"])), "ledger")
        original.tell(X, [None, None])
    return original, ledger


def test_a_pickled_state_is_never_loaded(store: Store, tmp_path: Path) -> None:
    """A state.pkl planted in the artifact store (as runs before JSON state had) runs no
    code: the resume replays the ledger instead, and a seeded optimizer ends where it was."""
    run = Run.start(store.uri, "restore", "planted", {})
    original, ledger = _two_batches(run, tmp_path / "written")
    marker = tmp_path / "pwned"
    planted = tmp_path / "state.pkl"
    planted.write_bytes(pickle.dumps({"evaluations": 4, "state": _Planted(marker)}))
    run.log_artifact(planted, str(Path(PICKLED_STATE).parent))

    fresh = make_optimizer("uniform", 185, 3)
    restored = restore(run, fresh, tmp_path / "staging")
    assert not marker.exists(), "loading the state ran code"
    assert restored.records == ledger.records
    assert (fresh.ask(2) == original.ask(2)).all()


def test_restore_replays_after_a_truncated_state(store: Store, tmp_path: Path) -> None:
    """A state upload cut short: the batches are re-told in order, missing metrics logged."""
    run = Run.start(store.uri, "restore", "replay", {})
    original, ledger = _two_batches(run, tmp_path / "written")
    _save_state(run, original, 4, tmp_path)
    state_file = tmp_path / Path(STATE_ARTIFACT).name
    state_file.write_text(state_file.read_text()[:50])
    run.log_artifact(state_file, str(Path(STATE_ARTIFACT).parent))

    fresh = make_optimizer("uniform", 185, 3)
    restored = restore(run, fresh, tmp_path / "staging")
    assert restored.records == ledger.records
    assert sorted(run.metric_steps("train/cost")) == [1, 2, 3, 4]
    assert (fresh.ask(2) == original.ask(2)).all()


def test_state_of_another_run_or_off_a_batch_boundary_is_not_used(store: Store,
                                                                    tmp_path: Path) -> None:
    """Either would put the optimizer somewhere the ledger does not lead: it is replayed."""
    run = Run.start(store.uri, "restore", "foreign", {})
    original, _ = _two_batches(run, tmp_path / "written")
    elsewhere = make_optimizer("uniform", 185, 3)
    elsewhere.load_state_dict(original.state_dict())
    elsewhere.ask(5)  # a state that would ask other designs next
    expected = original.ask(2)
    other = Run.start(store.uri, "restore", "other", {})
    for owner, told in ((other, 4), (run, 3)):
        _save_state(owner, elsewhere, told, tmp_path)
        run.log_artifact(tmp_path / Path(STATE_ARTIFACT).name, str(Path(STATE_ARTIFACT).parent))
        fresh = make_optimizer("uniform", 185, 3)
        restore(run, fresh, tmp_path / f"staging-{told}")
        assert (fresh.ask(2) == expected).all(), "replayed, not loaded"


def test_a_state_refused_partway_leaves_the_optimizer_fresh(store: Store,
                                                             tmp_path: Path) -> None:
    """CMA-ES replays its log into pycma before it compares the mean it reaches with the
    saved one (which other BLAS threads move in the last bits). A refused state must not
    leave that replay behind: the ledger's replay would tell its populations twice."""
    run = Run.start(store.uri, "restore", "refused", {})
    original = make_optimizer("cmaes", 185, 3, popsize=4)
    ledger = Ledger(tmp_path / "w", run.run_id)
    for first in (1, 3):
        X = original.ask(2)
        evals = [Evaluation(x, -float(first + i), 1.0, 3, (2, 2, 2), None, ())
                 for i, x in enumerate(X)]
        batch = to_records(X, evals, first, ["power", "pinch"])
        run.log_artifact(ledger.append(batch), "ledger")
        original.tell(X, [r.score for r in batch], np.array([r.successes for r in batch]))
    state = original.state_dict()
    assert len(state["log"]) == 1, "one full population told, so the load replays it"
    state["es_mean"] = state["es_mean"] + 1e-12  # a mean this log does not reach
    text = state_file.dumps(run.run_id, 4, state)
    (tmp_path / Path(STATE_ARTIFACT).name).write_text(text)
    run.log_artifact(tmp_path / Path(STATE_ARTIFACT).name, str(Path(STATE_ARTIFACT).parent))

    fresh = make_optimizer("cmaes", 185, 3, popsize=4)
    restore(run, fresh, tmp_path / "staging")
    assert len(fresh.state_dict()["log"]) == 1, "the population was told once"
    assert np.array_equal(fresh.mean, original.mean)
    assert np.array_equal(fresh.ask(2), original.ask(2))


def test_a_batch_of_another_run_ends_the_ledger(tmp_path: Path) -> None:
    ours, theirs = Ledger(tmp_path, "run-a"), Ledger(tmp_path / "b", "run-b")
    evals = [Evaluation(np.zeros(185), None, 1.0, 3, (2, 2, 2), "rejected", ())]
    ours.append(to_records(np.zeros((1, 185)), evals, 1, ["power"]))
    theirs.append(to_records(np.zeros((1, 185)), evals, 1, ["power"]))
    crossed = theirs.append(to_records(np.ones((1, 185)), evals, 2, ["power"]))
    crossed.replace(tmp_path / crossed.name)  # another run's file uploaded into ours
    (tmp_path / ".batch-000003.json.x1.tmp").write_text("{")  # left by a kill
    loaded = Ledger.load(tmp_path, "run-a")
    assert [r.evaluation for r in loaded] == [1]
    assert sorted(p.name for p in tmp_path.iterdir() if p.is_file()) == ["batch-000001.json"]
