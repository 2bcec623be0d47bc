"""Best training success against evaluations, per row of a table: median and IQR over seeds."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from codesign.report.tables import Table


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
    figure = Figure(figsize=(7, 4.5), layout="constrained")
    FigureCanvasAgg(figure)
    axes = figure.subplots()
    for i, (label, stack) in enumerate(curves(table).items()):
        x = np.arange(1, stack.shape[1] + 1)
        with warnings.catch_warnings():  # an all-NaN column (a step no run logged) stays NaN
            warnings.simplefilter("ignore", RuntimeWarning)
            low, median, high = np.nanpercentile(stack, [25, 50, 75], axis=0)
        name = label if table.key_header == "Method" else f"{label} fingers"
        axes.plot(x, median, color=f"C{i}", label=f"{name} (n={stack.shape[0]})")
        if stack.shape[0] > 1:
            axes.fill_between(x, low, high, color=f"C{i}", alpha=0.2, linewidth=0)
    axes.set(xlabel="evaluations", ylabel="best training success so far", ylim=(-0.02, 1.02),
             title=f"{table.title.split(':')[0]}: median and IQR over seeds")
    axes.legend(loc="lower right")
    figure.savefig(path, dpi=110)
    return path
