"""Where the runs stand: per setup, one cell per row (a method, or LABO's finger count)
and seed, finished or not, so that a campaign's progress is read off the report."""

from __future__ import annotations

from collections.abc import Sequence

from codesign.app.ledger import PAPER_SELECTION
from codesign.report.collect import LeftOut, RunResult
from codesign.report.tables import METHODS, method_order, split_setups


def row_label(run: RunResult | LeftOut) -> str:
    """``BO (paper)`` for a free finger count, ``LABO 3 fingers`` for a fixed one."""
    name = METHODS.get(run.method, run.method)
    return name if run.fingers is None else f"{name} {run.fingers} fingers"


def _row_order(run: RunResult | LeftOut) -> tuple[bool, int, tuple[int, str]]:
    return run.fingers is not None, run.fingers or 0, method_order(run.method)


def cell(run: RunResult | LeftOut) -> str:
    """A finished run's novel success (in brackets, the design of highest training success
    where it was retested and is another design), else how far it came."""
    if isinstance(run, LeftOut):
        if run.status == "FINISHED":
            return "nothing tested"
        return f"{run.evaluations}/{run.budget}" + (" failed" if run.status == "FAILED" else "")
    text = f"{run.test['overall']:.2f}"
    other = run.retested.get("success") if run.best_by == PAPER_SELECTION else None
    if other and not other["same_as_final"]:
        text += f" ({other['test_success']['overall']:.2f})"
    return text


def standing_markdown(results: Sequence[RunResult], left_out: Sequence[LeftOut]) -> str:
    """One table per setup: a row per method or finger count, a column per seed (markdown)."""
    runs: list[RunResult | LeftOut] = [*results, *left_out]
    parts = []
    for label, group in split_setups(runs):
        seeds = sorted({r.seed for r in group})
        rows: dict[str, dict[int, list[str]]] = {}
        for run in sorted(group, key=_row_order):
            rows.setdefault(row_label(run), {}).setdefault(run.seed, []).append(cell(run))
        lines = [f"### {label}", "", "| Row | " + " | ".join(f"seed {s}" for s in seeds) + " |",
                 "|" + " --- |" * (len(seeds) + 1)]
        lines += [f"| {row} | " + " | ".join("; ".join(cells.get(s, ["-"])) for s in seeds) + " |"
                  for row, cells in rows.items()]
        parts.append("\n".join(lines))
    return "\n\n".join(parts)
