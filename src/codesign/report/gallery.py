"""A gallery of the best hands: per row of a table (a method, or a finger count), its best
run's best design re-rendered from its theta, alone and holding one novel object of each
grasp type (the last frame of the grasp schedule), as PNGs beside the report.

A row's best run is the one whose best design (the highest training score of the run)
does best on the novel objects; ties go to the higher training score, then the lower cost.
The pictures holding objects need the run's configuration (its task set and protocol):
records keep it; runs read from MLflow get the hand alone here (the app's runs hold those
pictures among their artifacts, ``best/held_<type>.png``).
"""

from __future__ import annotations

import logging
import os
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from omegaconf import OmegaConf

from codesign.app.artifacts import write_png
from codesign.design import GRASP_TYPES, decode
from codesign.report.collect import RunResult, best_theta
from codesign.report.tables import Row, Table
from codesign.results.store import held_files
from codesign.sim.render import PICTURE_SIZE, render_hand

log = logging.getLogger(__name__)

HAND_FILE = "hand.png"
HELD_FILE = re.compile(r"held_[a-z]+\.png")


@dataclass(frozen=True)
class Entry:
    """One hand of the gallery.

    Attributes:
        label: the row it stands for (``LABO``, ``LABO 3 fingers``).
        result: the run it comes from.
        images: its PNGs (``PICTURE_SIZE``): the hand alone, then holding an object per
            grasp type (none without the run's configuration).
        fingers: its finger count.
        segments: its segments per finger.
    """

    label: str
    result: RunResult
    images: tuple[Path, ...]
    fingers: int
    segments: tuple[int, ...]


def best_run(row: Row) -> RunResult:
    """The run of ``row`` whose best design does best on novel objects (see the module)."""
    def rank(r: RunResult) -> tuple[float, float, float]:
        score = -np.inf if np.isnan(r.score) else r.score
        return r.test["overall"], score, -r.cost

    return max(row.results, key=rank)


def write_gallery(tables: Sequence[Table], uri: str, folder: Path) -> list[Entry]:
    """Render every row's best hand into ``folder/<table>-<row>/`` (``hand.png`` and
    ``held_<type>.png``); ``uri``: where runs without an inline theta keep it. A row whose
    best run has no theta to be found is left out, with a warning."""
    entries = []
    for table in tables:
        for row in table.rows:
            result = best_run(row)
            try:
                theta = best_theta(result, uri)
            except LookupError as err:
                log.warning("gallery: no hand for %s: %s", row.label, err)
                continue
            design = decode(theta, fingers=result.fingers)
            slug = re.sub(r"[^A-Za-z0-9]+", "-", str(row.key)).strip("-")
            out = folder / f"{table.name}-{slug}"
            out.mkdir(parents=True, exist_ok=True)
            for old in _pictures(out):  # a held picture may not be drawn this time
                old.unlink()
            images = [write_png(render_hand(theta, fingers=result.fingers, size=PICTURE_SIZE),
                                out / HAND_FILE)]
            if result.config is not None:
                images += held_files(theta, OmegaConf.create(result.config), out)
            label = row.label if table.key_header == "Method" else f"LABO {row.label} fingers"
            entries.append(Entry(label, result, tuple(images), design.n_fingers,
                                 design.segments))
    _remove_stale(folder, {e.images[0].parent for e in entries})
    return entries


def _pictures(folder: Path) -> list[Path]:
    """The gallery's pictures in one entry's folder."""
    return [p for p in folder.iterdir() if p.name == HAND_FILE or HELD_FILE.fullmatch(p.name)]


def _remove_stale(folder: Path, kept: set[Path]) -> None:
    """Remove the entries of an earlier report from ``folder`` (a row or table no longer
    there): each subfolder not in ``kept`` that holds only gallery pictures."""
    if not folder.is_dir():
        return
    for entry in folder.iterdir():
        if not entry.is_dir() or entry in kept:
            continue
        pictures = _pictures(entry)
        if len(pictures) == sum(1 for _ in entry.iterdir()):
            for picture in pictures:
                picture.unlink()
            entry.rmdir()


def to_markdown(entries: Sequence[Entry], report: Path) -> str:
    """The gallery as a markdown section, images linked relative to the ``report`` file."""
    lines = ["## Best hands", "",
             "Per method (and finger count): the best design of its best run (highest success "
             "on novel objects), re-rendered from the theta in its record, alone and holding "
             "one novel object of each grasp type at the end of the grasp schedule (before "
             "the perturbations).", ""]
    for e in entries:
        r = e.result
        per_type = ", ".join(f"{g} {r.test[g]:.2f}" for g in GRASP_TYPES if not np.isnan(r.test[g]))
        pictures = [f"![{e.label}: {_caption(path)}]"
                    f"({Path(os.path.relpath(path, report.parent)).as_posix()})"
                    for path in e.images]
        lines += [f"### {e.label}", "",
                  f"Run `{r.run_id}` (seed {r.seed}): novel objects {r.test['overall']:.2f} "
                  f"({per_type}), cost {r.cost:.2f}, {e.fingers} fingers, segments "
                  f"{'-'.join(map(str, e.segments))}.", "", " ".join(pictures), ""]
    return "\n".join(lines)


def _caption(image: Path) -> str:
    """``hand`` or ``holding a power object``, from the picture's file name."""
    return "hand" if image.name == HAND_FILE else \
        f"holding a {image.stem.removeprefix('held_')} object"
