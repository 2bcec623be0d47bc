""""What the runs say": a few sentences made from the tables' numbers and the claims'
verdicts, per setup (nothing in it is written by hand)."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

from codesign.report.collect import RunResult
from codesign.report.stats import LEVEL, MIN_RUNS, Comparison
from codesign.report.tables import Row, Table, table1, table2

HEADING = "## What the runs say"


def _stat(row: Row, column: str = "overall") -> str:
    """``0.44 ± 0.16`` of ``row``'s runs (the mean alone for one run), then the paper's."""
    mean, std = row.ours[column]
    text = f"{mean:.2f}" if math.isnan(std) else f"{mean:.2f} ± {std:.2f}"
    paper = row.paper.get(column)
    return text + (f" (paper {paper[0]:.2f})" if paper else "")


def _extremes(rows: Sequence[Row]) -> tuple[Row, Row]:
    """The rows of highest and lowest mean novel success (ties: the first in order)."""
    best = max(rows, key=lambda r: r.ours["overall"][0])
    worst = min(rows, key=lambda r: r.ours["overall"][0])
    return best, worst


def _comparable(table: Table) -> tuple[list[Row], str]:
    """The rows of at least ``MIN_RUNS`` seeds (those the highest and lowest are picked
    from: a row of one seed has no spread to be compared by), or all rows where none has
    that many, and a clause naming the others, or ''."""
    compared = [r for r in table.rows if len(r.seeds) >= MIN_RUNS] or list(table.rows)
    clause = "; ".join(f"{r.label} {_counted(r)}" for r in table.rows if r not in compared)
    return compared, clause and f"; {clause}"


def _counted(row: Row) -> str:
    """``_stat(row)`` and its seed count: ``0.56 ± 0.03 (2 seeds)``."""
    return f"{_stat(row)} ({len(row.seeds)} seed{'s' * (len(row.seeds) > 1)})"


def _writer(compared: Sequence[Row]) -> Callable[[Row], str]:
    """How a compared row's figure is written: with its seed count where the compared
    rows' counts differ (a mean over fewer seeds is then seen as such)."""
    return _counted if len({len(r.seeds) for r in compared}) > 1 else _stat


def _table1(table: Table) -> str:
    seeds = sorted({len(r.seeds) for r in table.rows})
    span = str(seeds[0]) if len(seeds) == 1 else f"{seeds[0]}-{seeds[-1]}"
    if len(table.rows) == 1:
        return f"Table 1 ({span} seeds): {table.rows[0].label} at {_stat(table.rows[0])} " \
               "on novel objects."
    compared, apart = _comparable(table)
    best, worst = _extremes(compared)
    stat = _writer(compared)
    labo = [r for r in compared if r.key == "labo" and r not in (best, worst)]
    also = f"; LABO {stat(labo[0])}" if labo else ""
    return (f"Table 1 ({span} seeds a row): {best.label} is highest on novel objects at "
            f"{stat(best)}, {worst.label} lowest at {stat(worst)}{also}{apart}.")


def _table2(table: Table) -> str:
    compared, apart = _comparable(table)
    best, worst = _extremes(compared)
    stat = _writer(compared)
    return (f"Table 2: LABO does best with {best.label} fingers at {stat(best)} and worst "
            f"with {worst.label} at {stat(worst)}{apart}.")


def _claims(comparisons: Sequence[Comparison]) -> str:
    tested = [c for c in comparisons if c.paired_verdict in ("holds", "reversed",
                                                              "not resolved")]
    if not tested:
        return ""
    held = [c.claim for c in tested if c.paired_verdict == "holds"]
    reversed_ = [c.claim for c in tested if c.paired_verdict == "reversed"]
    unresolved = len(tested) - len(held) - len(reversed_)
    def named(claims: list[str]) -> str:
        return f" ({'; '.join(claims)})" if claims else ""

    return (f"Of the paper's orderings, {len(tested)} have paired seeds; by their "
            f"{LEVEL:.0%} paired t intervals {len(held)} hold{named(held)}, "
            f"{len(reversed_)} are reversed{named(reversed_)} and {unresolved} are not "
            "resolved.")


def to_markdown(groups: Sequence[tuple[str, list[RunResult]]],
                claims: Sequence[Sequence[Comparison]]) -> str:
    """The section: per setup (``groups``, each with its claims), a line per table and
    one for the claims."""
    lines = [HEADING, ""]
    for (label, runs), comparisons in zip(groups, claims, strict=True):
        first, second = table1(runs), table2(runs)
        sentences = [_table1(first) if first else "", _table2(second) if second else "",
                     _claims(comparisons)]
        sentences = [s for s in sentences if s]
        lines += [f"- **{label[0].upper()}{label[1:]}.** " + " ".join(sentences)]
    return "\n".join(lines)
