"""Who may write a run: the lease, refusing finished runs, and a clean stop on SIGTERM."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from codesign.app.lease import (
    HEARTBEAT_TAG,
    LEASE_S,
    OWNER_TAG,
    Lease,
    Owner,
    RunHeld,
    Stopped,
    StopSignals,
    holder,
)
from codesign.app.tracking import Run

from .conftest import CHEAP_TRIALS, Store

REPO_ROOT = Path(__file__).resolve().parents[2]  # the checkout

#: Seconds after which a test counts a process as hung: a guard, never a verdict on speed.
HANG_S = 900
FAST_UNIFORM = ("taskset=smoke", *CHEAP_TRIALS, "executor=serial", "method=uniform", "batch=1")


def test_holder_is_a_live_process_or_a_fresh_heartbeat() -> None:
    here = Owner.parse(f"{os.uname().nodename} {os.getpid()} t1")
    now = time.time()
    beat = {HEARTBEAT_TAG: str(now - 5)}
    assert holder({OWNER_TAG: str(here), **beat}, now) == (here, 5)
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    assert holder({OWNER_TAG: f"{here.host} {dead.pid} t2", **beat}, now) is None
    elsewhere = {OWNER_TAG: "other-host 1 t3"}
    assert holder({**elsewhere, **beat}, now) is not None
    assert holder({**elsewhere, HEARTBEAT_TAG: str(now - LEASE_S - 1)}, now) is None
    assert holder({**elsewhere}, now) is None and holder({}, now) is None


def test_a_second_claim_is_refused_until_the_first_is_released(store: Store) -> None:
    run = Run.start(store.uri, "lease", "claimed", {})
    first, second = Lease(run, settle_s=0.0), Lease(run, settle_s=0.0)
    with first:
        with pytest.raises(RunHeld, match=f"held by process {os.getpid()} on this machine"):
            second.claim()
    assert OWNER_TAG not in run.tags
    with second:
        with pytest.raises(RunHeld):
            first.check()  # the first can no longer record a batch
        second.check()


@pytest.fixture(scope="module")
def uniform_run(store: Store) -> str:
    """A finished 2-evaluation uniform run."""
    assert store.app(*FAST_UNIFORM, "budget=2", "seed=5", "tracking.experiment=lease",
                     out="lease-uniform") == 0
    return store.run_id("lease-uniform")


def test_a_finished_run_is_refused_unless_asked(store: Store, uniform_run: str,
                                                capsys: pytest.CaptureFixture) -> None:
    assert store.app(f"resume={uniform_run}", out="again") == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"codesign: error: resume: run {uniform_run} is FINISHED; add "
                   "resume_finished=true to make its final artifacts again"]
    assert store.client.get_run(uniform_run).info.status == "FINISHED"


def test_a_run_held_by_a_live_process_is_refused(store: Store, uniform_run: str,
                                                 capsys: pytest.CaptureFixture) -> None:
    other = subprocess.Popen([sys.executable, "-c", f"import time; time.sleep({HANG_S})"])
    run = Run(store.uri, uniform_run)
    try:
        run.set_tags({OWNER_TAG: f"{os.uname().nodename} {other.pid} abc",
                      HEARTBEAT_TAG: str(time.time())})
        assert store.app(f"resume={uniform_run}", "resume_finished=true", out="held") == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and f"is held by process {other.pid} on this machine" in err[0]
        assert run.tags[OWNER_TAG].startswith(f"{os.uname().nodename} {other.pid} ")
    finally:
        other.kill()
        other.wait()
        run.delete_tag(OWNER_TAG)


def test_resume_finished_makes_the_final_artifacts_again_without_duplicates(
        store: Store, uniform_run: str) -> None:
    """Asked explicitly, a FINISHED run is finalized again: no metric is logged twice."""
    before = store.client.get_run(uniform_run).data.metrics
    assert store.app(f"resume={uniform_run}", "resume_finished=true", out="refinalized") == 0
    run = store.client.get_run(uniform_run)
    assert run.info.status == "FINISHED" and run.data.metrics == before
    for key in run.data.metrics:
        steps = [m.step for m in store.client.get_metric_history(uniform_run, key)]
        assert len(steps) == len(set(steps)), key


@pytest.mark.slow
def test_sigterm_stops_between_batches_and_marks_the_run(store: Store, tmp_path: Path) -> None:
    """SIGTERM once the third batch is evaluated, before any of it is recorded (sent by the
    run itself at that point, so whatever the machine's speed): the run stops there with
    the two batches before it fully recorded, KILLED, and says how to continue."""
    out = tmp_path / "job"
    command = [sys.executable, "-m", "codesign.run.faults", "evaluated:3:term", "--",
               *FAST_UNIFORM, "budget=50", "seed=6", "tracking.experiment=lease",
               f"tracking.uri={store.uri}", f"hydra.run.dir={out}"]
    job = subprocess.run(command, cwd=REPO_ROOT, capture_output=True, text=True,
                         timeout=HANG_S)
    assert job.returncode == 128 + signal.SIGTERM, job.stderr[-2000:]
    run_id = json.loads(next(out.glob("runs/*/run.json")).read_text())["run_id"]
    last = job.stderr.strip().splitlines()[-1]
    assert last == (f"codesign: stopped by SIGTERM: run {run_id} keeps 2 of 50 evaluations "
                    "(a batch in progress is dropped); continue it with: "
                    f"python -m codesign resume={run_id}")
    run = Run(store.uri, run_id)
    assert run.status == "KILLED" and OWNER_TAG not in run.tags
    steps = sorted(m.step for m in store.client.get_metric_history(run_id, "train/cost"))
    assert steps == [1, 2], "every kept batch fully recorded"
    state = json.loads(Path(store.client.download_artifacts(
        run_id, "optimizer/state.json", str(tmp_path))).read_text())
    assert state["evaluations"] == 2, "the optimizer's state is that of the last batch"


def test_a_bad_fault_point_is_refused(capsys: pytest.CaptureFixture) -> None:
    from codesign.run import faults

    assert faults.main(["ledger-upload:1:term"]) == 2
    assert faults.main(["told:1:kill"]) == 2
    err = capsys.readouterr().err.splitlines()
    assert err[0] == ("codesign.run.faults: error: ledger-upload:1:term: an upload point only "
                      "kills; term works at step, evaluated, recorded, told")
    assert err[1].startswith("usage: python -m codesign.run.faults POINT:N[:term] -- ")


def test_signals_are_held_while_a_batch_is_recorded() -> None:
    """SIGTERM inside ``held`` waits for the block's end; outside it stops at once; in the
    job's last block it is dropped (the run is already finished); the handlers the
    process had before are put back (not SIG_DFL: Ray, in an earlier test of this
    process, leaves its own)."""
    recorded = []
    before = {s: signal.getsignal(s) for s in (signal.SIGTERM, signal.SIGINT)}
    with StopSignals() as signals:
        with pytest.raises(Stopped) as stop:
            with signals.held():
                os.kill(os.getpid(), signal.SIGTERM)
                recorded.append("batch")
        assert stop.value.signum == signal.SIGTERM and recorded == ["batch"]
        with signals.held(last=True):
            os.kill(os.getpid(), signal.SIGINT)
        with pytest.raises(Stopped):
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(1)
    assert {s: signal.getsignal(s) for s in before} == before
