"""Files a run leaves behind: the best design (JSON, URDF, pictures, grasp GIF), the
convergence plot and a CSV of every evaluation.

Figures use matplotlib's object API on an Agg canvas, so no global backend is set.
"""

from __future__ import annotations

import csv
import json
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from PIL import Image, ImageDraw

from codesign.app.ledger import Record
from codesign.design import GRASP_TYPES

GIF_FRAME_MS = 80


def write_theta(record: Record, meta: Mapping[str, object], path: Path) -> Path:
    """The best design vector with its score and provenance, as JSON."""
    payload = {"evaluation": record.evaluation, "score": record.score, "cost": record.cost,
               "train_success": record.success, **meta, "theta": list(record.theta)}
    path.write_text(json.dumps(payload, indent=1))
    return path


def write_png(image: np.ndarray, path: Path) -> Path:
    Image.fromarray(image).save(path)
    return path


def write_held(pictures: Mapping[str, np.ndarray | None], folder: Path) -> list[Path]:
    """``held_<grasp type>.png`` in ``folder`` for each picture (None: none to write)."""
    return [write_png(image, folder / f"held_{g}.png") for g, image in pictures.items()
            if image is not None]


def write_grasp_gif(clips: Mapping[str, Sequence[np.ndarray]], path: Path) -> Path:
    """One animated GIF with the grasp clips side by side, each labelled with its grasp type.

    Args:
        clips: frames (H, W, 3) uint8 per grasp type; shorter clips hold their last frame.
        path: the GIF to write.
    """
    names = [g for g in clips if len(clips[g])]
    length = max(len(clips[g]) for g in names)
    frames = []
    for i in range(length):
        tiles = [clips[g][min(i, len(clips[g]) - 1)] for g in names]
        image = Image.fromarray(np.concatenate(tiles, axis=1))
        draw = ImageDraw.Draw(image)
        x = 0
        for g, tile in zip(names, tiles, strict=True):
            draw.text((x + 6, 4), g, fill=(0, 0, 0))
            x += tile.shape[1]
        frames.append(image.quantize(colors=128))
    frames[0].save(path, save_all=True, append_images=frames[1:], duration=GIF_FRAME_MS, loop=0)
    return path


def write_convergence(records: Sequence[Record], path: Path, title: str) -> Path:
    """Best-of-all training success and best score against evaluations."""
    n = np.array([r.evaluation for r in records])
    success = np.array([r.success["overall"] for r in records])
    scores = np.array([np.nan if r.score is None else r.score for r in records])
    best_scores = np.fmax.accumulate(scores)
    figure = Figure(figsize=(7, 5.5), layout="constrained")
    FigureCanvasAgg(figure)
    top, bottom = figure.subplots(2, 1, sharex=True)
    top.scatter(n, success, s=8, color="0.6", label="each evaluation")
    top.step(n, np.maximum.accumulate(success), where="post", color="C0", label="best so far")
    top.set(ylabel="training success", ylim=(-0.02, 1.02), title=title)
    top.legend(loc="lower right")
    bottom.scatter(n, scores, s=8, color="0.6")
    bottom.step(n, best_scores, where="post", color="C1")
    bottom.set(xlabel="evaluations", ylabel="score (best so far)")
    figure.savefig(path, dpi=110)
    return path


def write_evaluations_csv(records: Sequence[Record], task_names: Sequence[str], path: Path) -> Path:
    """Every evaluation: number, score, cost, rejection, success rates, per-task 0/1, theta."""
    types = [g for g in GRASP_TYPES if any(g in r.success for r in records)]
    dim = len(records[0].theta) if records else 0
    header = (["evaluation", "score", "cost", "rejection", "success"]
              + [f"success_{g}" for g in types] + [f"task:{t}" for t in task_names]
              + [f"theta_{i:03d}" for i in range(dim)])
    with open(path, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(header)
        for r in records:
            writer.writerow([r.evaluation, "" if r.score is None else repr(r.score), repr(r.cost),
                             r.rejection or "", r.success["overall"]]
                            + [r.success.get(g, "") for g in types] + list(r.successes)
                            + [repr(v) for v in r.theta])
    return path
