"""Best training success against evaluations, per row of a table: median and IQR over seeds."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from codesign.report.tables import Table

_LINESTYLES = ("-", "--", "-.", ":")  # rows whose medians coincide stay told apart


def curves(table: Table) -> dict[str, np.ndarray]:
    """Per row, its runs' best-of-all training success, shape (n_runs, max budget), NaN-padded."""
    out = {}
    for row in table.rows:
        length = max(r.curve.size for r in row.results)
        stack = np.full((len(row.results), length), np.nan)
        for i, r in enumerate(row.results):
            stack[i, :r.curve.size] = r.curve
        out[row.label] = stack
    return out


def write_convergence(table: Table, path: Path) -> Path:
    """The PNG: one median line per row with its interquartile band (over seeds)."""
    figure = Figure(figsize=(8.5, 4.5), layout="constrained")
    FigureCanvasAgg(figure)
    axes = figure.subplots()
    for i, (label, stack) in enumerate(curves(table).items()):
        x = np.arange(1, stack.shape[1] + 1)
        with warnings.catch_warnings():  # an all-NaN column (a step no run logged) stays NaN
            warnings.simplefilter("ignore", RuntimeWarning)
            low, median, high = np.nanpercentile(stack, [25, 50, 75], axis=0)
        name = label if table.key_header == "Method" else f"{label} fingers"
        axes.plot(x, median, color=f"C{i}", linestyle=_LINESTYLES[i % len(_LINESTYLES)],
                  label=f"{name} (n={stack.shape[0]})")
        if stack.shape[0] > 1:
            axes.fill_between(x, low, high, color=f"C{i}", alpha=0.2, linewidth=0)
    axes.set(xlabel="evaluations", ylabel="best training success so far", ylim=(-0.02, 1.02),
             title=f"{table.title.split(':')[0]}: median and IQR over seeds")
    axes.legend(loc="center left", bbox_to_anchor=(1.01, 0.5))  # beside the curves, not on them
    figure.savefig(path, dpi=110)
    return path


def write_classes(table: Table, path: Path) -> Path:
    """The PNG of a per-class table (``tables.by_class``): per complexity class the runs
    have, one bar per row (its mean over seeds) with a line from min to max over seeds."""
    classes = [c for c in table.columns if c != "overall"
               and any(not np.isnan(row.ours[c][0]) for row in table.rows)]
    figure = Figure(figsize=(7, 4.5), layout="constrained")
    FigureCanvasAgg(figure)
    axes = figure.subplots()
    width = 0.8 / max(len(table.rows), 1)
    x = np.arange(len(classes))
    for i, row in enumerate(table.rows):
        values = np.array([[r.by_class.get(c, np.nan) for c in classes] for r in row.results])
        mean = np.array([row.ours[c][0] for c in classes])
        offset = x + (i - (len(table.rows) - 1) / 2) * width
        name = row.label if table.key_header == "Method" else f"{row.label} fingers"
        axes.bar(offset, mean, width, color=f"C{i}", label=f"{name} (n={len(row.results)})")
        if len(row.results) > 1:
            axes.vlines(offset, values.min(axis=0), values.max(axis=0), color="0.2")
    axes.set_xticks(x, [f"{c} complexity" for c in classes])
    axes.set(ylabel="success on novel objects", ylim=(0, 1.2), yticks=np.linspace(0, 1, 6),
             title=f"{table.title.split(',')[0]}: per complexity class (bars: mean, "
                   "lines: range over seeds)")
    axes.legend(loc="upper center", fontsize="small", ncols=min(len(table.rows), 4))
    figure.savefig(path, dpi=110)
    return path
