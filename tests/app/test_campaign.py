"""The campaign runner: a Hydra sweep stopped at its deadline between batches, then
continued to the end from its records (finished runs skipped)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from codesign import campaign
from codesign.app.ledger import Record
from codesign.design.layout import DIM, LAYOUT
from codesign.results.describe import NOTE_TAG, of_record
from codesign.results.record import DIGEST_TAG, RunRecord
from codesign.results.store import find_run
from codesign.run import job

from .conftest import SMOKE, Store

REPO_ROOT = Path(__file__).resolve().parents[2]  # the checkout


def test_durations_and_a_bad_deadline(capsys: pytest.CaptureFixture) -> None:
    assert [campaign.parse_duration(t) for t in ("90", "45s", "30m", "1h30m", "1d")] == \
        [90, 45, 1800, 5400, 86400]
    assert campaign.main(["--deadline", "soon", "method=uniform"]) == 2
    assert capsys.readouterr().err.strip() == (
        "codesign.campaign: error: --deadline 'soon' is not a duration; use e.g. 90, 45s, "
        "30m, 2h, 1h30m or 1d")


@pytest.mark.slow
def test_a_sweep_stops_at_its_deadline_and_continues(tmp_path: Path,
                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    """Two runs of budget 2 (batches of 1): the first call's deadline passes after each
    run's first batch; the second call continues both from their records to the end; a
    third finds them finished and simulates nothing."""
    store = Store(tmp_path)
    sweep = [*SMOKE, "method=uniform", "seed=0,1", "budget=2", "batch=1",
             f"results_dir={store.results}", f"tracking.uri={store.uri}"]
    jobs = campaign.sweep_jobs(sweep)
    assert [j.name for j in jobs] == ["uniform-free-s0", "uniform-free-s1"]
    assert all(line.endswith("not started") for line in campaign.progress(jobs))
    deadline = time.time() + 3600
    argv = campaign.command(jobs[1], deadline, tmp_path / "queue", 7)
    assert argv[1:4] == ["-m", "codesign", "-m"] and argv[-2:] == [
        f"hydra.sweep.dir={tmp_path / 'queue'}", "hydra.sweep.subdir=7"]
    assert argv[4:-2] == campaign.job_overrides(jobs[1], deadline)
    assert {"seed=1", "resume=auto", "keep_going=true", "executor=serial",
            f"deadline={deadline:.3f}"} <= set(argv)

    def call(out: str) -> list[int]:
        """Each job as the campaign runs it, one after the other, in this process."""
        return [store.app(*campaign.job_overrides(j, deadline), out=f"{out}/{j.name}", sweep=True)
                for j in jobs]

    passed = iter([False, True, False, True])  # each job: not at its start, then after a batch
    with monkeypatch.context() as patched:
        patched.setattr(job, "_past", lambda deadline: next(passed))
        assert call("call1") == [0, 0]
    stopped = [j.record() for j in jobs]
    assert [(r.meta["status"], r.meta["stopped"], len(r.records)) for r in stopped] == \
        [("KILLED", "deadline", 1)] * 2
    assert all(" 1/2 " in line and " s/design  KILLED (deadline)" in line
               for line in campaign.progress(jobs))
    assert all(r.records[0].seconds > 0 for r in stopped)  # each batch's wall time, kept
    assert campaign.time_left(jobs).startswith("2 evaluations left in 2 runs: about ")
    for record in stopped:  # the UI shows how far each stopped run came
        run = find_run(store.uri, record.meta["experiment"], record.id)
        assert run is not None and run.client.get_run(run.run_id).data.tags[NOTE_TAG] == \
            of_record(record)
        assert "| budget reached | 1 of 2 evaluations (KILLED) |" in of_record(record)

    assert call("call2") == [0, 0]
    done = [j.record() for j in jobs]
    assert all(r.finished and len(r.records) == 2 for r in done)
    assert all(j.inputs == r.meta["inputs"] for j, r in zip(jobs, done, strict=True)), \
        "the plan's view of the files a run reads is the run's"
    assert campaign.time_left(jobs) is None
    assert [r.records[:1] for r in done] == [r.records for r in stopped]
    assert {r.folder for r in done} == {r.folder for r in stopped}

    def refuse(*args: object, **kwargs: object) -> None:
        raise AssertionError("a finished run was simulated again")

    monkeypatch.setattr(job, "Evaluator", refuse)
    assert call("call3") == [0, 0]
    assert [j.record().meta["updated"] for j in jobs] == [r.meta["updated"] for r in done]


@pytest.mark.slow
def test_a_refused_job_stops_a_sweep_unless_keep_going(tmp_path: Path,
                                                       capsys: pytest.CaptureFixture) -> None:
    """Job 0 resumes a run that does not exist: without ``keep_going`` the sweep stops
    there (status 2, one line); with it, job 0's line names the job and job 1 runs."""
    store = Store(tmp_path)
    sweep = [*SMOKE, "method=uniform", "budget=1", "batch=1", "resume=bogus,null"]
    assert store.app(*sweep, out="stop", sweep=True) == 2
    assert capsys.readouterr().err.strip().splitlines()[-1] == \
        f"codesign: error: resume: no MLflow run 'bogus' in {store.uri}"
    assert campaign.sweep_jobs([*sweep[:-1], f"results_dir={store.results}"])[0].record() is None

    assert store.app(*sweep, "keep_going=true", out="go", sweep=True) == 0
    said = [line for line in capsys.readouterr().err.splitlines() if "error" in line]
    assert len(said) == 1 and said[0].startswith("codesign: error: job 0 (")
    assert said[0].endswith(f"): resume: no MLflow run 'bogus' in {store.uri}; the sweep goes on")
    (record,) = [j.record() for j in campaign.sweep_jobs([*sweep[:-1],
                                                          f"results_dir={store.results}"])]
    assert record is not None and record.finished and len(record.records) == 1


def test_a_sweeps_jobs_keep_the_methods_label_apart() -> None:
    """LABO and LABO (paper) share an optimizer (``labo``), not a pace: the time left
    takes each label's median."""
    jobs = campaign.sweep_jobs(["experiment=table1", "budget=100"])
    assert len(jobs) == 27 and {j.method for j in jobs} == {
        "uniform", "cmaes_paper", "bo_paper", "labo_paper", "bo", "turbo", "labo", "tpe", "ngopt"}


def _theta(fingers: int) -> tuple[float, ...]:
    """A design vector of ``fingers`` (2, 4 or 6) fingers, 0.5 elsewhere."""
    theta = np.full(DIM, 0.5)
    theta[LAYOUT.slice("n_fingers")] = {2: 0.0, 4: 0.5, 6: 1.0}[fingers]
    return tuple(theta)


def _timed(*seconds: float | None, fingers: int = 4, first: int = 1) -> list[tuple[Record, ...]]:
    """One batch per design from evaluation ``first`` on, each of ``fingers`` fingers, timed
    at ``seconds`` (None: untimed)."""
    return [(Record(evaluation=first + i, theta=_theta(fingers), score=0.0, cost=1.0,
                    rejection=None, successes=(1,), success={"overall": 1.0}, seconds=s),)
            for i, s in enumerate(seconds)]


def _record(job: campaign.Job, batches: list[tuple[Record, ...]], status: str) -> None:
    """``job``'s record of ``batches`` under its ``results_dir``."""
    taskset, protocol = job.tasks.split("/")
    tags = {DIGEST_TAG: job.digest, "method": job.method, "fingers": str(job.fingers or "free"),
            "taskset": taskset, "protocol": protocol}
    record = RunRecord.new(Path(str(job.results_dir)) / job.experiment / job.name, job.name,
                           name=job.name, experiment=job.experiment,
                           params={"budget": job.budget}, tags=tags)
    record.checkpoint(batches, None)
    record.save(status=status)


def test_the_time_left_is_each_methods_measured_seconds_per_design(tmp_path: Path) -> None:
    """bo measured 30, 40 and 500 s a design (a one-off batch: median 40), too few to be
    its run's or its method's own pace, and has 7 of 10 left; uniform's run is not started,
    its method untimed: both take the task set's median (40 s), 680 s in all; a finished run
    counts nothing. (Means would give 3,230 s.)"""
    jobs = [campaign.Job(f"{m}-s{i}", str(tmp_path), "t", f"{m}{i}", m, 10, None, "quick/fast")
            for m, i in (("bo", 0), ("bo", 1), ("uniform", 0))]
    _record(jobs[0], _timed(30.0, 500.0, 40.0), "KILLED")
    _record(jobs[1], _timed(*[None] * 10), "FINISHED")
    assert campaign.time_left(jobs) == (
        "17 evaluations left in 2 runs: about 0.2 core-hours at the median seconds per "
        "design of its task set's (2 runs); the novel-object trials at the end of each run "
        "come on top")
    assert campaign.time_left(jobs[1:2]) is None


def test_a_fixed_finger_count_takes_the_pace_its_hands_were_recorded_at(tmp_path: Path) -> None:
    """Table 1's free bo run recorded 2-finger designs at 10 s and 6-finger ones at 100 s
    (and on the full task set, 6-finger ones at 1,000 s). A LABO sweep of fixed counts: 6
    fingers, not started, takes 100 s for its 10 (1,000 s); 2 fingers has timed 10 of its
    own at 30 s, its pace for the 10 left (300 s); 4 fingers has no recorded 4-finger
    design and takes its method's median, 30 s (300 s)."""
    def job(name: str, experiment: str, method: str, budget: int, fingers: int | None,
            tasks: str = "quick/fast") -> campaign.Job:
        return campaign.Job(name, str(tmp_path), experiment, name, method, budget, fingers, tasks)

    _record(job("bo-free-s0", "table1", "bo", 20, None),
            _timed(*[10.0] * 10, fingers=2) + _timed(*[100.0] * 10, fingers=6, first=11),
            "FINISHED")
    _record(job("bo-free-full", "table1", "bo", 10, None, "full/fast"),
            _timed(*[1000.0] * 10, fingers=6), "FINISHED")
    jobs = [job(f"labo-{n}-s0", "fingers", "labo", budget, n)
            for n, budget in ((6, 10), (2, 20), (4, 10))]
    _record(jobs[1], _timed(*[30.0] * 10, fingers=2), "KILLED")
    pools = campaign.recorded_paces(str(tmp_path))
    assert {k: sorted(s) for k, s in pools.items()} == {
        ("quick/fast", "bo", 2): [10.0] * 10, ("quick/fast", "bo", 6): [100.0] * 10,
        ("full/fast", "bo", 6): [1000.0] * 10, ("quick/fast", "labo", 2): [30.0] * 10}
    assert campaign.time_left(jobs) == (
        "30 evaluations left in 3 runs: about 0.4 core-hours at the median seconds per "
        "design of its finger count's (1 run), its own (1 run), its method's (1 run); the "
        "novel-object trials at the end of each run come on top")


def test_a_plan_prints_the_progress_and_the_time_left_and_runs_nothing(
        tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    """``--plan`` before anything is timed says so; once job 0 has timed a design (5 s),
    the 3 evaluations left are planned at it; no run is started either time."""
    sweep = [*SMOKE, "method=uniform", "seed=0,1", "budget=2", f"results_dir={tmp_path}"]
    assert campaign.main(["--plan", *sweep]) == 0
    printed = capsys.readouterr().out.splitlines()
    assert printed[0] == "codesign.campaign: 2 runs" and printed[1].endswith("not started")
    assert printed[-1] == "codesign.campaign: no design timed yet: no estimate"
    first = campaign.sweep_jobs(sweep)[0]
    _record(first, _timed(5.0), "KILLED")
    assert campaign.main(["--plan", *sweep]) == 0
    assert capsys.readouterr().out.splitlines()[-1] == (
        "codesign.campaign: 3 evaluations left in 2 runs: about 0.0 core-hours at the median "
        "seconds per design of its task set's (2 runs); the novel-object trials at the end "
        "of each run come on top")
    assert [path.parent.name for path in tmp_path.rglob("record.json")] == [first.name]


def test_each_run_gets_one_thread_unless_the_user_chose() -> None:
    env = campaign.child_environment({"PATH": "/bin", "MKL_NUM_THREADS": "4"})
    assert env == {"PATH": "/bin", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "4",
                   "OPENBLAS_NUM_THREADS": "1"}


def test_the_plan_loads_a_record_state_with_the_blas_threads_of_a_job(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """A job gets OPENBLAS_NUM_THREADS from ``child_environment`` (1 unless the user set
    it); the plan's check that a record's state loads runs with as many."""
    monkeypatch.delenv("OPENBLAS_NUM_THREADS", raising=False)
    assert campaign.job_blas_threads() == 1
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "3")
    assert campaign.job_blas_threads() == 3
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "")
    assert campaign.job_blas_threads() == 1


_QUICK_MANIFEST = ("import json, sys; from codesign.app.inputs import taskset_manifest; "
                   "from codesign.sim import load_taskset; "
                   "print(json.dumps(taskset_manifest(load_taskset('quick', 0, "
                   "cache_dir=sys.argv[1], world=sys.argv[2]))))")


#: numpy capped at AVX2 (x86-64-v3): the names of numpy >= 2.3 and of older numpy; numpy
#: ignores names it does not dispatch, and on a CPU without AVX-512 the cap changes nothing.
NO_AVX512 = ("X86_V4 AVX512_ICL AVX512_SPR AVX512F AVX512CD AVX512_KNL AVX512_KNM AVX512_SKX "
             "AVX512_CLX AVX512_CNL")


def test_the_quick_set_has_the_same_bytes_on_every_cpu_and_in_the_committed_runs(
        tmp_path: Path) -> None:
    """The quick task set generated afresh twice, once with numpy capped at AVX2 and once
    with every kernel this CPU has (AVX-512 where it has it), has the same digest per task,
    and it is the digest every committed run of world v2 recorded: object files are written
    in a canonical form (no negative zero), whatever kernels numpy picked."""
    from codesign.results.record import find

    quick = {"name": "quick", "path": None, "seed": 0, "world": {}}
    recorded = [r.meta["inputs"]["taskset"] for r in find(REPO_ROOT / "results")
                if r.meta["params"]["taskset"] == quick
                and r.meta["params"].get("world", "v2") == "v2"]
    made = []
    for cap, folder in ((NO_AVX512, "capped"), (None, "any")):
        environ = {k: v for k, v in os.environ.items() if k != "NPY_DISABLE_CPU_FEATURES"}
        if cap:
            environ["NPY_DISABLE_CPU_FEATURES"] = cap
        done = subprocess.run([sys.executable, "-c", _QUICK_MANIFEST, str(tmp_path / folder),
                               "v2"],
                              env=environ, capture_output=True, text=True, check=True)
        made.append(json.loads(done.stdout.splitlines()[-1]))
    assert made[0] == made[1]
    assert recorded and all(r == made[0] for r in recorded)


def test_the_campaign_relays_a_sweeps_errors_and_keeps_the_refused_jobs(
        capsys: pytest.CaptureFixture) -> None:
    read, write = os.pipe()
    with os.fdopen(write, "w") as sweep_stderr:
        sweep_stderr.write("[HYDRA] a log line\ncodesign: error: job 2 (seed=2): resume: no\n"
                           "codesign: error: not a job's line\n")
    with os.fdopen(read) as stream:
        relay, refused = campaign.relay_refusals(stream)
        relay.join(timeout=10)
    assert not relay.is_alive()
    assert refused == ["codesign: error: job 2 (seed=2): resume: no"]
    assert capsys.readouterr().err == ("[HYDRA] a log line\ncodesign: error: job 2 (seed=2): "
                                       "resume: no\ncodesign: error: not a job's line\n")


def _variant_overrides(method: dict) -> list[str]:
    """The overrides of a run under a label that is no config of the ``method`` group
    (``method.label=labo_raw`` with options): the method, the label and each option that
    differs from the library's default; none for a named config."""
    from codesign.optim.registry import config_class

    if (REPO_ROOT / "conf" / "method" / f"{method['label']}.yaml").is_file():
        return []
    defaults = config_class(method["name"])().to_dict()
    changed = {k: v for k, v in method["options"].items() if k in defaults and v != defaults[k]}
    return [f"method={method['name']}", f"method.label={method['label']}",
            *(f"method.options.{k}={json.dumps(v)}" for k, v in sorted(changed.items()))]


def test_the_committed_campaign_records_are_found_by_their_sweep() -> None:
    """Each run record committed under ``results/`` is the record of one job of the sweep
    that made it (its world, experiment, budget, task set and protocol, over the seeds the records
    have, which may reach past the experiment's default seeds): a change to the config
    schema, a default or the digest that would orphan the campaign's records
    (``resume=auto`` would start those runs again) fails here."""
    from codesign.results.record import find

    records = find(REPO_ROOT / "results")
    assert records, "the campaign's records are committed under results/"
    sweeps: dict[tuple[str, ...], set[str]] = {}
    seeds: dict[tuple[str, ...], set[int]] = {}
    for record in records:
        tags, protocol = record.meta["tags"], record.meta["params"]["protocol"]
        world = record.meta["params"].get("world", "v2")  # a record without one is v2's
        experiment = record.meta["experiment"].removesuffix(f"-{world}")
        sweep = (f"world={world}", f"experiment={experiment}", f"budget={tags['budget']}",
                 f"taskset={tags['taskset']}", f"protocol={protocol['name']}",
                 *([f"protocol.test={protocol['test']}"] if protocol.get("test") else []),
                 *_variant_overrides(record.meta["params"]["method"]))
        sweeps.setdefault(sweep, set()).add(record.id)
        seeds.setdefault(sweep, set()).add(int(tags["seed"]))
    for sweep, ids in sweeps.items():
        seed_list = ",".join(str(s) for s in sorted(seeds[sweep]))
        jobs = campaign.sweep_jobs([*sweep, f"seed={seed_list}",
                                    f"results_dir={REPO_ROOT / 'results'}"])
        found = {j.record().id for j in jobs if j.record() is not None}
        assert ids <= found, f"{' '.join(sweep)}: today's config resumes none of {ids - found}"


def test_a_queue_of_sweeps_runs_a_shared_job_once_in_its_first_place() -> None:
    sweeps = [[*SMOKE, "method=uniform", "seed=0,1"], [*SMOKE, "method=uniform", "seed=1,2"]]
    jobs = campaign.queue_jobs(sweeps)
    assert [j.name for j in jobs] == ["uniform-free-s0", "uniform-free-s1", "uniform-free-s2"]
    assert jobs[1].overrides == tuple(campaign.sweep_jobs(sweeps[0])[1].overrides)
    assert "seed=1" in jobs[1].overrides


def _fake_jobs(*scripts: str) -> list[campaign.Job]:
    """Jobs without records whose command (``_fake_command``) runs ``python -c SCRIPT``."""
    return [campaign.Job(f"j{i}", None, "t", str(i), "uniform", 1, overrides=(script,))
            for i, script in enumerate(scripts)]


def _fake_command(job: campaign.Job, deadline: float | None, folder: Path, place: int) -> \
        list[str]:
    return [sys.executable, "-c", job.overrides[0], str(folder / f"{place}.log")]


#: Seconds after which a fake job stops waiting for what the test expects of the runner:
#: a guard against a hung test, never a verdict on speed (a runner that misbehaves makes
#: the job end without what it waited for, and the test's assertions fail).
HANG_S = 900
#: A fake job: writes its start time, waits until ``WAIT_FOR`` (a file; '' for none)
#: exists, writes its end time, then runs ``THEN``.
_JOB = ("import os, sys, time; open(sys.argv[1], 'w').write(f'{{time.time()}} '); "
        "guard = time.monotonic() + " + str(HANG_S) + "\n"
        "while {wait_for!r} and not os.path.exists({wait_for!r}) and time.monotonic() < guard: "
        "time.sleep(0.02)\n"
        "open(sys.argv[1], 'a').write(f'{{time.time()}}'); {then}")


def test_a_freed_core_takes_the_next_job_and_failures_are_kept(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture) -> None:
    """Two slots, three jobs: job 2 (the next sweep's, say) starts once short job 0 ends,
    while job 1 still runs (job 1 waits until job 2 has started); job 2's refusal line and
    job 1's exit status 3 are kept, and the campaign's status says a job failed."""
    monkeypatch.setattr(campaign, "command", _fake_command)
    refusal = "codesign: error: job 2 (seed=2): resume: no; the sweep goes on"
    jobs = _fake_jobs(_JOB.format(wait_for="", then=""),
                      _JOB.format(wait_for=str(tmp_path / "2.log"), then="sys.exit(3)"),
                      _JOB.format(wait_for="", then=f"print({refusal!r}, file=sys.stderr)"))
    runner = campaign.Runner(jobs, 2, None, tmp_path)
    runner.run()
    (start0, end0), (start1, end1), (start2, end2) = (
        [float(t) for t in (tmp_path / f"{i}.log").read_text().split()] for i in range(3))
    assert end0 <= start2 < end1
    assert runner.refused == [refusal] and runner.failed == ["job 1 (j1) exited with status 3"]
    assert runner.not_started == 0
    assert campaign.report_end(runner) == 1
    assert "  job 1 (j1) exited with status 3" in capsys.readouterr().out.splitlines()


def test_after_the_deadline_or_a_sigterm_no_job_starts(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture) -> None:
    """A deadline already passed starts nothing. SIGTERM to the campaign reaches the
    running job (which stops at once, status 143: a stop, not a failure) and the queued one
    is not started."""
    monkeypatch.setattr(campaign, "command", _fake_command)
    late = campaign.Runner(_fake_jobs("pass", "pass"), 1, time.time() - 1, tmp_path)
    late.run()
    assert late.not_started == 2 and not list(tmp_path.iterdir())
    assert campaign.report_end(late) == 0
    assert "codesign.campaign: 2 job(s) not started: the deadline passed" in \
        capsys.readouterr().out.splitlines()

    # The job says 'started' once its handler is in place; without the runner's SIGTERM it
    # would end by itself after HANG_S, not 'stopped', with status 0.
    stops = ("import signal, sys, time; signal.signal(signal.SIGTERM, lambda *a: "
             "(open(sys.argv[1], 'a').write(' stopped'), sys.exit(143))); "
             f"open(sys.argv[1], 'w').write('started'); time.sleep({HANG_S})")
    runner = campaign.Runner(_fake_jobs(stops, "pass"), 1, None, tmp_path)
    before = signal.getsignal(signal.SIGTERM)  # not SIG_DFL where an earlier test ran ray
    log = tmp_path / "0.log"
    wait_started = (f"import os, pathlib, time\nguard = time.monotonic() + {HANG_S}\n"
                    f"while time.monotonic() < guard and not (pathlib.Path({str(log)!r})"
                    f".is_file() and pathlib.Path({str(log)!r}).read_text() == 'started'): "
                    f"time.sleep(0.02)\nos.kill({os.getpid()}, 15)")
    killer = subprocess.Popen([sys.executable, "-c", wait_started])
    runner.run()
    killer.wait(timeout=HANG_S)
    assert log.read_text() == "started stopped"
    assert runner.failed == [] and runner.stopped == ["job 0 (j0)"]
    assert runner.not_started == 1
    assert signal.getsignal(signal.SIGTERM) is before, "the runner puts the handler back"
    assert campaign.report_end(runner) == 0
    out = capsys.readouterr().out.splitlines()
    assert "codesign.campaign: 1 job(s) stopped as asked, at a batch boundary: job 0 (j0)" \
        in out and "codesign.campaign: 1 job(s) not started: stopped" in out


@pytest.mark.slow
def test_a_queue_of_two_sweeps_runs_on_two_cores_and_then_skips_what_finished(
        tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    """The real runner: two sweeps (seeds 0,1 then 1,2) are three runs, each its own
    ``python -m codesign`` process in its place's folder, tagged with it; the same call
    again starts no process."""
    store = Store(tmp_path)
    where = [f"results_dir={store.results}", f"tracking.uri={store.uri}"]
    first = [*SMOKE, "method=uniform", "budget=1", "batch=1", *where,
             f"hydra.sweep.dir={tmp_path / 'sweep'}"]
    argv = ["--jobs", "2", "--every", "600", *first, "seed=0,1",
            "--then", *SMOKE, "method=uniform", "budget=1", "batch=1", *where, "seed=1,2"]
    assert campaign.main(argv) == 0
    out = capsys.readouterr().out
    assert "codesign.campaign: 3 runs in 2 sweeps, 2 at a time" in out
    assert out.splitlines()[-1] == "codesign.campaign: all 3 runs finished"
    jobs = campaign.queue_jobs([[*first, "seed=0,1"], [*SMOKE, "method=uniform", *where,
                                                     "budget=1", "batch=1", "seed=1,2"]])
    records = [j.record() for j in jobs]
    assert all(r is not None and r.finished and len(r.records) == 1 for r in records)
    tags = {r.meta["name"]: store.client.get_run(r.id).data.tags for r in records}
    assert {name: t["sweep_job"] for name, t in tags.items()} == {
        "uniform-free-s0": "0", "uniform-free-s1": "1", "uniform-free-s2": "2"}
    assert {t["sweep"] for t in tags.values()} == {str(tmp_path / "sweep")}
    def folders() -> list[str]:
        return sorted(p.name for p in (tmp_path / "sweep").iterdir() if p.is_dir())

    assert folders() == ["0", "1", "2"]

    (tmp_path / "sweep" / "0").rename(tmp_path / "moved")
    assert campaign.main(argv) == 0
    again = capsys.readouterr().out
    assert again.count(" is finished (record ") == 3
    assert folders() == ["1", "2"]
