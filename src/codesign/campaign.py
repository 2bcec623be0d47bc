"""``python -m codesign.campaign [--deadline 2h] [--jobs N] [--plan] OVERRIDES``: run a sweep.

The sweep is Hydra's: the same overrides as ``python -m codesign -m OVERRIDES`` (e.g.
``experiment=table1 budget=200``). The runner starts that multirun with one job per core
(the joblib launcher, ``executor=serial``), ``resume=auto`` (each job continues its own
run record under ``results_dir``, and a finished one is skipped) and the deadline (each
run stops cleanly at the first batch boundary after it; a job not started by then is
not started) and ``keep_going=true`` (a job refused by a configuration or infrastructure
error prints its one line and the next job runs; the campaign lists the refused jobs at
the end and exits with status 2). While it runs, and at the end, it prints each run's
progress from the records. Calling it again continues where it stopped. Each run gets
one core: the sweep's thread pools (``THREAD_VARIABLES``) get one thread unless set.
``--plan`` prints the progress and the estimate of what is left (``time_left``) and runs
nothing.
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import subprocess
import sys
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import IO

import numpy as np
from omegaconf import OmegaConf

from codesign.app.config import CONF_DIR, protocol_label, register
from codesign.results.cli import progress_line
from codesign.results.record import RunRecord, config_digest, find, matching

_DURATION = re.compile(r"(\d+(?:\.\d+)?)([smhd])")
# One core per run: the runs' own thread pools (torch's OpenMP, BLAS) get one thread each.
# Two torch threads per run with two runs on two cores made LABO 6x slower (docs/usage.md).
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
    (evaluations), fixed finger count (None: free) and task set and protocol (the tags'
    ``taskset/protocol``, e.g. ``quick/fast``)."""

    name: str
    results_dir: str | None
    experiment: str
    digest: str
    method: str
    budget: int
    fingers: int | None = None
    tasks: str = ""

    def record(self) -> RunRecord | None:
        if not self.results_dir:
            return None
        return matching(self.results_dir, self.experiment, self.digest)


def sweep_jobs(overrides: Sequence[str]) -> list[Job]:
    """The jobs of ``python -m codesign -m OVERRIDES``, as Hydra's basic sweeper forms them.

    Raises:
        hydra.errors.HydraException, codesign.app.config.ConfigError: a bad override.
    """
    from hydra import compose, initialize_config_dir
    from hydra.core.override_parser.overrides_parser import OverridesParser

    from codesign.app.config import validate
    from codesign.app.job import run_name
    from codesign.app.preflight import sweep_overrides

    register()
    plain = [o.input_line for o in OverridesParser.create().parse_overrides(list(overrides))
             if not o.is_sweep_override()]
    jobs = []
    with initialize_config_dir(str(CONF_DIR), version_base="1.3", job_name="campaign"):
        primary = compose("config", overrides=plain, return_hydra_config=True)
        for job in sweep_overrides(primary, overrides):
            cfg = compose("config", overrides=job)
            validate(cfg)
            jobs.append(Job(run_name(cfg), cfg.results_dir, cfg.tracking.experiment,
                            config_digest(OmegaConf.to_container(cfg, resolve=True)),
                            cfg.method.label, int(cfg.budget), cfg.fingers,
                            f"{cfg.taskset.name}/{protocol_label(cfg.protocol)}"))
    return jobs


def progress(jobs: Sequence[Job]) -> list[str]:
    """One line per job: its record's progress, or ``not started``."""
    lines = []
    for job in jobs:
        record = job.record()
        lines.append(progress_line(record) if record else f"{job.experiment}/{job.name:<18}"
                     "    0      not started")
    return lines


def command(overrides: Sequence[str], jobs: int, deadline: float | None) -> list[str]:
    """The ``python -m codesign -m`` command line that runs the sweep."""
    extra = ["resume=auto", "keep_going=true"]
    if not any(o.lstrip("+").startswith("executor") for o in overrides):
        extra.append("executor=serial")  # one core per job: the jobs are the parallelism
    if deadline is not None:
        extra.append(f"deadline={deadline:.3f}")
    if jobs > 1:
        extra += ["hydra/launcher=joblib", f"hydra.launcher.n_jobs={jobs}"]
    return [sys.executable, "-m", "codesign", "-m", *overrides, *extra]


def child_environment(environ: dict[str, str]) -> dict[str, str]:
    """``environ`` with each of ``THREAD_VARIABLES`` set to 1 where it is not set."""
    return {**{name: "1" for name in THREAD_VARIABLES}, **environ}


PACE_MIN = 10  # timed designs a median needs to stand for a job's pace
Pool = tuple[str, str, int]  # timed designs of one (task set/protocol, method, finger count)


def recorded_paces(results_dir: str) -> dict[Pool, list[float]]:
    """Wall seconds per design of every timed evaluation recorded under ``results_dir``
    (any experiment), by the run's task set and protocol, its method (``method.label``) and
    the design's finger count (the run's fixed count, else theta's): a design's pace
    follows its hand's size (docs/results.md, "What the runs cost")."""
    from codesign.design.hand import LAYOUT

    pools: dict[Pool, list[float]] = {}
    for record in find(results_dir):
        tags = record.meta.get("tags", {})
        tasks, method = f"{tags.get('taskset')}/{tags.get('protocol')}", str(tags.get("method"))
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
    left = {job: job.budget - (len(r.records) if r else 0) for job, r in records.items()
            if r is None or not r.finished}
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


def relay_refusals(stream: IO[str]) -> tuple[threading.Thread, list[str]]:
    """Copy a sweep's stderr to ours, line by line, on a thread; the list it returns fills
    with the lines of refused jobs (``keep_going``)."""
    from codesign.app.main import REFUSED_PREFIX

    refused: list[str] = []

    def copy() -> None:
        for line in stream:
            sys.stderr.write(line)
            sys.stderr.flush()
            if line.startswith(REFUSED_PREFIX + "job "):
                refused.append(line.rstrip("\n"))

    thread = threading.Thread(target=copy, daemon=True)
    thread.start()
    return thread, refused


def main(argv: Sequence[str] | None = None) -> int:
    """Run the sweep; return its exit status (2 with one line for a bad argument)."""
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
    args = parser.parse_args(argv)
    try:
        if args.jobs < 1:
            raise ValueError(f"--jobs {args.jobs} is not allowed; use 1 or more")
        deadline = None if args.deadline is None else time.time() + parse_duration(args.deadline)
        jobs = sweep_jobs(args.overrides)
    except Exception as err:  # a bad duration, override or value: one line
        from codesign.app.main import error_line

        print(f"codesign.campaign: error: {error_line(err) or err}", file=sys.stderr)
        return 2
    estimate = time_left(jobs)
    if args.plan:
        print("\n".join([f"codesign.campaign: {len(jobs)} runs", *progress(jobs)]))
        print("codesign.campaign: " + (estimate or ("no design timed yet: no estimate"
                                                    if unfinished(jobs) else
                                                    "all runs finished")))
        return 0
    print(f"codesign.campaign: {len(jobs)} runs, {args.jobs} at a time", flush=True)
    if estimate:
        print(f"codesign.campaign: {estimate}", flush=True)
    child = subprocess.Popen(command(args.overrides, args.jobs, deadline), stderr=subprocess.PIPE,
                             text=True, bufsize=1, env=child_environment(dict(os.environ)))
    assert child.stderr is not None
    relay, refused = relay_refusals(child.stderr)
    while True:
        try:
            rc = child.wait(timeout=args.every)
            break
        except subprocess.TimeoutExpired:
            print("\n".join(["codesign.campaign: progress", *progress(jobs)]), flush=True)
        except KeyboardInterrupt:  # the jobs got it too: they stop cleanly, then so do we
            rc = child.wait()
            break
    relay.join()
    lines = progress(jobs)
    left = unfinished(jobs)
    print("\n".join(["codesign.campaign: progress", *lines]), flush=True)
    if refused:
        print(f"codesign.campaign: {len(refused)} job(s) refused; the same command refuses "
              "them again until what their line names is fixed:", flush=True)
        print("\n".join(f"  {line}" for line in refused), flush=True)
    if left:
        print(f"codesign.campaign: {left} of {len(jobs)} runs unfinished; the same command "
              "continues them", flush=True)
        estimate = time_left(jobs)
        if estimate:
            print(f"codesign.campaign: {estimate}", flush=True)
    else:
        print(f"codesign.campaign: all {len(jobs)} runs finished", flush=True)
    return rc or (2 if refused else 0)


if __name__ == "__main__":
    sys.exit(main())
