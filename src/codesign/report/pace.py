"""What the runs cost to simulate: per row, the seconds per design they measured (CPU
seconds where a design measured them, else wall seconds), the core-hours they spent, and
what the campaign's next step would take at that pace; and per row, the core-hours of a run
against the novel success of its hand."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from codesign.report.collect import RunResult
from codesign.report.stats import labelled_rows

PLANNED_BUDGET, PLANNED_SEEDS = 200, 5  # the campaign's next step: the paper's budget, 5 seeds


@dataclass(frozen=True)
class Pace:
    """One row's measured pace.

    Attributes:
        label: the row (a method, a finger count, or ``All``).
        runs: its runs; timed: their evaluations with a measured CPU or wall time.
        median: the median seconds per design (the optimizer's ask and the simulation of
            the training tasks; NaN when none was timed), each design's CPU seconds where
            it measured them, else its wall seconds.
        spent: core-hours of the timed evaluations (one core per run).
        planned: core-hours of ``PLANNED_SEEDS`` runs of ``PLANNED_BUDGET`` designs at
            ``median`` (the final novel-object trials not included).
        measure: ``CPU`` where every timed design measured CPU time, ``wall`` where none
            did, else how many did which.
    """

    label: str
    runs: int
    timed: int
    median: float
    spent: float
    planned: float
    measure: str = "wall"


def _measure(cpu: int, wall: int) -> str:
    """``CPU``, ``wall`` or ``CPU for <cpu>, wall for <wall>``."""
    return "CPU" if not wall else "wall" if not cpu else f"CPU for {cpu}, wall for {wall}"


def _pace(label: str, runs: Sequence[RunResult]) -> Pace:
    cpu = np.concatenate([r.cpu_seconds if r.cpu_seconds.size == r.seconds.size
                          else np.full(r.seconds.size, np.nan) for r in runs])
    wall = np.concatenate([r.seconds for r in runs])
    seconds = np.where(np.isnan(cpu), wall, cpu)
    timed = ~np.isnan(seconds)
    by_cpu = int((timed & ~np.isnan(cpu)).sum())
    seconds = seconds[timed]
    median = float(np.median(seconds)) if seconds.size else float("nan")
    return Pace(label, len(runs), int(seconds.size), median, float(seconds.sum()) / 3600,
                PLANNED_SEEDS * PLANNED_BUDGET * median / 3600,
                _measure(by_cpu, int(seconds.size) - by_cpu))


def paces(results: Sequence[RunResult]) -> list[Pace]:
    """Per row, then ``All`` (its ``planned``: the rows' sum), the pace of its runs; []
    when no run was timed."""
    groups = labelled_rows(results)
    rows = [row for row in (_pace(label, runs) for label, runs in groups) if row.timed]
    if not rows:
        return []
    everything = _pace("All", [r for _, runs in groups for r in runs])
    return [*rows, replace(everything, planned=sum(row.planned for row in rows))]


def pace_markdown(rows: Sequence[Pace]) -> str:
    """The rows as a markdown table."""
    lines = ["| Row | Runs | Designs timed | Seconds per design (median) | Measured | "
             f"Core-hours spent | Core-hours, {PLANNED_SEEDS} seeds at budget {PLANNED_BUDGET} |",
             "|" + " --- |" * 7]
    for r in rows:
        lines.append(f"| {r.label} | {r.runs} | {r.timed} | {r.median:.1f} | {r.measure} | "
                     f"{r.spent:.1f} | {r.planned:.1f} |")
    return "\n".join(lines)


@dataclass(frozen=True)
class Spend:
    """One row's cost per run against the quality of its hands.

    Attributes:
        row: the row's label (a method).
        setup: its setup's label (task set, protocol, budget).
        core_hours: per run, the core-hours of its evaluations (re-scores included, the
            final novel-object trials not).
        measure: ``CPU`` where every run measured CPU time, ``wall`` where none did (wall
            seconds, which grow with the load the machine had), else how many did which.
        novel: per run, the best design's success on novel objects.
    """

    row: str
    setup: str
    core_hours: tuple[float, ...]
    measure: str
    novel: tuple[float, ...]


def _run_hours(run: RunResult) -> tuple[float, str] | None:
    """The run's core-hours and their measure, None when some evaluation has neither."""
    for values, measure in ((run.cpu_seconds, "CPU"), (run.seconds, "wall")):
        if values.size and not np.isnan(values).any():
            return float(values.sum()) / 3600, measure
    return None


def spends(groups: Sequence[tuple[str, Sequence[RunResult]]]) -> list[Spend]:
    """The free-finger rows of the setups at the largest budget among ``groups``, each with
    its runs' cost and novel success; a row with a run whose cost is unknown is left out."""
    if not groups:
        return []
    budget = max(runs[0].budget for _, runs in groups)
    out = []
    for setup, runs in groups:
        if runs[0].budget != budget:
            continue
        for label, row in labelled_rows([r for r in runs if r.fingers is None]):
            hours = [_run_hours(r) for r in row]
            if any(h is None for h in hours):
                continue
            cpu = sum(m == "CPU" for _, m in hours)
            out.append(Spend(label, setup, tuple(h for h, _ in hours),
                             _measure(cpu, len(hours) - cpu),
                             tuple(r.test["overall"] for r in row)))
    return out


def _mean_sd(values: np.ndarray) -> str:
    return f"{values.mean():.2f}" + (f" ± {values.std(ddof=1):.2f}" if values.size > 1 else "")


def spend_markdown(rows: Sequence[Spend]) -> str:
    """The rows as a markdown table: core-hours per run and novel success, mean and sd."""
    lines = ["| Row | Setup | Runs | Core-hours per run | Measured | Novel success |",
             "|" + " --- |" * 6]
    for r in rows:
        hours, novel = np.array(r.core_hours), np.array(r.novel)
        lines.append(f"| {r.row} | {r.setup} | {len(r.novel)} | {_mean_sd(hours)} | "
                     f"{r.measure} | {_mean_sd(novel)} |")
    return "\n".join(lines)


def write_spend(rows: Sequence[Spend], path: Path) -> Path:
    """The PNG: per row, each run's novel success against its core-hours (small), and the
    row's mean with one standard deviation each way (large; hollow: wall time)."""
    figure = Figure(figsize=(8.5, 4.5), layout="constrained")
    FigureCanvasAgg(figure)
    axes = figure.subplots()
    for i, r in enumerate(rows):
        hours, novel = np.array(r.core_hours), np.array(r.novel)
        face = f"C{i % 10}" if r.measure == "CPU" else "none"
        axes.scatter(hours, novel, s=14, color=f"C{i % 10}", alpha=0.5)
        axes.errorbar(hours.mean(), novel.mean(),
                      xerr=hours.std(ddof=1) if hours.size > 1 else None,
                      yerr=novel.std(ddof=1) if novel.size > 1 else None,
                      fmt="os"[i // 10 % 2], markersize=9, markerfacecolor=face,
                      color=f"C{i % 10}", label=f"{r.row}: {r.setup} (n={novel.size}, "
                                                f"{r.measure})")
    axes.set(xlabel="core-hours per run", ylabel="success on novel objects", ylim=(-0.02, 1.02),
             xlim=(0, None), title="Novel success against cost: runs (dots), mean ± sd")
    axes.legend(loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize="x-small")
    figure.savefig(path, dpi=110)
    return path
