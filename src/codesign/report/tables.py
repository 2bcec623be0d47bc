"""The paper's Table 1 (methods) and Table 2 (finger counts), ours beside theirs.

Values are mean ± standard deviation over seeds (sample std, ddof=1; shown
without ± for a single seed), of the best design's success on novel objects
and its morphology cost.
"""

from __future__ import annotations

import csv
import io
import re
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import TypeVar

import numpy as np

from codesign.app.ledger import PAPER_SELECTION
from codesign.design import GRASP_TYPES
from codesign.report.collect import LeftOut, RunResult
from codesign.sim.grasps import LEGACY_WORLD
from codesign.sim.objects import COMPLEXITY_CLASSES

COLUMNS = (*GRASP_TYPES, "overall", "cost")
CLASS_COLUMNS = (*COMPLEXITY_CLASSES, "overall")
TRAINING_COLUMNS = ("score", "train_success", "novel")
HEADERS = {"power": "Power", "pinch": "Pinch", "lateral": "Lateral", "overall": "Overall",
           "cost": "Cost", "low": "Low", "medium": "Medium", "high": "High",
           "score": "Training score", "train_success": "Training success",
           "novel": "Novel success"}
METHODS = {"uniform": "Uniform", "cmaes_paper": "CMA-ES (paper)", "cmaes": "CMA-ES",
           "bo_paper": "BO (paper)", "bo": "BO", "turbo": "TuRBO",
           "labo_paper": "LABO (paper)", "labo": "LABO",
           "tpe": "TPE (Optuna)", "ngopt": "NGOpt (Nevergrad)"}

Stat = tuple[float, float]  # mean, std

# Pan et al. 2021, Table 1 (success on novel objects) and the costs quoted in its text.
PAPER_TABLE1: dict[str, dict[str, Stat]] = {
    "uniform": {"power": (0.13, 0.08), "pinch": (0.03, 0.05), "lateral": (0.08, 0.05),
                "overall": (0.07, 0.05), "cost": (2.81, 1.12)},
    "cmaes": {"power": (0.19, 0.20), "pinch": (0.14, 0.09), "lateral": (0.45, 0.40),
              "overall": (0.26, 0.03), "cost": (2.88, 0.19)},
    "bo": {"power": (0.24, 0.12), "pinch": (0.15, 0.14), "lateral": (0.72, 0.31),
           "overall": (0.37, 0.19), "cost": (2.63, 0.14)},
    "labo": {"power": (0.37, 0.19), "pinch": (0.21, 0.15), "lateral": (0.92, 0.10),
             "overall": (0.50, 0.12), "cost": (1.83, 0.67)},
}
# Table 2: LABO with the finger count fixed (no costs given).
PAPER_TABLE2: dict[int, dict[str, Stat]] = {
    2: {"power": (0.07, 0.04), "pinch": (0.01, 0.01), "lateral": (0.53, 0.02),
        "overall": (0.20, 0.01)},
    3: {"power": (0.37, 0.07), "pinch": (0.24, 0.02), "lateral": (0.97, 0.06),
        "overall": (0.52, 0.04)},
    4: {"power": (0.38, 0.24), "pinch": (0.22, 0.18), "lateral": (0.71, 0.27),
        "overall": (0.44, 0.09)},
    5: {"power": (0.33, 0.19), "pinch": (0.20, 0.14), "lateral": (0.79, 0.35),
        "overall": (0.44, 0.17)},
    6: {"power": (0.31, 0.24), "pinch": (0.25, 0.15), "lateral": (0.95, 0.07),
        "overall": (0.50, 0.13)},
}


@dataclass(frozen=True)
class Row:
    """One method (or finger count): our statistics over seeds, and the paper's.

    Attributes:
        key: the method name or the finger count.
        label: how the row is shown.
        seeds: the seeds of its runs.
        ours: mean and std per column (std NaN for a single seed).
        paper: the paper's mean and std per column, where it gives them.
        results: the runs behind the row.
    """

    key: str | int
    label: str
    seeds: tuple[int, ...]
    ours: dict[str, Stat]
    paper: dict[str, Stat]
    results: tuple[RunResult, ...]


@dataclass(frozen=True)
class Table:
    """A titled table of rows keyed by ``key_header`` (``Method`` or ``# Fingers``), with
    ``columns`` (``COLUMNS``: per grasp type and cost; ``CLASS_COLUMNS``: per complexity
    class)."""

    name: str
    title: str
    key_header: str
    rows: tuple[Row, ...]
    columns: tuple[str, ...] = COLUMNS


def _value(result: RunResult, column: str) -> float:
    """A run's value in a column; NaN for a complexity class its novel objects lack."""
    if column == "cost":
        return result.cost
    if column in ("score", "train_success"):
        return getattr(result, column)
    if column == "novel":
        return result.test["overall"]
    if column in COMPLEXITY_CLASSES:
        return result.by_class.get(column, np.nan)
    return result.test[column]


def _stats(results: Sequence[RunResult], columns: Sequence[str] = COLUMNS) -> dict[str, Stat]:
    out = {}
    for column in columns:
        values = np.array([_value(r, column) for r in results])
        std = float(np.std(values, ddof=1)) if len(values) > 1 else float("nan")
        out[column] = (float(np.mean(values)), std)
    return out


SETUP_FIELDS = ("world", "taskset", "protocol", "budget", "best_by", "variant")


Run = TypeVar("Run", bound=RunResult | LeftOut)  # a finished run or one left out: a setup each


def _setup(result: RunResult | LeftOut) -> tuple[str, str, str, int, str, str]:
    return (result.world, result.taskset, result.protocol, result.budget, result.best_by,
            result.variant)


def split_setups(results: Sequence[Run]) -> list[tuple[str, list[Run]]]:
    """The runs grouped by world, task set, protocol, budget, best-design rule and method
    variant, each group with its label (``task set quick, protocol fast, budget 24``, led by
    ``world v3, `` outside the legacy world, then ``, best by success`` where the rule is
    not the paper's and ``, labo with surrogate=raw`` for a second configuration of a
    method); a table cell never mixes groups."""
    groups: dict[tuple[str, str, str, int, str, str], list[Run]] = {}
    for r in results:
        groups.setdefault(_setup(r), []).append(r)
    return [(("" if w == LEGACY_WORLD else f"world {w}, ")
             + f"task set {t}, protocol {p}, budget {b}"
             + ("" if rule == PAPER_SELECTION else f", best by {rule}")
             + (f", {variant}" if variant else ""), groups[(w, t, p, b, rule, variant)])
            for w, t, p, b, rule, variant in sorted(groups)]


def for_setup(table: Table, label: str) -> Table:
    """``table`` titled and named for one of several setups."""
    slug = re.sub(r"[^A-Za-z0-9]+", "-", label.replace("task set ", "").replace("protocol ", "")
                  .replace("budget ", "b")).strip("-")
    return replace(table, name=f"{table.name}-{slug}", title=f"{table.title} ({label})")


def _row(key: str | int, label: str, results: Sequence[RunResult], paper: dict[str, Stat]) -> Row:
    setups = {_setup(r) for r in results}
    if len(setups) > 1:
        raise ValueError(f"row {label!r} would average runs of {len(setups)} setups "
                         f"({', '.join(SETUP_FIELDS)}): split them with split_setups")
    return Row(key, label, tuple(sorted(r.seed for r in results)), _stats(results), paper,
               tuple(results))


def method_order(method: str) -> tuple[int, str]:
    """Sort key of a method: Table 1's order (``METHODS``), other methods after, by name."""
    order = list(METHODS)
    return (order.index(method) if method in order else len(order), method)


def table1(results: Sequence[RunResult]) -> Table | None:
    """Methods compared with a free finger count; None without such runs.

    Rows are method labels (``bo``, ``bo_paper``, ...); both settings of a method sit
    beside the paper's figure for that method."""
    free = [r for r in results if r.fingers is None]
    methods = sorted({r.method for r in free}, key=method_order)
    rows = tuple(_row(m, METHODS.get(m, m), [r for r in free if r.method == m],
                      PAPER_TABLE1.get(m.removesuffix("_paper"), {})) for m in methods)
    return Table("table1", "Table 1: success rate of optimized hands on novel objects",
                 "Method", rows) if rows else None


def table2(results: Sequence[RunResult]) -> Table | None:
    """LABO with the finger count fixed, per count; None without such runs."""
    fixed = [r for r in results if r.method == "labo" and r.fingers is not None]
    rows = tuple(_row(n, str(n), [r for r in fixed if r.fingers == n], PAPER_TABLE2.get(n, {}))
                 for n in sorted({r.fingers for r in fixed}))
    return Table("table2", "Table 2: ablation over the number of fingers (LABO, success rate)",
                 "# Fingers", rows) if rows else None


def by_class(table: Table) -> Table:
    """``table``'s rows with success on novel objects per complexity class (the paper's
    Fig. 4b), from the same runs; no paper values (the paper gives them as a figure)."""
    rows = tuple(replace(row, ours=_stats(row.results, CLASS_COLUMNS), paper={})
                 for row in table.rows)
    return replace(table, name=f"{table.name}-classes", rows=rows, columns=CLASS_COLUMNS,
                   title=f"{table.title.split(':')[0]}, per complexity class: success on "
                         "novel objects")


def by_training(table: Table) -> Table:
    """``table``'s rows with what the search saw of the same best designs: the training
    score it maximized and their training success, beside their novel-object success."""
    rows = tuple(replace(row, ours=_stats(row.results, TRAINING_COLUMNS), paper={})
                 for row in table.rows)
    return replace(table, name=f"{table.name}-training", rows=rows, columns=TRAINING_COLUMNS,
                   title=f"{table.title.split(':')[0]}, what the search saw: training score "
                         "and success of the best designs")


def setup_line(results: Sequence[RunResult]) -> str:
    """Protocol, budget, seeds and task set of the runs (every distinct value)."""

    def values(attr: str) -> str:
        return ", ".join(str(v) for v in sorted({getattr(r, attr) for r in results}))

    return (f"protocol {values('protocol')}; budget {values('budget')} evaluations; "
            f"seeds {values('seed')}; task set {values('taskset')}; {len(results)} runs")


def _cell(stat: Stat | None) -> str:
    if stat is None:
        return "-"
    mean, std = stat
    if np.isnan(mean):
        return "-"
    return f"{mean:.2f}" if np.isnan(std) else f"{mean:.2f} ± {std:.2f}"


def _grid(table: Table) -> tuple[list[str], list[list[str]]]:
    header = [table.key_header, "", *(HEADERS[c] for c in table.columns), "Seeds"]
    lines = []
    for row in table.rows:
        lines.append([row.label, "ours", *(_cell(row.ours[c]) for c in table.columns),
                      str(len(row.seeds))])
        if row.paper:
            lines.append(["", "paper", *(_cell(row.paper.get(c)) for c in table.columns), ""])
    return header, lines


def to_text(table: Table) -> str:
    """The table in fixed-width columns, for the terminal."""
    header, lines = _grid(table)
    widths = [max(len(r[i]) for r in (header, *lines)) for i in range(len(header))]
    fmt = "  ".join(f"{{:<{w}}}" for w in widths)
    out = [table.title, fmt.format(*header), fmt.format(*("-" * w for w in widths))]
    return "\n".join([*out, *(fmt.format(*line) for line in lines)])


def to_markdown(table: Table) -> str:
    """The table as GitHub-flavoured markdown, under a level-3 heading."""
    header, lines = _grid(table)
    out = [f"### {table.title}", "", "| " + " | ".join(header) + " |",
           "|" + "|".join(" --- " for _ in header) + "|"]
    return "\n".join([*out, *("| " + " | ".join(line) + " |" for line in lines)])


def to_csv(table: Table) -> str:
    """Our rows in CSV: key, mean and std per column, seeds."""
    buffer = io.StringIO()
    writer = csv.writer(buffer)
    writer.writerow(["key", *(f"{c}_{s}" for c in table.columns for s in ("mean", "std")),
                     "seeds"])
    for row in table.rows:
        writer.writerow([row.key, *(v for c in table.columns for v in row.ours[c]),
                         " ".join(map(str, row.seeds))])
    return buffer.getvalue()


def to_summary_markdown(table: Table) -> str:
    """Novel success and cost per row, the paper's figure beside each (markdown, no
    heading): the README's form of a table."""
    header = [table.key_header, "Power", "Pinch", "Lateral", "Overall", "Paper", "Cost",
              "Paper", "Seeds"]
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join(" --- " for _ in header) + "|"]
    for row in table.rows:
        cells = [row.label, *(_cell(row.ours[g]) for g in GRASP_TYPES),
                 _cell(row.ours["overall"]), _cell(row.paper.get("overall")),
                 _cell(row.ours["cost"]), _cell(row.paper.get("cost")), str(len(row.seeds))]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


#: A README's block that ``fill_summaries`` keeps: ``<!-- table1: <setup label> -->``, the
#: table's lines, ``<!-- /table1 -->`` (or ``table2``).
SUMMARY_BLOCK = re.compile(r"<!-- (table1|table2): (.+?) -->\n(.*?)\n<!-- /\1 -->", re.S)


def fill_summaries(text: str, groups: Sequence[tuple[str, Sequence[RunResult]]]) -> str:
    """``text`` with each ``SUMMARY_BLOCK`` holding ``to_summary_markdown`` of its table
    over the runs of the setup it names (``groups``: ``split_setups``'s); the rest of the
    text unchanged.

    Raises:
        LookupError: The text has no block, or a block names a setup the runs lack or a
            table its runs cannot make.
    """
    if not SUMMARY_BLOCK.search(text):
        raise LookupError("no summary block (<!-- table1: <setup> -->, its table, "
                          "<!-- /table1 -->; or table2)")
    by_label = dict(groups)
    makers = {"table1": table1, "table2": table2}

    def fill(block: re.Match[str]) -> str:
        name, label = block.group(1), block.group(2)
        if label not in by_label:
            raise LookupError(f"the {name} block names the setup {label!r}; the runs have "
                              f"{', '.join(repr(k) for k in by_label) or 'none'}")
        table = makers[name](list(by_label[label]))
        if table is None:
            raise LookupError(f"the runs of {label!r} make no {name} for its block")
        return f"<!-- {name}: {label} -->\n{to_summary_markdown(table)}\n<!-- /{name} -->"

    return SUMMARY_BLOCK.sub(fill, text)
