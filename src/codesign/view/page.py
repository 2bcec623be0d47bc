"""The view as one self-contained HTML file: the page, its script and style, and the data
(meshes and poses as base64 little-endian integers) inline; it fetches nothing.

Quantisation: a mesh's vertices are int16 over its bounding box (a step of at most
1/65534 of its largest extent); positions int16 over the largest one of the trial
(about 0.1 mm for a trial spanning 3 m); quaternions int16 (a step of 3e-5).
"""

from __future__ import annotations

import base64
import html
import json
from collections.abc import Sequence
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from codesign.cache import write_atomic
from codesign.design import Design
from codesign.view.capture import Part, hand_parts, straight_poses
from codesign.view.trial import ViewTrial

FORMAT = "codesign-view/1"
LIMIT = 32767  # the largest int16


def _b64(values: np.ndarray, dtype: str) -> str:
    return base64.b64encode(np.ascontiguousarray(values, dtype=dtype).tobytes()).decode()


def encode_mesh(part: Part) -> dict[str, Any]:
    """A part as the page reads it: centre ``c`` (m), step ``s`` (m), vertices ``v`` (int16
    offsets from ``c`` in steps), faces ``f`` (uint16, uint32 where ``wide``), colour ``rgb``;
    an object is drawn ``two_sided`` (thinning may have turned a face over)."""
    lo, hi = part.vertices.min(axis=0), part.vertices.max(axis=0)
    centre = (lo + hi) / 2
    step = max(float(np.max(hi - lo)) / 2 / LIMIT, 1e-9)
    wide = len(part.vertices) > 65535
    return {"name": part.name, "rgb": [round(float(c), 3) for c in part.rgba[:3]],
            "c": [round(float(c), 6) for c in centre], "s": step,
            "v": _b64(np.round((part.vertices - centre) / step), "<i2"),
            "f": _b64(part.faces, "<u4" if wide else "<u2"), "wide": wide,
            "faces": len(part.faces), "two_sided": part.name == "object"}


def encode_poses(poses: np.ndarray) -> dict[str, Any]:
    """Poses (..., 7) as the page reads them: ``q`` int16, positions in steps of ``s`` (m),
    quaternions in steps of 1/32767."""
    poses = np.asarray(poses, dtype=float)
    step = max(float(np.max(np.abs(poses[..., :3]))) / LIMIT, 1e-9)
    q = np.concatenate([poses[..., :3] / step, poses[..., 3:] * LIMIT], axis=-1)
    return {"q": _b64(np.clip(np.round(q), -LIMIT, LIMIT), "<i2"), "s": step}


def encode_trial(trial: ViewTrial) -> dict[str, Any]:
    """A trial as the page reads it."""
    record = trial.record
    return {"grasp": trial.grasp_type, "task": trial.task, "success": record.success,
            "failure": record.failure, "steps": record.steps, "dt": trial.frame_seconds,
            "held": trial.track.held, "frames": len(trial.track.poses),
            "object": encode_mesh(trial.object), "poses": encode_poses(np.stack(trial.track.poses))}


def page_data(design: Design, trials: Sequence[ViewTrial], title: str,
              about: Sequence[str]) -> dict[str, Any]:
    """Everything the page shows, as plain data (``FORMAT``)."""
    return {"format": FORMAT, "title": title, "about": list(about),
            "hand": [encode_mesh(p) for p in hand_parts(design)],
            "straight": encode_poses(straight_poses(design)),
            "trials": [encode_trial(t) for t in trials]}


def render_page(data: dict[str, Any]) -> str:
    """The HTML text of the page showing ``data`` (``page_data``)."""
    folder = resources.files("codesign.view")
    text = json.dumps(data, separators=(",", ":")).replace("</", "<\\/")
    return (folder.joinpath("page.html").read_text()
            .replace("{{title}}", html.escape(data["title"]))
            .replace("{{style}}", folder.joinpath("viewer.css").read_text())
            .replace("{{script}}", folder.joinpath("viewer.js").read_text())
            .replace("{{data}}", text))


def write_view(design: Design, trials: Sequence[ViewTrial], path: Path, title: str,
               about: Sequence[str] = ()) -> Path:
    """Write the view of ``design`` and its ``trials`` to ``path`` (atomically); ``path``."""
    page = render_page(page_data(design, trials, title, about))
    return write_atomic(path, lambda tmp: tmp.write_text(page))
