"""``python -m codesign.campaign [--deadline 2h] [--jobs N] [--plan] OVERRIDES [--then ...]``:
run a sweep, or a queue of sweeps.

A sweep is Hydra's: the same overrides as ``python -m codesign -m OVERRIDES`` (e.g.
``experiment=table1 budget=200``), its jobs formed by Hydra's basic sweeper (the presets'
``hydra.sweeper.params`` and any ``a=1,2``). Each ``--then`` queues one more sweep after
it; a job two sweeps share runs once. The runner keeps ``--jobs`` jobs running, one core
each, in the queue's order: a core freed at one sweep's tail takes the next sweep's first
job. Each job is its own process, a one-job ``python -m codesign -m`` whose folder is its
place in the queue under the first sweep's ``hydra.sweep.dir``, with ``executor=serial``,
``resume=auto`` (each job continues its own run record under ``results_dir``; a finished
one is skipped without starting), the deadline (each run stops cleanly at the first batch
boundary after it; a job not started by then is not started) and ``keep_going=true`` (a
job refused by a configuration or infrastructure error prints its one line and the next
job runs; the campaign lists the refused jobs at the end and exits with status 2). While
it runs, and at the end, it prints each run's progress from the records. Calling it again
continues where it stopped. Each run gets one core: its thread pools
(``THREAD_VARIABLES``) get one thread unless set. SIGTERM stops the running jobs cleanly,
as Ctrl-C does. ``--plan`` prints the progress and the estimate of what is left
(``time_left``) and runs nothing.
"""

from __future__ import annotations

import argparse
import os
import re
import signal
import statistics
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from types import FrameType
from typing import IO

import numpy as np
from omegaconf import OmegaConf
from threadpoolctl import threadpool_limits

from codesign.app.config import CONF_DIR, protocol_label, register
from codesign.results.cli import progress_line
from codesign.results.record import (
    RunRecord,
    config_digest,
    find,
    lineage_digest,
    matching,
    shorter,
)

_DURATION = re.compile(r"(\d+(?:\.\d+)?)([smhd])")
# One core per run: the runs' own thread pools (torch's OpenMP, BLAS) get one thread each.
# Two torch threads per run with two runs on two cores made LABO 6x slower (docs/records.md).
THREAD_VARIABLES = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")
_UNIT_S = {"s": 1, "m": 60, "h": 3600, "d": 86400}


def parse_duration(text: str) -> float:
    """Seconds in ``90``, ``45s``, ``30m``, ``2h``, ``1h30m`` or ``1d``.

    Raises:
        ValueError: anything else, saying what is allowed.
    """
    text = text.strip()
    if re.fullmatch(r"\d+(?:\.\d+)?", text):
        return float(text)
    parts = _DURATION.findall(text)
    if not parts or "".join(n + u for n, u in parts) != text:
        raise ValueError(f"--deadline {text!r} is not a duration; use e.g. 90, 45s, 30m, 2h, "
                         "1h30m or 1d")
    return sum(float(n) * _UNIT_S[u] for n, u in parts)


@dataclass(frozen=True)
class Job:
    """One run of the sweep: its name, where its record goes, its config digest, its method
    (``method.label``: ``labo`` and ``labo_paper`` share an optimizer, not a pace), budget
    (evaluations), fixed finger count (None: free), task set and protocol (``tasks_key``,
    e.g. ``quick/fast``), the overrides that make it, as the sweeper forms them, and its
    ``lineage_digest`` (its config's but for the budget), the files its run would
    read (``codesign.app.inputs.manifests``: task set and code; None: not known), and
    what builds its fresh optimizer (``codesign.app.config.build_optimizer``; None: not
    known)."""

    name: str
    results_dir: str | None
    experiment: str
    digest: str
    method: str
    budget: int
    fingers: int | None = None
    tasks: str = ""
    overrides: tuple[str, ...] = ()
    lineage: str = ""
    inputs: Mapping[str, Mapping[str, str]] | None = field(default=None, compare=False)
    optimizer: Callable[[], object] | None = field(default=None, compare=False)

    def record(self) -> RunRecord | None:
        if not self.results_dir:
            return None
        return matching(self.results_dir, self.experiment, self.digest)

    def extension(self) -> tuple[RunRecord | None, str | None]:
        """The finished record of a smaller budget that a job without a record would
        continue (``resume=auto``) and, when the job cannot continue it, why (as the job
        itself decides: ``codesign.run.job.not_continued`` on the job's ``inputs`` and
        ``optimizer``; unknown ones cannot); (None, None) when there is no such record."""
        from codesign.run.job import not_continued

        found = shorter(self.results_dir, self.experiment, self.lineage, self.budget) \
            if self.results_dir and self.lineage else None
        if found is None:
            return None, None
        if self.inputs is None or self.optimizer is None:
            return found, "the job's inputs or optimizer are not known"
        with threadpool_limits(job_blas_threads(), user_api="blas"):  # as in the job
            return found, not_continued(found, self.inputs, self.optimizer)

    def head_start(self) -> int:
        """The evaluations a job without a record starts with: those of the finished
        record of a smaller budget it continues (``extension``), else 0."""
        found, why = self.extension()
        return len(found.records) if found and why is None else 0


def tasks_key(taskset: object, protocol: object) -> str:
    """How a job's pace pool names its task set and protocol (``quick/fast``): from a
    config's ``taskset.name`` and ``protocol_label`` or from a record's tags alike."""
    return f"{taskset}/{protocol}"


def sweep_jobs(overrides: Sequence[str]) -> list[Job]:
    """The jobs of ``python -m codesign -m OVERRIDES``, as Hydra's basic sweeper forms them.

    Raises:
        hydra.errors.HydraException, codesign.app.config.ConfigError: a bad override.
    """
    from hydra import compose, initialize_config_dir

    from codesign.app.config import build_optimizer, build_taskset, validate
    from codesign.app.inputs import manifests
    from codesign.app.preflight import plain_overrides, sweep_overrides
    from codesign.design import DIM
    from codesign.run.job import run_name

    register()
    jobs = []
    inputs: dict[str, dict[str, dict[str, str]]] = {}  # by the task set's config
    with initialize_config_dir(str(CONF_DIR), version_base="1.3", job_name="campaign"):
        primary = compose("config", overrides=plain_overrides(overrides),
                          return_hydra_config=True)
        for job in sweep_overrides(primary, overrides):
            cfg = compose("config", overrides=job)
            validate(cfg)
            resolved = OmegaConf.to_container(cfg, resolve=True)
            taskset = OmegaConf.to_yaml(cfg.taskset)
            if taskset not in inputs:
                inputs[taskset] = manifests(build_taskset(cfg))
            jobs.append(Job(run_name(cfg), cfg.results_dir, cfg.tracking.experiment,
                            config_digest(resolved), cfg.method.label, int(cfg.budget),
                            cfg.fingers,
                            tasks_key(cfg.taskset.name, protocol_label(cfg.protocol)),
                            tuple(job), lineage_digest(resolved), inputs[taskset],
                            partial(build_optimizer, cfg, DIM)))
    return jobs


def queue_jobs(sweeps: Sequence[Sequence[str]]) -> list[Job]:
    """The jobs of each sweep in turn, a job already queued (the same record: results
    folder, experiment and config digest) kept at its first place only."""
    jobs: dict[tuple[str | None, str, str], Job] = {}
    for sweep in sweeps:
        for job in sweep_jobs(sweep):
            jobs.setdefault((job.results_dir, job.experiment, job.digest), job)
    return list(jobs.values())


def sweep_folder(overrides: Sequence[str]) -> Path:
    """The ``hydra.sweep.dir`` that ``python -m codesign -m OVERRIDES`` would write to now."""
    from hydra import compose, initialize_config_dir

    from codesign.app.preflight import plain_overrides

    register()
    with initialize_config_dir(str(CONF_DIR), version_base="1.3", job_name="campaign"):
        primary = compose("config", overrides=plain_overrides(overrides),
                          return_hydra_config=True)
    return Path(primary.hydra.sweep.dir)


def progress(jobs: Sequence[Job]) -> list[str]:
    """One line per job: its record's progress, or ``not started`` (and the evaluations
    of a shorter run it continues, or why it cannot)."""
    lines = []
    for job in jobs:
        record = job.record()
        if record:
            lines.append(progress_line(record))
            continue
        found, why = job.extension()
        note = ("" if found is None
                else f" (continues a finished run's {len(found.records)} evaluations)"
                if why is None else f" (starts afresh: not continuing the finished "
                f"{len(found.records)}-evaluation record {found.id}: {why})")
        lines.append(f"{job.experiment}/{job.name:<18}    0      not started{note}")
    return lines


def job_overrides(job: Job, deadline: float | None) -> list[str]:
    """The overrides of ``job`` as the campaign runs it: its own (less any
    ``hydra.sweep.*``: the campaign places it), ``resume=auto``, ``keep_going=true``,
    ``executor=serial`` unless it names an executor, and the deadline."""
    own = [o for o in job.overrides if not o.lstrip("+~").startswith("hydra.sweep.")]
    extra = ["resume=auto", "keep_going=true"]
    if not any(o.lstrip("+").startswith("executor") for o in own):
        extra.append("executor=serial")  # one core per job: the jobs are the parallelism
    if deadline is not None:
        extra.append(f"deadline={deadline:.3f}")
    return [*own, *extra]


def command(job: Job, deadline: float | None, folder: Path, place: int) -> list[str]:
    """The one-job ``python -m codesign -m`` command line of ``job``, the ``place``-th of
    the queue (from 0), its folder ``folder/place``."""
    return [sys.executable, "-m", "codesign", "-m", *job_overrides(job, deadline),
            f"hydra.sweep.dir={folder}", f"hydra.sweep.subdir={place}"]


def child_environment(environ: dict[str, str]) -> dict[str, str]:
    """``environ`` with each of ``THREAD_VARIABLES`` set to 1 where it is not set."""
    return {**{name: "1" for name in THREAD_VARIABLES}, **environ}


def job_blas_threads() -> int:
    """The BLAS threads a job of this runner gets (``OPENBLAS_NUM_THREADS`` of
    ``child_environment``). Where a job loads a record's optimizer state its numbers
    depend on them (pycma's eigendecomposition), so the plan loads it with as many."""
    threads = child_environment(dict(os.environ))["OPENBLAS_NUM_THREADS"]
    return int(threads) if threads.isdigit() and int(threads) > 0 else 1


PACE_MIN = 10  # timed designs a median needs to stand for a job's pace
Pool = tuple[str, str, int]  # timed designs of one (task set/protocol, method, finger count)


def recorded_paces(results_dir: str) -> dict[Pool, list[float]]:
    """Wall seconds per design of every timed evaluation recorded under ``results_dir``
    (any experiment), by the run's task set and protocol, its method (``method.label``) and
    the design's finger count (the run's fixed count, else theta's): a design's pace
    follows its hand's size (docs/results.md, "What the runs cost")."""
    from codesign.design.hand import LAYOUT

    pools: dict[Pool, list[float]] = {}
    if not Path(results_dir).expanduser().is_dir():  # no run recorded there yet
        return pools
    for record in find(results_dir):
        tags = record.meta.get("tags", {})
        tasks = tasks_key(tags.get("taskset"), tags.get("protocol"))
        method = str(tags.get("method"))
        fixed = str(tags.get("fingers", "free"))
        for r in record.records:
            if r.seconds is not None:
                n = int(fixed) if fixed.isdigit() else \
                    int(LAYOUT.values(np.asarray(r.theta), "n_fingers")[0])
                pools.setdefault((tasks, method, n), []).append(r.seconds)
    return pools


def job_pace(job: Job, own: Sequence[float], pools: dict[Pool, list[float]]) -> \
        tuple[str, float] | None:
    """Where ``job``'s seconds per design come from, and their median: the first of its own
    timed designs, the recorded designs of its task set with its fixed finger count, or
    with its method, that holds ``PACE_MIN``; else all recorded designs of its task set,
    else all recorded. None when no design is timed."""
    same_tasks = {k: s for k, s in pools.items() if k[0] == job.tasks}

    def pooled(part: dict[Pool, list[float]]) -> list[float]:
        return [x for seconds in part.values() for x in seconds]

    sources = (("its own", list(own), PACE_MIN),
               ("its finger count's", pooled({k: s for k, s in same_tasks.items()
                                              if job.fingers is not None and k[2] == job.fingers}),
                PACE_MIN),
               ("its method's", pooled({k: s for k, s in same_tasks.items()
                                        if k[1] == job.method}), PACE_MIN),
               ("its task set's", pooled(same_tasks), 1), ("all recorded", pooled(pools), 1))
    return next(((name, statistics.median(s)) for name, s, least in sources if len(s) >= least),
                None)


def time_left(jobs: Sequence[Job]) -> str | None:
    """One line: the evaluations the unfinished jobs have left and the core-hours they take
    at each one's ``job_pace`` (medians, so that a one-off batch such as LABO (paper)'s
    pretraining does not stand for the rest). None when every job is finished, or when one
    has no pace."""
    records = {job: job.record() for job in jobs}
    left = {job: job.budget - (len(r.records) if r else job.head_start())
            for job, r in records.items() if r is None or not r.finished}
    if not left:
        return None
    pools = {d: recorded_paces(d) for d in {job.results_dir for job in left} if d}
    used: dict[str, int] = {}
    seconds_left = 0.0
    for job, n in left.items():
        record = records[job]
        pace = job_pace(job, record.seconds if record else [], pools.get(job.results_dir or "", {}))
        if pace is None:
            return None
        used[pace[0]] = used.get(pace[0], 0) + 1
        seconds_left += n * pace[1]
    bases = ", ".join(f"{name} ({count} run{'s' * (count > 1)})" for name, count in used.items())
    return (f"{sum(left.values())} evaluations left in {len(left)} runs: about "
            f"{seconds_left / 3600:.1f} core-hours at the median seconds per design of {bases}"
            "; the novel-object trials at the end of each run come on top")


def unfinished(jobs: Sequence[Job]) -> int:
    """How many of ``jobs`` have no finished record."""
    return sum(record is None or not record.finished for record in (j.record() for j in jobs))


def relay_refusals(stream: IO[str], refused: list[str] | None = None) -> \
        tuple[threading.Thread, list[str]]:
    """Copy a job's stderr to ours, line by line, on a thread; the list it returns
    (``refused``, else a new one) fills with the lines of refused jobs (``keep_going``)."""
    from codesign.run.main import REFUSED_PREFIX

    found: list[str] = [] if refused is None else refused

    def copy() -> None:
        for line in stream:
            sys.stderr.write(line)
            sys.stderr.flush()
            if line.startswith(REFUSED_PREFIX + "job "):
                found.append(line.rstrip("\n"))

    thread = threading.Thread(target=copy, daemon=True)
    thread.start()
    return thread, found


# A job's exit status after SIGTERM or SIGINT: the app's clean stop (128 + the signal) or
# the signal itself (Popen's -signal). Exiting so after a stop asked for is no failure.
STOP_STATUSES = frozenset(status for signum in (signal.SIGTERM, signal.SIGINT)
                          for status in (128 + signum, -signum))


@dataclass
class Running:
    """A started job: its place in the queue, its process and its stderr's relay."""

    place: int
    job: Job
    process: subprocess.Popen
    relay: threading.Thread


@dataclass
class Runner:
    """Runs a queue of jobs, ``slots`` at a time, in order (``command``), until each has
    run or, after ``deadline`` (Unix s) or a stop (SIGINT, SIGTERM), none is started."""

    jobs: Sequence[Job]
    slots: int
    deadline: float | None
    folder: Path
    every: float = 300.0  # s between progress reports
    refused: list[str] = field(default_factory=list)  # the refused jobs' lines
    failed: list[str] = field(default_factory=list)  # a line per job that exited non-zero
    stopped: list[str] = field(default_factory=list)  # the jobs a stop asked for ended
    not_started: int = 0
    stopping: bool = False
    running: list[Running] = field(default_factory=list)

    def run(self) -> None:
        """Run the queue; SIGTERM meanwhile is passed on to the running jobs."""
        previous = signal.signal(signal.SIGTERM, self._terminate)
        try:
            self._run()
        finally:
            signal.signal(signal.SIGTERM, previous)

    def _terminate(self, signum: int, frame: FrameType | None) -> None:
        self.stopping = True
        for started in self.running:
            started.process.send_signal(signum)

    def _run(self) -> None:
        queue = list(enumerate(self.jobs))
        report = time.monotonic() + self.every
        while queue or self.running:
            try:
                while queue and len(self.running) < self.slots and not self._over():
                    self._start(*queue.pop(0))
                if queue and self._over():
                    self.not_started += len(queue)
                    queue.clear()
                self._reap()
                if time.monotonic() >= report:
                    report = time.monotonic() + self.every
                    print("\n".join(["codesign.campaign: progress", *progress(self.jobs)]),
                          flush=True)
                time.sleep(0.2)
            except KeyboardInterrupt:  # the jobs got it too: they stop cleanly, then so do we
                self.stopping = True

    def _over(self) -> bool:
        return self.stopping or (self.deadline is not None and time.time() >= self.deadline)

    def _start(self, place: int, job: Job) -> None:
        record = job.record()
        if record is not None and record.finished:
            print(f"codesign.campaign: {job.name} is finished (record {record.folder}); "
                  "skipped", flush=True)
            return
        process = subprocess.Popen(command(job, self.deadline, self.folder, place),
                                   stderr=subprocess.PIPE, text=True, bufsize=1,
                                   env=child_environment(dict(os.environ)))
        assert process.stderr is not None
        relay = relay_refusals(process.stderr, self.refused)[0]
        self.running.append(Running(place, job, process, relay))

    def _reap(self) -> None:
        for started in [r for r in self.running if r.process.poll() is not None]:
            self.running.remove(started)
            started.relay.join()
            status = started.process.returncode
            job = f"job {started.place} ({started.job.name})"
            if self.stopping and status in STOP_STATUSES:
                self.stopped.append(job)
            elif status:
                self.failed.append(f"{job} exited with status {status}")


def main(argv: Sequence[str] | None = None) -> int:
    """Run the queue of sweeps; return its exit status (2 with one line for a bad argument)."""
    parser = argparse.ArgumentParser(prog="python -m codesign.campaign", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--deadline", default=None,
                        help="stop runs at the first batch boundary after this long (90, 30m, "
                             "2h, 1h30m); default: none")
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1,
                        help="runs side by side, one core each (default: the cores)")
    parser.add_argument("--every", type=float, default=300.0,
                        help="seconds between progress reports (default 300)")
    parser.add_argument("--plan", action="store_true",
                        help="print each run's progress and the time left, and run nothing")
    parser.add_argument("overrides", nargs="+", help="the sweep, as for python -m codesign -m")
    parser.add_argument("--then", nargs="+", action="append", default=[], metavar="OVERRIDE",
                        help="one more sweep, queued after the ones before it (repeatable)")
    args = parser.parse_args(argv)
    sweeps = [args.overrides, *args.then]
    try:
        if args.jobs < 1:
            raise ValueError(f"--jobs {args.jobs} is not allowed; use 1 or more")
        deadline = None if args.deadline is None else time.time() + parse_duration(args.deadline)
        jobs = queue_jobs(sweeps)
    except Exception as err:  # a bad duration, override or value: one line
        from codesign.run.main import error_line

        print(f"codesign.campaign: error: {error_line(err) or err}", file=sys.stderr)
        return 2
    count = f"{len(jobs)} runs" + (f" in {len(sweeps)} sweeps" if len(sweeps) > 1 else "")
    estimate = time_left(jobs)
    if args.plan:
        print("\n".join([f"codesign.campaign: {count}", *progress(jobs)]))
        print("codesign.campaign: " + (estimate or ("no design timed yet: no estimate"
                                                    if unfinished(jobs) else
                                                    "all runs finished")))
        return 0
    runner = Runner(jobs, args.jobs, deadline, sweep_folder(sweeps[0]), args.every)
    print(f"codesign.campaign: {count}, {args.jobs} at a time; their folders: "
          f"{runner.folder}/<place in the queue>", flush=True)
    if estimate:
        print(f"codesign.campaign: {estimate}", flush=True)
    runner.run()
    return report_end(runner)


def report_end(runner: Runner) -> int:
    """Print the runs' progress and what went wrong; return the exit status: 1 when a job
    exited non-zero, else 2 when one was refused, else 0."""
    jobs = runner.jobs
    print("\n".join(["codesign.campaign: progress", *progress(jobs)]), flush=True)
    if runner.refused:
        print(f"codesign.campaign: {len(runner.refused)} job(s) refused; the same command "
              "refuses them again until what their line names is fixed:", flush=True)
        print("\n".join(f"  {line}" for line in runner.refused), flush=True)
    if runner.failed:
        print(f"codesign.campaign: {len(runner.failed)} job(s) failed (their tracebacks are "
              "above):", flush=True)
        print("\n".join(f"  {line}" for line in runner.failed), flush=True)
    if runner.stopped:
        print(f"codesign.campaign: {len(runner.stopped)} job(s) stopped as asked, at a batch "
              f"boundary: {', '.join(runner.stopped)}", flush=True)
    if runner.not_started:
        print(f"codesign.campaign: {runner.not_started} job(s) not started: "
              f"{'stopped' if runner.stopping else 'the deadline passed'}", flush=True)
    left = unfinished(jobs)
    if left:
        print(f"codesign.campaign: {left} of {len(jobs)} runs unfinished; the same command "
              "continues them", flush=True)
        estimate = time_left(jobs)
        if estimate:
            print(f"codesign.campaign: {estimate}", flush=True)
    else:
        print(f"codesign.campaign: all {len(jobs)} runs finished", flush=True)
    return 1 if runner.failed else 2 if runner.refused else 0


if __name__ == "__main__":
    sys.exit(main())
