"""Where a design comes from, read so that it gives the hand a run evaluated.

A theta alone does not say its hand: a run with the finger count fixed at k evaluates
``decode(theta, fingers=k)``, whose hand differs from ``decode(theta)`` whenever theta's
own finger dimension says another count. A *design file* says everything: what a run
writes as ``best/theta.json`` is a JSON object with

* ``theta``: the 185 numbers in [0, 1];
* ``fingers``: the finger count of the hand the run evaluated (``decode(theta,
  fingers=fingers)`` is that hand, fixed or not);
* ``segments``: that hand's segment count per finger (checked when read);
* ``fixed_fingers``: the finger count the run fixed, null for a free one;
* ``layout_version``: ``LAYOUT_VERSION`` of the layout theta is written in (a file
  without it predates the field and is read as version 1).

``read_source`` takes such a file, a run record (its folder ``results/<experiment>/<id>/``,
its ``record.json``, or its id, looked up under a results folder), or a bare JSON list
together with the finger count it was evaluated with.
"""

from __future__ import annotations

import json
import os
import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from codesign.design.hand import Design, check_fingers, check_theta, decode
from codesign.design.layout import DIM, MAX_FINGERS
from codesign.project import project_root

LAYOUT_VERSION = 1  # bump with any change of ``layout.BLOCKS`` or of what decode makes of them
RECORD_FILE = "record.json"
RECORD_FORMAT = "codesign-record/1"
RESULTS_ENV = "CODESIGN_RESULTS"  # the results folder run ids are looked up in, as the app's
FREE = "free"  # ``fingers`` of a bare theta whose finger count is its own
SOURCES = ("a run record folder (results/<experiment>/<id>), its record.json, a run id, or "
           "a design JSON (a run's best/theta.json)")
_RUN_ID = re.compile(r"[0-9a-f]{8,32}")


class SourceError(ValueError):
    """A design source that cannot be read or does not say its hand; one line."""


@dataclass(frozen=True)
class DesignSource:
    """A design and the finger count it was evaluated with.

    Attributes:
        theta: the design vector, shape (185,).
        fingers: the finger count of the evaluated hand; None: theta's own (a free draw).
        origin: where it came from, for messages and provenance.
        fixed_fingers: the finger count its run fixed, None for a free run or not known.
        record: the run record's ``record.json`` content, when read from a record.
    """

    theta: np.ndarray
    fingers: int | None
    origin: str
    fixed_fingers: int | None = None
    record: Mapping[str, Any] | None = None

    @property
    def design(self) -> Design:
        """The hand that was evaluated: ``decode(theta, fingers=fingers)``."""
        return decode(self.theta, fingers=self.fingers)


def design_fields(theta: np.ndarray, fixed_fingers: int | None) -> dict[str, Any]:
    """What a design file carries beside theta (185,) so that it says its hand."""
    design = decode(theta, fingers=fixed_fingers)
    return {"fingers": design.n_fingers, "segments": list(design.segments),
            "fixed_fingers": fixed_fingers, "layout_version": LAYOUT_VERSION}


def default_results_dir() -> Path:
    """``$CODESIGN_RESULTS``, else the repository's ``results/`` (the app's default)."""
    return Path(os.environ.get(RESULTS_ENV) or project_root() / "results")


def parse_fingers(text: str | None) -> int | str | None:
    """``--fingers`` as given: None (not given), ``FREE`` or an integer in 2..6.

    Raises:
        SourceError: anything else.
    """
    if text is None or text == FREE:
        return text
    try:
        fingers = int(text)
        check_fingers(fingers)
    except ValueError:
        raise SourceError(f"--fingers must be {FREE} or an integer in 2..{MAX_FINGERS}, "
                          f"got {text!r}") from None
    return fingers


def read_source(text: str, fingers: int | str | None = None,
                results_dir: Path | None = None) -> DesignSource:
    """The design ``text`` names (see the module docstring for what it may name).

    Args:
        text: a path or a run id.
        fingers: the finger count the design was evaluated with, ``FREE`` for theta's own;
            needed for a bare theta list, and must agree with a source that says it.
        results_dir: where run ids are looked up; ``default_results_dir()`` by default.

    Raises:
        SourceError: one line naming the source, what is wrong and what is allowed.
    """
    path = Path(text).expanduser()
    if path.is_dir():
        path = path / RECORD_FILE
        if not path.is_file():
            raise SourceError(f"{text}: a folder without {RECORD_FILE}; give {SOURCES}")
    elif not path.exists() and _RUN_ID.fullmatch(text):
        path = _find_run(text, results_dir or default_results_dir())
    data = _read_json(path)
    if isinstance(data, dict) and data.get("format") == RECORD_FORMAT:
        source = _from_record(data, path)
    elif isinstance(data, dict) and "fingers" in data:
        source = _from_design_file(data, path)
    else:
        source = _from_bare(data, path, fingers)
    return _agreed(source, fingers)


def _find_run(run_id: str, results_dir: Path) -> Path:
    found = sorted(results_dir.glob(f"*/{run_id}*/{RECORD_FILE}"))
    if len(found) != 1:
        what = "no run record" if not found else f"{len(found)} run records"
        raise SourceError(f"{run_id}: {what} with that id under {results_dir}; give {SOURCES}")
    return found[0]


def _read_json(path: Path) -> Any:
    try:
        return json.loads(path.read_bytes())
    except OSError as err:
        raise SourceError(f"{path}: cannot read it ({err.strerror or err}); give {SOURCES}") \
            from err
    except (ValueError, RecursionError) as err:
        reason = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise SourceError(f"{path}: not JSON ({reason}); give {SOURCES}") from err


def _theta(value: Any, path: Path) -> np.ndarray:
    """``value`` as theta (185,), or one line naming what is wrong."""
    if not isinstance(value, list):
        kind = {str: "string", dict: "object", type(None): "null", bool: "boolean"}.get(
            type(value), "number")
        raise SourceError(f"{path}: theta is a JSON {kind}; give a list of {DIM} numbers")
    if len(value) != DIM:
        raise SourceError(f"{path}: theta has {len(value)} values; give a list of {DIM} numbers")
    for i, v in enumerate(value):
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise SourceError(f"{path}: theta[{i}] is {json.dumps(v)[:40]}, not a number")
    try:
        return check_theta(np.asarray(value, dtype=float))
    except ValueError as err:
        raise SourceError(f"{path}: {err}") from err


def _checked(source: DesignSource, says: Mapping[str, Any], version: Any) -> DesignSource:
    """``source`` once its layout version and the hand ``says`` (fingers, segments) agree
    with what this code decodes."""
    if version is not None and version != LAYOUT_VERSION:
        raise SourceError(f"{source.origin}: written for design layout version {version}; "
                          f"this code reads version {LAYOUT_VERSION}")
    design = source.design
    decoded = {"fingers": design.n_fingers, "segments": list(design.segments)}
    for key, value in decoded.items():
        if key in says and says[key] != value:
            raise SourceError(f"{source.origin}: says {key} {says[key]} but its theta decodes "
                              f"to {value}; it was written for another design layout")
    return source


def _from_record(meta: Mapping[str, Any], path: Path) -> DesignSource:
    """The best design of a run record: its final one, else its best so far."""
    final, best = meta.get("final"), meta.get("best")
    chosen = final or best
    if not chosen or "theta" not in chosen:
        raise SourceError(f"{path}: the run has no best design yet (status {meta.get('status')})")
    fixed = meta.get("params", {}).get("fingers")
    source = DesignSource(_theta(chosen["theta"], path), fixed, str(path.parent), fixed, meta)
    return _checked(source, final or {}, (final or {}).get("layout_version"))


def _from_design_file(data: Mapping[str, Any], path: Path) -> DesignSource:
    fingers, fixed = data["fingers"], data.get("fixed_fingers")
    for key, value in (("fingers", fingers), ("fixed_fingers", fixed)):
        try:
            check_fingers(value)
        except ValueError:
            raise SourceError(f"{path}: {key} is {json.dumps(value)[:40]}; give an integer "
                              f"in 2..{MAX_FINGERS}") from None
    if "theta" not in data:
        raise SourceError(f"{path}: the JSON object has no 'theta' key; give {SOURCES}")
    source = DesignSource(_theta(data["theta"], path), fingers, str(path), fixed)
    return _checked(source, data, data.get("layout_version"))


def _from_bare(data: Any, path: Path, fingers: int | str | None) -> DesignSource:
    """A theta that does not say its finger count: ``fingers`` must."""
    if isinstance(data, dict):
        if "theta" not in data:
            raise SourceError(f"{path}: the JSON object has no 'theta' key; give {SOURCES}")
        data = data["theta"]
    theta = _theta(data, path)
    if fingers is None:
        raise SourceError(f"{path}: a bare theta does not say its finger count; add "
                          f"--fingers K (the count its run fixed) or --fingers {FREE}")
    return DesignSource(theta, None if fingers == FREE else int(fingers), str(path),
                        None if fingers == FREE else int(fingers))


def _agreed(source: DesignSource, fingers: int | str | None) -> DesignSource:
    """``source`` once a given ``fingers`` agrees with the finger count it says."""
    if fingers is None:
        return source
    wanted = decode(source.theta).n_fingers if fingers == FREE else fingers
    says = source.design.n_fingers
    if wanted != says:
        raise SourceError(f"{source.origin}: its hand has {says} fingers; --fingers {fingers} "
                          f"would make another hand (leave --fingers out)")
    return source
