"""What the runs cost to simulate: per row, the wall seconds per design they measured, the
core-hours they spent, and what the campaign's next step would take at that pace."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from codesign.report.collect import RunResult
from codesign.report.stats import labelled_rows

PLANNED_BUDGET, PLANNED_SEEDS = 200, 5  # the campaign's next step: the paper's budget, 5 seeds


@dataclass(frozen=True)
class Pace:
    """One row's measured pace.

    Attributes:
        label: the row (a method, a finger count, or ``All``).
        runs: its runs; timed: their evaluations with a measured wall time.
        median: the median wall seconds per design (the optimizer's ask and the
            simulation of the training tasks; NaN when none was timed).
        spent: core-hours of the timed evaluations (one core per run).
        planned: core-hours of ``PLANNED_SEEDS`` runs of ``PLANNED_BUDGET`` designs at
            ``median`` (the final novel-object trials not included).
    """

    label: str
    runs: int
    timed: int
    median: float
    spent: float
    planned: float


def _pace(label: str, runs: Sequence[RunResult]) -> Pace:
    seconds = np.concatenate([r.seconds for r in runs])
    seconds = seconds[~np.isnan(seconds)]
    median = float(np.median(seconds)) if seconds.size else float("nan")
    return Pace(label, len(runs), int(seconds.size), median, float(seconds.sum()) / 3600,
                PLANNED_SEEDS * PLANNED_BUDGET * median / 3600)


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
    lines = ["| Row | Runs | Designs timed | Seconds per design (median) | Core-hours spent | "
             f"Core-hours, {PLANNED_SEEDS} seeds at budget {PLANNED_BUDGET} |",
             "|" + " --- |" * 6]
    for r in rows:
        lines.append(f"| {r.label} | {r.runs} | {r.timed} | {r.median:.1f} | {r.spent:.1f} | "
                     f"{r.planned:.1f} |")
    return "\n".join(lines)
