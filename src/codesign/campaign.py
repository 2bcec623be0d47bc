"""``python -m codesign.campaign [--deadline 2h] [--jobs N] OVERRIDES``: run or continue a sweep.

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

from omegaconf import OmegaConf

from codesign.app.config import CONF_DIR, register
from codesign.results.cli import progress_line
from codesign.results.record import RunRecord, config_digest, matching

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
    (``method.label``: ``labo`` and ``labo_paper`` share an optimizer, not a pace) and
    budget (evaluations)."""

    name: str
    results_dir: str | None
    experiment: str
    digest: str
    method: str
    budget: int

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
                            cfg.method.label, int(cfg.budget)))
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


def time_left(jobs: Sequence[Job]) -> str | None:
    """One line: the evaluations the unfinished jobs have left and the core-hours they take
    at the seconds per design their records measured (each method's median over the
    sweep's timed evaluations, so that a one-off batch such as LABO (paper)'s pretraining
    does not stand for the rest; a method not timed yet takes the median of all). None
    when every job is finished, or when no record of the sweep holds a timed evaluation."""
    records = {job: job.record() for job in jobs}
    left = {job: job.budget - (len(r.records) if r else 0) for job, r in records.items()
            if r is None or not r.finished}
    timed: dict[str, list[float]] = {}
    for job, record in records.items():
        seconds = record.seconds if record else []
        if seconds:
            timed.setdefault(job.method, []).extend(seconds)
    if not left or not timed:
        return None
    everything = [s for seconds in timed.values() for s in seconds]
    rate = {m: statistics.median(s) for m, s in timed.items()}
    fallback = statistics.median(everything)
    untimed = sorted({job.method for job in left if job.method not in rate})
    hours = sum(n * rate.get(job.method, fallback) for job, n in left.items()) / 3600
    return (f"{sum(left.values())} evaluations left in {len(left)} runs: about {hours:.1f} "
            f"core-hours at the seconds per design measured in {len(everything)} evaluations"
            + (f" ({', '.join(untimed)} not timed yet: at the median of all)" if untimed
               else "")
            + "; the novel-object trials at the end of each run come on top")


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
    print(f"codesign.campaign: {len(jobs)} runs, {args.jobs} at a time", flush=True)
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
    left = sum(record is None or not record.finished for record in (j.record() for j in jobs))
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
