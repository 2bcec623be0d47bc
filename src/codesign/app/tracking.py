"""MLflow tracking: the store, the experiment and one run, through an explicit client.

Nothing here touches MLflow's fluent (global) state: every call names its
tracking URI and run id, so jobs that share a process (joblib-style
launchers) cannot leak an active run into each other.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import random
import subprocess
import sys
import time
from collections.abc import Callable, Iterable, Iterator, Mapping
from pathlib import Path
from typing import Any, TypeVar
from urllib.parse import urlparse

from mlflow.entities import Metric, Param, RunStatus, RunTag
from mlflow.exceptions import MlflowException
from mlflow.tracking import MlflowClient

from codesign.project import CHECKOUT, project_root

DEFAULT_PORT = 5000
ROLE_TAG = "codesign.role"  # "optimization" for runs of the app, "report" for report runs
_BATCH_LIMIT = 1000  # MLflow's log_batch limit on metrics per call (params: 100)
T = TypeVar("T")


def default_uri() -> str:
    """The embedded store: ``sqlite:///<project root>/mlflow.db`` (absolute)."""
    return f"sqlite:///{project_root() / 'mlflow.db'}"


def resolve_uri(uri: str | None) -> str:
    """``uri`` itself, or the embedded store when it is None or empty."""
    return uri or default_uri()


def artifact_location(uri: str) -> str | None:
    """Artifact root of a new experiment: ``mlruns/`` beside a SQLite file, else the server's."""
    if uri.startswith("sqlite:///"):
        db = Path(uri.removeprefix("sqlite:///"))
        return (db.parent.resolve() / "mlruns").as_uri()
    return None


@contextlib.contextmanager
def store_lock(uri: str) -> Iterator[None]:
    """Hold ``<db>.lock`` beside a SQLite store (an exclusive ``flock``), for its creation.

    MLflow creates a fresh SQLite store's schema on first use; processes doing that
    at once race (``table ... already exists``, ``CircularDependencyError``).
    Other stores need no lock.
    """
    if not uri.startswith("sqlite:///"):
        yield
        return
    db = Path(uri.removeprefix("sqlite:///"))
    db.parent.mkdir(parents=True, exist_ok=True)
    with open(db.with_name(db.name + ".lock"), "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)


def _retry_race(fn: Callable[[], T], attempts: int = 6) -> T:
    """Run ``fn``, retrying on the SQLite creation race of parallel fresh jobs."""
    for attempt in range(attempts):
        try:
            return fn()
        except Exception as exc:  # sqlalchemy OperationalError or MlflowException
            text = str(exc)
            racing = "already exists" in text or "database is locked" in text
            if not racing or attempt == attempts - 1:
                raise
            time.sleep(0.2 + random.random() * (attempt + 1))
    raise AssertionError("unreachable")


def ensure_experiment(uri: str, name: str) -> str:
    """Create the store and the experiment if needed; return the experiment id."""

    def get_or_create() -> str:
        client = MlflowClient(tracking_uri=uri)
        experiment = client.get_experiment_by_name(name)
        if experiment is not None:
            if experiment.lifecycle_stage == "deleted":
                client.restore_experiment(experiment.experiment_id)
            return experiment.experiment_id
        try:
            return client.create_experiment(name, artifact_location=artifact_location(uri))
        except MlflowException as exc:
            if exc.error_code != "RESOURCE_ALREADY_EXISTS":
                raise
            return client.get_experiment_by_name(name).experiment_id

    with store_lock(uri):
        return _retry_race(get_or_create)


def git_commit() -> str:
    """The checkout's HEAD commit (``+dirty`` when the tree has changes); ``unknown`` for an
    installed package or a checkout outside git."""
    if CHECKOUT is None:
        return "unknown"
    try:
        head, dirty = (subprocess.run(["git", "-C", str(CHECKOUT), *args], capture_output=True,
                                      text=True, timeout=10, check=True).stdout.strip()
                       for args in (["rev-parse", "HEAD"], ["status", "--porcelain"]))
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return head + ("+dirty" if dirty else "")


def flatten(tree: Mapping[str, Any], prefix: str = "") -> dict[str, str]:
    """A nested mapping as ``{"a.b.c": "value"}`` strings (None as ``null``), for MLflow params."""
    flat: dict[str, str] = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping) and value:
            flat.update(flatten(value, f"{name}."))
        else:
            flat[name] = "null" if value is None else str(value)
    return flat


def ui_links(uri: str, experiment_id: str, run_id: str | None = None,
             port: int = DEFAULT_PORT) -> tuple[str, ...]:
    """Links to the runs table (and the run) in the MLflow UI serving ``uri``.

    The 3.18 UI opens experiments in GenAI mode; ``workflowType=machine_learning``
    selects the classic runs table, charts and artifacts.
    """
    scheme = urlparse(uri).scheme
    base = uri.rstrip("/") if scheme in ("http", "https") else f"http://127.0.0.1:{port}"
    links = [f"{base}/#/experiments/{experiment_id}/runs?workflowType=machine_learning"]
    if run_id:
        links.append(f"{base}/#/experiments/{experiment_id}/runs/{run_id}")
    return tuple(links)


class Run:
    """One MLflow run, addressed by id through its own client.

    Attributes:
        uri: the tracking URI.
        run_id: the run's id.
        experiment_id: its experiment's id.
    """

    def __init__(self, uri: str, run_id: str) -> None:
        """Address an existing run.

        Raises:
            LookupError: no such run in this store.
        """
        self.uri = uri
        self.client = MlflowClient(tracking_uri=uri)
        try:
            with store_lock(uri):  # a first call may create the store
                info = self.client.get_run(run_id).info
        except MlflowException as exc:
            raise LookupError(f"no MLflow run {run_id!r} in {uri}") from exc
        self.run_id = info.run_id
        self.experiment_id = info.experiment_id

    @classmethod
    def start(cls, uri: str, experiment: str, name: str, tags: Mapping[str, str]) -> Run:
        """Create a run (and, when needed, the store and the experiment)."""
        experiment_id = ensure_experiment(uri, experiment)
        client = MlflowClient(tracking_uri=uri)
        info = _retry_race(lambda: client.create_run(experiment_id, run_name=name,
                                                     tags={ROLE_TAG: "optimization", **tags}))
        return cls(uri, info.info.run_id)

    def mark_running(self) -> None:
        """Set the status of a reopened run back to RUNNING."""
        self.client.update_run(self.run_id, status="RUNNING")

    @property
    def status(self) -> str:
        """``RUNNING``, ``FINISHED``, ``FAILED``, ``KILLED`` or ``SCHEDULED``."""
        return self.client.get_run(self.run_id).info.status

    @property
    def tags(self) -> dict[str, str]:
        return dict(self.client.get_run(self.run_id).data.tags)

    def delete_tag(self, key: str) -> None:
        with contextlib.suppress(MlflowException):
            self.client.delete_tag(self.run_id, key)

    def log_params(self, params: Mapping[str, str]) -> None:
        items = [Param(k, v) for k, v in params.items()]
        for i in range(0, len(items), 100):
            self.client.log_batch(self.run_id, params=items[i:i + 100])

    def set_tags(self, tags: Mapping[str, str]) -> None:
        self.client.log_batch(self.run_id, tags=[RunTag(k, str(v)) for k, v in tags.items()])

    def log_metrics(self, rows: Iterable[tuple[str, float, int]]) -> None:
        """Log ``(key, value, step)`` rows in as few (transactional) batches as possible."""
        now = int(time.time() * 1000)
        metrics = [Metric(key, float(value), now, int(step)) for key, value, step in rows]
        for i in range(0, len(metrics), _BATCH_LIMIT):
            self.client.log_batch(self.run_id, metrics=metrics[i:i + _BATCH_LIMIT])

    def metric_at(self, key: str, step: int) -> float | None:
        """The value of ``key`` logged at ``step`` (the last one), None if none was."""
        values = [m.value for m in self.client.get_metric_history(self.run_id, key)
                  if m.step == step]
        return values[-1] if values else None

    def metric_steps(self, key: str) -> set[int]:
        """Steps at which ``key`` has been logged."""
        return {m.step for m in self.client.get_metric_history(self.run_id, key)}

    def log_artifact(self, path: Path, artifact_path: str | None = None) -> None:
        self.client.log_artifact(self.run_id, str(path), artifact_path)

    def log_text(self, text: str, artifact_file: str) -> None:
        self.client.log_text(self.run_id, text, artifact_file)

    def has_artifact(self, path: str) -> bool:
        """Whether artifact file or folder ``path`` exists."""
        parent = str(Path(path).parent) if "/" in path else None
        return any(f.path == path for f in self.client.list_artifacts(self.run_id, parent))

    def download(self, path: str, dst: Path) -> Path | None:
        """Download artifact file or folder ``path`` into ``dst``; None when it is absent."""
        if not self.has_artifact(path):
            return None
        dst.mkdir(parents=True, exist_ok=True)
        return Path(self.client.download_artifacts(self.run_id, path, str(dst)))

    def end(self, status: str = "FINISHED") -> None:
        """Mark the run ended (``FINISHED``, ``FAILED`` or ``KILLED``)."""
        RunStatus.from_string(status)  # validates the name
        self.client.set_terminated(self.run_id, status=status)


def serve_ui(port: int = DEFAULT_PORT, host: str = "127.0.0.1") -> None:
    """Print each experiment's runs-table link, then become the MLflow UI on the embedded store.

    The process is replaced by ``mlflow ui`` (``os.execv``), so Ctrl-C and signals reach
    the server itself and leave nothing behind.
    """
    uri = default_uri()
    ensure_experiment(uri, "codesign")
    print(f"MLflow UI for {uri}")
    for experiment in MlflowClient(tracking_uri=uri).search_experiments():
        if experiment.name != "Default":
            link = ui_links(uri, experiment.experiment_id, port=port)[0]
            print(f"  {experiment.name:<20} {link.replace('127.0.0.1', host)}", flush=True)
    os.execv(sys.executable, [sys.executable, "-m", "mlflow", "ui", "--backend-store-uri", uri,
                              "--default-artifact-root", artifact_location(uri) or "",
                              "--host", host, "--port", str(port)])
