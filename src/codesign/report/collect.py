"""Finished optimization runs, from run records (``results/``), an MLflow experiment or a
sweep folder."""

from __future__ import annotations

import hashlib
import json
import tempfile
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from mlflow.entities import Run as MlflowRun
from mlflow.exceptions import MlflowException
from mlflow.tracking import MlflowClient

from codesign.app.ledger import PAPER_SELECTION
from codesign.app.loop import CPU_METRIC, SECONDS_METRIC
from codesign.app.tracking import ROLE_TAG
from codesign.design import GRASP_TYPES
from codesign.project import project_root
from codesign.results.record import RecordError, RunRecord, find, without_later_keys
from codesign.results.retest import RETESTS_FILE, RETESTS_TAG, retests
from codesign.sim.grasps import LEGACY_WORLD
from codesign.sim.objects import COMPLEXITY_CLASSES

CURVE_METRIC = "train/best_success"
SUCCESS_KEYS = (*GRASP_TYPES, "overall")


@dataclass(frozen=True)
class RunResult:
    """What the report needs of one finished run.

    Attributes:
        run_id: the MLflow run.
        experiment_id: its experiment.
        method, fingers, seed, taskset, protocol, budget: its setup (fingers None: free).
        world: its grasp world (``codesign.sim.grasps.WORLDS``; runs made before worlds had
            names: ``LEGACY_WORLD``).
        test: the best design's success on novel objects, per grasp type and ``overall``.
        cost: the best design's morphology cost.
        curve: best-of-all training success after each evaluation (index 0: evaluation 1).
        by_class: its success on novel objects per complexity class present (low, medium,
            high).
        score: its training score (the objective it was chosen by).
        train_success: its success on the training tasks.
        theta: its design vector (185,) where the source holds it inline (records), else
            None (``best_theta`` fetches it).
        config: its resolved configuration where the source keeps it (records), else None.
        seconds: wall seconds of each evaluation (index 0: evaluation 1), NaN where it was
            not timed (runs made before timing, or evaluations a resume restored).
        cpu_seconds: CPU seconds of each evaluation, its re-score included (index 0:
            evaluation 1), NaN where it was not measured (runs made before CPU time was).
        best_by: the rule that chose the best design (``codesign.app.ledger.SELECTIONS``;
            runs made before the option: ``score``).
        retested: the entries of ``codesign.results.retest`` by rule (the chosen design's
            evaluation, ``same_as_final``, ``test_success``...), from a record's
            ``retests.json`` or the copy ``results load`` gave its MLflow run; else empty.
        variant: "" for the first configuration of its method label among the records
            gathered, else what its ``method`` configuration changes (``labo with
            surrogate=raw``): runs of two versions of one method never share a row.
    """

    run_id: str
    experiment_id: str
    method: str
    fingers: int | None
    seed: int
    taskset: str
    protocol: str
    budget: int
    test: dict[str, float]
    cost: float
    curve: np.ndarray = field(repr=False)
    world: str = LEGACY_WORLD
    by_class: dict[str, float] = field(default_factory=dict)
    score: float = float("nan")
    train_success: float = float("nan")
    theta: tuple[float, ...] | None = field(default=None, repr=False)
    config: dict | None = field(default=None, repr=False)
    seconds: np.ndarray = field(default_factory=lambda: np.empty(0), repr=False)
    cpu_seconds: np.ndarray = field(default_factory=lambda: np.empty(0), repr=False)
    best_by: str = PAPER_SELECTION
    retested: dict[str, dict[str, Any]] = field(default_factory=dict, repr=False)
    variant: str = ""


def _retested(client: MlflowClient, run: MlflowRun) -> dict[str, dict[str, Any]]:
    """The retests a run holds (``results load`` copies a record's), ``{}`` when none."""
    if RETESTS_TAG not in run.data.tags:
        return {}
    with tempfile.TemporaryDirectory(prefix="codesign-retests-") as tmp:
        return json.loads(Path(client.download_artifacts(run.info.run_id, RETESTS_FILE,
                                                         tmp)).read_text())


def _history(client: MlflowClient, run_id: str, key: str, budget: int) -> np.ndarray:
    """Metric ``key`` of each evaluation 1..``budget`` (index 0: evaluation 1), NaN where
    the run did not log it."""
    values = np.full(budget, np.nan)
    for m in sorted(client.get_metric_history(run_id, key), key=lambda m: m.step):
        if 1 <= m.step <= budget:
            values[m.step - 1] = m.value
    return values


def _result(client: MlflowClient, run: MlflowRun) -> RunResult | None:
    """The run's result, None when it is unfinished or tested nothing."""
    tags, metrics = run.data.tags, run.data.metrics
    if run.info.status != "FINISHED":
        return None
    if "test/success" not in metrics:  # every design was rejected: nothing was tested
        return None
    curve, seconds, cpu = (_history(client, run.info.run_id, key, int(tags["budget"]))
                           for key in (CURVE_METRIC, SECONDS_METRIC, CPU_METRIC))
    return RunResult(
        run_id=run.info.run_id, experiment_id=run.info.experiment_id, method=tags["method"],
        fingers=None if tags["fingers"] == "free" else int(tags["fingers"]), seed=int(tags["seed"]),
        taskset=tags["taskset"], protocol=tags["protocol"], budget=int(tags["budget"]),
        test={k: metrics.get("test/success" if k == "overall" else f"test/success_{k}", np.nan)
              for k in SUCCESS_KEYS},
        cost=metrics["best/cost"], curve=curve, world=tags.get("world", LEGACY_WORLD),
        by_class={c: metrics[f"test/success_class_{c}"] for c in COMPLEXITY_CLASSES
                  if f"test/success_class_{c}" in metrics},
        score=metrics.get("best/score", np.nan),
        train_success=metrics.get("best/train_success", np.nan), seconds=seconds,
        cpu_seconds=cpu, best_by=tags.get("best_by", PAPER_SELECTION),
        retested=_retested(client, run))


@dataclass(frozen=True)
class LeftOut:
    """A run the tables leave out: unfinished, failed, or finished with nothing tested.

    Attributes:
        run_id: the MLflow run (a record's id is its first store's run id).
        name: its name (``labo-free-s1``); experiment: its experiment.
        evaluations: the designs it evaluated, of its ``budget``.
        status: MLflow's word (RUNNING, KILLED: stopped before its budget, FAILED, or
            FINISHED with every design rejected).
        method, fingers, seed, taskset, protocol, best_by, variant, world: its setup, as
            ``RunResult``'s.
    """

    run_id: str
    name: str
    experiment: str
    evaluations: int
    budget: int
    status: str
    method: str
    fingers: int | None
    seed: int
    taskset: str
    protocol: str
    best_by: str
    variant: str = ""
    world: str = LEGACY_WORLD


def _left_out(run_id: str, name: str, experiment: str, evaluations: int, status: str,
              tags: dict[str, str]) -> LeftOut:
    """A left-out run from its tags (a record's or an MLflow run's)."""
    return LeftOut(run_id, name, experiment, evaluations, int(tags["budget"]), status,
                   tags["method"], None if tags["fingers"] == "free" else int(tags["fingers"]),
                   int(tags["seed"]), tags["taskset"], tags["protocol"],
                   tags.get("best_by", PAPER_SELECTION), world=tags.get("world", LEGACY_WORLD))


@dataclass(frozen=True)
class Collection:
    """Runs gathered for a report.

    Attributes:
        results: the usable (finished, tested) runs.
        left_out: the runs left out, sorted by experiment and name.
        uri: the tracking URI they came from (the records' folder for records).
        records: whether they came from run records rather than an MLflow store.
    """

    results: tuple[RunResult, ...]
    left_out: tuple[LeftOut, ...]
    uri: str
    records: bool = False


def _sorted(left_out: Iterable[LeftOut]) -> tuple[LeftOut, ...]:
    return tuple(sorted(left_out, key=lambda r: (r.experiment, r.name, r.run_id)))


def _gather(client: MlflowClient, runs: Iterable[MlflowRun], uri: str) -> Collection:
    results, left_out = [], []
    experiments: dict[str, str] = {}
    for run in runs:
        if run.data.tags.get(ROLE_TAG) != "optimization":
            continue  # a report run, or a run made by something else
        result = _result(client, run)
        if result is not None:
            results.append(result)
            continue
        info = run.info
        if info.experiment_id not in experiments:
            experiments[info.experiment_id] = client.get_experiment(info.experiment_id).name
        steps = {m.step for m in client.get_metric_history(info.run_id, "train/cost")}
        left_out.append(_left_out(info.run_id, info.run_name, experiments[info.experiment_id],
                                  len(steps), info.status, run.data.tags))
    return Collection(tuple(results), _sorted(left_out), uri)


def from_experiments(names: Sequence[str], uri: str, filter_string: str = "") -> Collection:
    """The runs of MLflow experiments (by name), optionally narrowed by an MLflow filter.

    Raises:
        LookupError: an experiment does not exist.
    """
    client = MlflowClient(tracking_uri=uri)
    ids = []
    for name in names:
        experiment = client.get_experiment_by_name(name)
        if experiment is None:
            raise LookupError(f"no MLflow experiment {name!r} in {uri}")
        ids.append(experiment.experiment_id)
    runs, token = [], None
    while True:
        try:
            page = client.search_runs(ids, filter_string, max_results=1000, page_token=token)
        except MlflowException as err:
            reason = str(err.message).splitlines()[0]
            raise LookupError(f"--filter {filter_string!r} is not an MLflow filter ({reason}); "
                              "e.g. \"tags.taskset = 'quick' and tags.budget = '24'\"") from err
        runs += list(page)
        token = page.token
        if not token:
            break
    return _gather(client, runs, uri)


def from_sweep(folder: Path) -> Collection:
    """The runs of a sweep folder (``multirun/<date>/<time>``): each job's ``run.json``.

    Raises:
        LookupError: no job of the folder recorded a run, or they used several stores.
    """
    records = []
    for path in sorted(folder.rglob("run.json")):
        try:
            record = json.loads(path.read_text())
            records.append({k: str(record[k]) for k in ("run_id", "tracking_uri")})
        except (OSError, ValueError, KeyError, TypeError) as err:
            raise LookupError(f"{path} is not a complete run file ({type(err).__name__}: "
                              f"{err}); delete it or rerun its job") from err
    records = list({r["run_id"]: r for r in records}.values())
    uris = {r["tracking_uri"] for r in records}
    if not records:
        raise LookupError(f"no run.json under {folder}: not a sweep folder of python -m codesign")
    if len(uris) > 1:
        raise LookupError(f"the jobs under {folder} used several tracking stores: {sorted(uris)}")
    uri = uris.pop()
    client = MlflowClient(tracking_uri=uri)
    try:
        runs = [client.get_run(r["run_id"]) for r in records]
    except MlflowException as err:
        raise LookupError(f"a run of {folder} is not in {uri} ({err.message})") from err
    return _gather(client, runs, uri)


def _from_record(record: RunRecord, variant: str) -> RunResult | None:
    """The result of a record, None when it is unfinished or tested nothing."""
    meta, final = record.meta, record.meta.get("final")
    if meta["status"] != "FINISHED" or not final:
        return None
    tags = meta["tags"]
    curve = np.full(int(tags["budget"]), np.nan)
    done = np.maximum.accumulate([r.success["overall"] for r in record.records])
    curve[:min(done.size, curve.size)] = done[:curve.size]
    return RunResult(
        run_id=record.id, experiment_id=meta["experiment"], method=tags["method"],
        fingers=None if tags["fingers"] == "free" else int(tags["fingers"]), seed=int(tags["seed"]),
        taskset=tags["taskset"], protocol=tags["protocol"], budget=int(tags["budget"]),
        test={k: final["test_success"].get(k, np.nan) for k in SUCCESS_KEYS},
        cost=final["cost"], curve=curve, world=tags.get("world", LEGACY_WORLD),
        by_class=dict(final["test_by_class"]),
        score=final["score"], train_success=final["train_success"], theta=tuple(final["theta"]),
        config=meta["params"], best_by=tags.get("best_by", PAPER_SELECTION),
        seconds=np.array([np.nan if r.seconds is None else r.seconds for r in record.records]),
        cpu_seconds=np.array([np.nan if r.total_cpu_seconds is None else r.total_cpu_seconds
                              for r in record.records]),
        retested=retests(record), variant=variant)


def _options(config: dict, prefix: str = "") -> dict[str, Any]:
    """A method configuration's values by dotted key, ``options.`` dropped."""
    flat = {}
    for key, value in config.items():
        name = f"{prefix}{key}" if prefix or key != "options" else ""
        if isinstance(value, dict):
            flat |= _options(value, f"{name}." if name else "")
        else:
            flat[name] = value
    return flat


def _changes(first: dict, other: dict) -> str:
    """What ``other`` sets differently from ``first`` (method configurations):
    ``surrogate=raw, candidates=2048`` (at most 3 keys named)."""
    a, b = _options(first), _options(other)
    keys = sorted(k for k in a.keys() | b.keys() if a.get(k, KeyError) != b.get(k, KeyError))
    named = [f"{k}={json.dumps(b[k]) if k in b else 'unset'}".replace('"', "") for k in keys[:3]]
    return ", ".join(named) + (f" and {len(keys) - 3} more" if len(keys) > 3 else "")


VARIANT_TAGS = ("method", "taskset", "protocol", "budget", "best_by")  # a variant's scope


def method_variants(metas: Sequence[dict[str, Any]]) -> dict[str, str]:
    """Record id -> its variant (``RunResult.variant``): within a method label and setup
    (``VARIANT_TAGS``; the options that follow from the budget differ between budgets),
    the configurations (options added later read at their old behaviour, ``LATER_KEYS``)
    in the order their first record was created; the first is ""."""
    configs: dict[tuple[str, ...], dict[str, list[str]]] = {}
    for meta in sorted(metas, key=lambda m: (m["created"], m["id"])):
        method = without_later_keys({"method": meta["params"]["method"]})["method"]
        text = json.dumps(method, sort_keys=True)
        scope = tuple(str(meta["tags"].get(k, PAPER_SELECTION)) for k in VARIANT_TAGS)
        configs.setdefault(scope, {}).setdefault(text, []).append(meta["id"])
    variants = {}
    for (label, *_), by_config in configs.items():
        texts = list(by_config)
        for k, text in enumerate(texts):
            name = f"{label} with {_changes(json.loads(texts[0]), json.loads(text))}" if k else ""
            if name and name in variants.values():  # the same first 3 changes: name it whole
                name += f" ({hashlib.sha1(text.encode()).hexdigest()[:8]})"
            variants |= dict.fromkeys(by_config[text], name)
    return variants


def from_records(folders: Path | Sequence[Path]) -> Collection:
    """The runs kept as records under ``folders`` (``results/``, an experiment's folder or
    one record's; one folder or several).

    Raises:
        LookupError: no record there, or one that cannot be read.
    """
    folders = [folders] if isinstance(folders, Path) else list(folders)
    found = []
    for folder in folders:
        try:
            records = find(folder)
        except RecordError as err:
            raise LookupError(str(err)) from err
        if not records:
            raise LookupError(f"no run records under {folder}")
        found += records
    variants = method_variants([record.meta for record in found])
    results, left_out = [], []
    for record in found:
        result = _from_record(record, variants[record.id])
        if result is not None:
            results.append(result)
            continue
        meta = record.meta
        left_out.append(replace(_left_out(record.id, meta["name"], meta["experiment"],
                                          len(record.records), meta["status"], meta["tags"]),
                                variant=variants[record.id]))
    return Collection(tuple(results), _sorted(left_out),
                      ", ".join(repo_relative(f) for f in folders), records=True)


def repo_relative(folder: Path) -> str:
    """``folder`` relative to the project root when it lies inside it (a report made
    on any checkout reads the same), else as given."""
    try:
        return str(Path(folder).resolve().relative_to(project_root()))
    except ValueError:
        return str(folder)


THETA_ARTIFACT = "best/theta.json"


def best_theta(result: RunResult, uri: str) -> np.ndarray:
    """The best design of ``result``, shape (185,): inline, or its run's ``best/theta.json``
    in the store at ``uri``.

    Raises:
        LookupError: the run has no such artifact.
    """
    if result.theta is not None:
        return np.array(result.theta)
    with tempfile.TemporaryDirectory(prefix="codesign-theta-") as tmp:
        try:
            path = MlflowClient(tracking_uri=uri).download_artifacts(result.run_id,
                                                                     THETA_ARTIFACT, tmp)
            return np.array(json.loads(Path(path).read_text())["theta"], dtype=float)
        except (MlflowException, OSError, ValueError, KeyError) as err:
            raise LookupError(f"run {result.run_id} has no readable {THETA_ARTIFACT} "
                              f"({type(err).__name__})") from err
