"""A run's record: everything about it that is worth keeping, as small files meant for git.

One folder per run, ``<results_dir>/<experiment>/<record id>/`` (the record id is the
MLflow run id of the run's first store; a fresh id for a run that continues a finished
shorter one, ``RunRecord.extended``), holds three files, each rewritten atomically
(``codesign.cache.write_atomic``) after every batch:

- ``record.json``: the format, the run's name, experiment, status (MLflow's words:
  RUNNING, FINISHED, KILLED, FAILED) and why it stopped, its configuration (the YAML
  that ``resume`` merges, and resolved), its tags (``git_commit``, ``taskset_digest``,
  ``code_digest``, ``config_digest``...), its inputs' manifests (``inputs.json``), the
  training and novel tasks, the best design so far, once finished the final
  evaluation on the novel objects (per task, per grasp type, per complexity class), and
  ``machines``: one segment per process that made or continued the run, from which
  evaluation on, with its CPU and float kernels (``codesign.app.machine.segment``).
- ``ledger.jsonl.gz``: one JSON line per batch, ``{"batch": i, "records": [...]}``, each
  record ``dataclasses.asdict(Record)``, read back with ``Record.from_json`` (so fields
  added to ``Record`` pass through unchanged).
- ``state.json.gz``: the optimizer's resume state (``codesign.app.state``, strict JSON
  naming the record id), after the last recorded batch. An array in it that holds exactly
  the ledger's first n designs (the optimizers keep every design told: 0.3 MB at 200
  evaluations) is written as ``{"__ledger_theta__": {"kind": ..., "rows": n}}`` and
  restored from the ledger on reading.

The gzip files are written with a fixed timestamp: the same content gives the same bytes.
"""

from __future__ import annotations

import base64
import gzip
import json
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from codesign.app import state as state_file
from codesign.app.config import RUNTIME_KEYS
from codesign.app.ledger import PAPER_SELECTION, Record, select
from codesign.cache import key_digest, write_atomic
from codesign.optim.configs import LABO_ADDED

FORMAT = "codesign-record/1"
RECORD_FILE, LEDGER_FILE, STATE_FILE = "record.json", "ledger.jsonl.gz", "state.json.gz"
RECORD_TAG = "codesign.record"  # MLflow tag: the id of the record a run is kept in
DIGEST_TAG = "config_digest"  # what the run computes (the config without where/how it runs)


class RecordError(ValueError):
    """A folder that is not a readable run record (one line says what is wrong)."""


# Keys added to the config after runs were recorded (their paths), with the value that
# computes what a config without them did: left out of the digest while they hold it, so
# that the records made before they existed keep their digests (``resume=auto`` finds them).
LATER_KEYS: dict[tuple[str, ...], Any] = {("world",): "v2",  # codesign.sim.grasps.LEGACY_WORLD
                                          ("protocol", "test"): None, ("best_by",): PAPER_SELECTION,
                                          ("protocol", "rescore"): None,
                                          ("protocol", "rescore_top"): 1,
                                          **{("method", "options", k): v
                                             for k, v in LABO_ADDED.items()}}


def _without(tree: dict[str, Any], path: tuple[str, ...], neutral: Any) -> dict[str, Any]:
    """``tree`` without the key at ``path`` where it holds ``neutral``."""
    head, *rest = path
    if head not in tree:
        return tree
    if not rest:
        return {k: v for k, v in tree.items() if k != head} if tree[head] == neutral else tree
    section = tree[head]
    return {**tree, head: _without(section, tuple(rest), neutral)} \
        if isinstance(section, dict) else tree


def without_later_keys(config: dict[str, Any]) -> dict[str, Any]:
    """``config`` (resolved) without the ``LATER_KEYS`` that hold their old behaviour: what
    a run made before those keys existed recorded."""
    for path, neutral in LATER_KEYS.items():
        config = _without(config, path, neutral)
    return config


def config_digest(resolved: dict[str, Any]) -> str:
    """A digest of a resolved config without the keys that say where and how it runs (and
    without ``LATER_KEYS`` at their old behaviour)."""
    return key_digest(without_later_keys({k: v for k, v in resolved.items()
                                          if k not in RUNTIME_KEYS}), 16)


def lineage_digest(resolved: dict[str, Any]) -> str:
    """``config_digest`` of a resolved config without its budget: the runs that differ only
    in how many designs they evaluate share it (a GP method's ``n_init`` grows with the
    budget, so its runs of two budgets do not)."""
    return config_digest({k: v for k, v in resolved.items() if k != "budget"})


def is_record(path: str | Path) -> bool:
    """Whether ``path`` is a record folder (holds ``record.json``)."""
    return (Path(path).expanduser() / RECORD_FILE).is_file()


_LEDGER_THETA = "__ledger_theta__"
_ARRAYS = ("__tensor__", "__ndarray__")


def _theta_data(records: list[Record], rows: int) -> str:
    """The first ``rows`` designs as ``codesign.app.state`` writes a float64 array's data."""
    thetas = np.asarray([r.theta for r in records[:rows]], dtype="<f8")
    return base64.b64encode(thetas.tobytes()).decode("ascii")


def _compact(node: Any, records: list[Record]) -> Any:
    """``node`` (decoded state JSON) with arrays of the ledger's designs as references."""
    if isinstance(node, list):
        return [_compact(v, records) for v in node]
    if not isinstance(node, dict):
        return node
    if len(node) == 1 and next(iter(node)) in _ARRAYS:
        (kind, spec), = node.items()
        shape = spec.get("shape") if isinstance(spec, dict) else None
        if isinstance(shape, list) and spec.get("dtype") == "float64" and len(shape) == 2 \
                and records and shape[1] == len(records[0].theta) and shape[0] <= len(records) \
                and spec.get("data") == _theta_data(records, shape[0]):
            return {_LEDGER_THETA: {"kind": kind, "rows": shape[0]}}
        return node
    return {k: _compact(v, records) for k, v in node.items()}


def _expand(node: Any, records: list[Record]) -> Any:
    """The inverse of ``_compact``."""
    if isinstance(node, list):
        return [_expand(v, records) for v in node]
    if not isinstance(node, dict):
        return node
    if set(node) == {_LEDGER_THETA}:
        ref = node[_LEDGER_THETA]
        rows = int(ref["rows"])
        if ref["kind"] not in _ARRAYS or not 0 <= rows <= len(records):
            raise ValueError(f"a reference to {rows} designs of a {len(records)}-design ledger")
        dim = len(records[0].theta) if records else 0
        return {ref["kind"]: {"dtype": "float64", "shape": [rows, dim],
                              "data": _theta_data(records, rows)}}
    return {k: _expand(v, records) for k, v in node.items()}


def _write_gzip(path: Path, text: str) -> None:
    data = gzip.compress(text.encode(), mtime=0)
    write_atomic(path, lambda tmp: tmp.write_bytes(data))


def _now() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())


@dataclass
class RunRecord:
    """One run's record, in memory.

    Attributes:
        folder: where it lives.
        meta: the content of ``record.json``.
        batches: the ledger, batch by batch.
        state: the optimizer state file's text (``codesign.app.state``), None before a batch.
    """

    folder: Path
    meta: dict[str, Any]
    batches: list[tuple[Record, ...]] = field(default_factory=list)
    state: str | None = None

    @property
    def id(self) -> str:
        return str(self.meta["id"])

    @property
    def records(self) -> list[Record]:
        return [r for batch in self.batches for r in batch]

    @property
    def seconds(self) -> list[float]:
        """Wall seconds per design of its timed evaluations (``Record.seconds``)."""
        return [r.seconds for r in self.records if r.seconds is not None]

    @property
    def finished(self) -> bool:
        return _finished(self.meta)

    @classmethod
    def new(cls, folder: Path, record_id: str, **meta: Any) -> RunRecord:
        """A record of no evaluations yet (``meta``: name, experiment, config, params,
        tags, inputs, tasks)."""
        return cls(folder, {"format": FORMAT, "id": record_id, "status": "RUNNING",
                            "stopped": None, "created": _now(), "evaluations": 0, "best": None,
                            "final": None, **meta})

    def checkpoint(self, batches: list[tuple[Record, ...]], state_text: str | None) -> None:
        """Record the ledger and the optimizer state after a batch (files first, then
        ``record.json``, which names the count)."""
        self.batches = list(batches)
        lines = [json.dumps({"batch": i, "records": [asdict(r) for r in batch]})
                 for i, batch in enumerate(self.batches, start=1)]
        _write_gzip(self.folder / LEDGER_FILE, "".join(line + "\n" for line in lines))
        if state_text is not None:
            self.state = state_text
            compact = _compact(json.loads(state_text), self.records)
            _write_gzip(self.folder / STATE_FILE, json.dumps(compact, separators=(",", ":")))
        best = select(self.records, PAPER_SELECTION)
        shown = None if best is None else best.as_rescored()
        self.meta["evaluations"] = len(self.records)
        self.meta["best"] = None if best is None else {
            "evaluation": best.evaluation, "score": shown.score, "cost": best.cost,
            "success": shown.success, "theta": list(best.theta)}
        self.save()

    def save(self, **changes: Any) -> None:
        """Write ``record.json`` with ``changes`` applied (e.g. ``status="KILLED"``)."""
        self.meta.update(changes, updated=_now())
        self.folder.mkdir(parents=True, exist_ok=True)
        text = json.dumps(self.meta, indent=1, allow_nan=False)
        write_atomic(self.folder / RECORD_FILE, lambda tmp: tmp.write_text(text + "\n"))

    def extended(self, folder: Path, record_id: str, **meta: Any) -> RunRecord:
        """A new record ``record_id`` in ``folder`` holding this record's evaluations and
        optimizer state as the first of a longer run's (``meta``: that run's name, config,
        params, tags, inputs, tasks...), KILLED so that a resume continues it. Their
        times are left out (``seconds`` and ``cpu_seconds`` None): the longer run did not
        spend them.

        Raises:
            codesign.app.state.StateError: this record's optimizer state is broken.
        """
        saved = self.optimizer_state()
        if saved is None:
            raise state_file.StateError(f"record {self.id} has no optimizer state")
        longer = RunRecord.new(folder, record_id, **{**meta, "status": "KILLED",
                                                     "machines": self.meta.get("machines", [])})
        batches = [tuple(replace(r, seconds=None, cpu_seconds=None) for r in batch)
                   for batch in self.batches]
        longer.checkpoint(batches, state_file.dumps(record_id, *saved))
        return longer

    def optimizer_state(self) -> tuple[int, dict[str, Any]] | None:
        """``(evaluations told, state)`` from ``state.json.gz``, None when there is none.

        Raises:
            codesign.app.state.StateError: a state that is broken or of another record.
        """
        return None if self.state is None else state_file.loads(self.state, self.id)

    def size(self) -> int:
        """Bytes on disk of the record's files."""
        return sum(p.stat().st_size for p in self.folder.iterdir() if p.is_file())


def _finished(meta: dict[str, Any]) -> bool:
    """Whether the run a ``record.json`` content describes finished its budget."""
    return meta["status"] == "FINISHED"


def _folders(root: Path) -> list[Path]:
    """The record folders under ``root`` (itself included), sorted."""
    return [p.parent for p in sorted(root.rglob(RECORD_FILE))]


def read_meta(folder: Path) -> dict[str, Any]:
    """The content of ``folder``'s ``record.json`` alone (no ledger read).

    Raises:
        RecordError: no readable ``record.json`` there, or one of another format.
    """
    try:
        meta = json.loads((folder / RECORD_FILE).read_text())
    except (OSError, ValueError) as err:
        raise RecordError(f"{folder} holds no readable {RECORD_FILE} ({err})") from err
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise RecordError(f"{folder / RECORD_FILE} is not a {FORMAT} file")
    return meta


def read(folder: str | Path) -> RunRecord:
    """The record in ``folder``.

    Raises:
        RecordError: no record there, another format, or a ledger that does not parse.
    """
    folder = Path(folder).expanduser()
    meta = read_meta(folder)
    batches: list[tuple[Record, ...]] = []
    ledger = folder / LEDGER_FILE
    try:
        if ledger.is_file():
            for line in gzip.decompress(ledger.read_bytes()).decode().splitlines():
                batches.append(tuple(Record.from_json(r) for r in json.loads(line)["records"]))
        state = folder / STATE_FILE
        state_text = None
        if state.is_file():
            records = [r for batch in batches for r in batch]
            state_text = json.dumps(_expand(json.loads(gzip.decompress(state.read_bytes())),
                                            records), separators=(",", ":"))
    except (OSError, ValueError, KeyError, TypeError, EOFError) as err:
        raise RecordError(f"{folder}: broken {ledger.name} or {STATE_FILE} ({err})") from err
    numbers = [r.evaluation for batch in batches for r in batch]
    if numbers != list(range(1, len(numbers) + 1)):
        raise RecordError(f"{ledger}: evaluations are not numbered 1..{len(numbers)}")
    return RunRecord(folder, meta, batches, state_text)


def find(results_dir: str | Path) -> list[RunRecord]:
    """Every record under ``results_dir`` (a record folder itself, or any folder above
    records), sorted by folder.

    Raises:
        RecordError: ``results_dir`` is not a folder, or a record there is unreadable.
    """
    root = Path(results_dir).expanduser()
    if not root.is_dir():
        raise RecordError(f"{root} is not a folder of run records")
    return [read(folder) for folder in _folders(root)]


def matching(results_dir: str | Path, experiment: str, digest: str) -> RunRecord | None:
    """The most advanced record of ``experiment`` whose config digest is ``digest`` (chosen
    by the ``record.json`` files alone: only its own ledger is read).

    Raises:
        RecordError: a record there that is unreadable.
    """
    folder = Path(results_dir).expanduser() / experiment
    if not folder.is_dir():
        return None
    metas = [(path, read_meta(path)) for path in _folders(folder)]
    found = [(_finished(m), int(m["evaluations"]), path) for path, m in metas
             if m["tags"].get(DIGEST_TAG) == digest]
    return read(max(found, key=lambda f: f[:2])[2]) if found else None


def shorter(results_dir: str | Path, experiment: str, lineage: str,
            budget: int) -> RunRecord | None:
    """The finished record of ``experiment`` with ``lineage_digest`` ``lineage`` and the
    largest budget below ``budget`` (chosen by the ``record.json`` files alone), None when
    there is none or its batches are not all full: a run of ``budget`` would ask its
    designs in the same batches, so it can continue from there.

    Raises:
        RecordError: a record there that is unreadable.
    """
    folder = Path(results_dir).expanduser() / experiment
    if not folder.is_dir():
        return None
    found = [(int(m["params"]["budget"]), path) for path, m in
             ((path, read_meta(path)) for path in _folders(folder))
             if _finished(m) and int(m["params"].get("budget", budget)) < budget
             and lineage_digest(m["params"]) == lineage]
    if not found:
        return None
    record = read(max(found)[1])
    batch = record.meta["params"]["batch"]
    return record if all(len(b) == batch for b in record.batches) else None
