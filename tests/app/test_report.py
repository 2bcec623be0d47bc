"""``python -m codesign.report`` on real runs: an MLflow experiment and a sweep folder."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from mlflow.tracking import MlflowClient

from codesign.app.tracking import ROLE_TAG, ensure_experiment
from codesign.design import GRASP_TYPES
from codesign.optim.configs import LABO_ADDED
from codesign.report.cli import main as report
from codesign.report.collect import RunResult, from_experiments, method_variants
from codesign.report.tables import split_setups, table1

from .conftest import Store


@pytest.mark.slow
def test_report_of_an_experiment(store: Store, sweep: Path, tmp_path: Path,
                                 capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "results.md"
    assert report(["paper", "--tracking-uri", store.uri, "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "Table 1" in printed and "Table 2" in printed
    assert ("protocol rapid(solver_iterations=50); budget 4 evaluations; seeds 0, 1; "
            "task set smoke; 5 runs") in printed
    text = out.read_text()
    for row in ("| Uniform | ours |", "| CMA-ES | ours |", "| 3 | ours |"):
        assert row in text
    assert "| | paper | 0.13 ± 0.08 | 0.03 ± 0.05 | 0.08 ± 0.05 | 0.07 ± 0.05 | 2.81 ± 1.12 |" \
        in text.replace("|  |", "| |")
    assert "| | paper | 0.37 ± 0.07 | 0.24 ± 0.02 | 0.97 ± 0.06 | 0.52 ± 0.04 | - |" \
        in text.replace("|  |", "| |")
    for png in ("results-table1.png", "results-table2.png"):
        assert (tmp_path / png).stat().st_size > 0 and f"]({png})" in text
    reports = store.client.search_runs(
        [store.client.get_experiment_by_name("paper").experiment_id],
        "tags.`codesign.role` = 'report'")
    assert len(reports) == 1
    logged = {f.path for f in store.client.list_artifacts(reports[0].info.run_id)}
    assert {"results.md", "results-table1.png", "table1.csv", "table2.csv"} <= logged


@pytest.mark.slow
def test_report_writes_the_whole_page_its_command_first(store: Store, sweep: Path,
                                                       tmp_path: Path) -> None:
    out = tmp_path / "results.md"
    out.write_text("# stale tables\n\n## What the numbers say\n\nUniform wins here.\n")
    args = ["paper", "--tracking-uri", store.uri, "--out", str(out), "--no-mlflow"]
    assert report(args) == 0
    text = out.read_text()
    assert "stale tables" not in text and "Uniform wins" not in text
    assert text.splitlines()[0].startswith(f"Made by `python -m codesign.report {args[0]} ")
    assert "| Uniform | ours |" in text and "\n## What the runs say\n" in text


@pytest.mark.slow
def test_report_of_a_sweep_folder(sweep: Path, capsys: pytest.CaptureFixture) -> None:
    assert report([str(sweep), "--no-mlflow"]) == 0
    printed = capsys.readouterr().out
    assert "Table 1" in printed and "Table 2" not in printed and "4 runs" in printed
    assert (sweep / "report" / "results.md").exists()


def test_report_of_nothing_fails_clearly(store: Store, capsys: pytest.CaptureFixture) -> None:
    assert report(["no-such-experiment", "--tracking-uri", store.uri]) == 1
    assert "no MLflow experiment 'no-such-experiment'" in capsys.readouterr().err


def _finished_run(client: MlflowClient, experiment_id: str, budget: int, seed: int,
                  success: float) -> None:
    """A finished uniform run as the app leaves it, made directly in the store."""
    tags = {ROLE_TAG: "optimization", "method": "uniform", "fingers": "free", "seed": str(seed),
            "taskset": "smoke", "protocol": "fast", "budget": str(budget)}
    run_id = client.create_run(experiment_id, tags=tags).info.run_id
    for key in ("test/success", *(f"test/success_{g}" for g in GRASP_TYPES)):
        client.log_metric(run_id, key, success)
    client.log_metric(run_id, "best/cost", 2.0)
    for step in range(1, budget + 1):
        client.log_metric(run_id, "train/best_success", success, step=step)
    client.set_terminated(run_id)


def test_runs_of_different_budgets_are_never_averaged(store: Store, tmp_path: Path,
                                                      capsys: pytest.CaptureFixture) -> None:
    client = store.client
    experiment_id = ensure_experiment(store.uri, "budgets")
    for seed, (budget, success) in enumerate([(2, 0.0), (2, 0.2), (3, 1.0)]):
        _finished_run(client, experiment_id, budget, seed, success)
    out = tmp_path / "results.md"
    assert report(["budgets", "--tracking-uri", store.uri, "--out", str(out),
                   "--no-mlflow"]) == 0
    text = out.read_text()
    assert "(task set smoke, protocol fast, budget 2)" in text
    assert "(task set smoke, protocol fast, budget 3)" in text
    assert "| Uniform | ours | 0.10 ± 0.14 |" in text and "| Uniform | ours | 1.00 |" in text
    assert "0.40" not in text, "no cell averages the two budgets"
    mixed = [r for r in from_experiments(["budgets"], store.uri).results]
    with pytest.raises(ValueError, match="would average runs of 2 setups"):
        table1(mixed)
    assert [label for label, _ in split_setups(mixed)] == [
        "task set smoke, protocol fast, budget 2", "task set smoke, protocol fast, budget 3"]


def test_a_report_written_again_removes_the_pictures_it_no_longer_draws(
        store: Store, tmp_path: Path) -> None:
    client = store.client
    experiment_id = ensure_experiment(store.uri, "renamed")
    _finished_run(client, experiment_id, budget=2, seed=0, success=0.5)
    out = tmp_path / "results.md"
    args = ["renamed", "--tracking-uri", store.uri, "--out", str(out), "--no-mlflow",
            "--no-gallery"]
    assert report(args) == 0
    single = tmp_path / "results-table1.png"
    assert single.is_file(), "one setup: the tables keep their plain names"
    other = tmp_path / "results-v0-table1.png"
    other.write_bytes(single.read_bytes())
    _finished_run(client, experiment_id, budget=3, seed=0, success=1.0)
    assert report(args) == 0
    text = out.read_text()
    assert not single.exists() and "(results-table1.png)" not in text
    assert (tmp_path / "results-table1-smoke-fast-b3.png").is_file()
    assert "(results-table1-smoke-fast-b3.png)" in text
    assert other.is_file(), "a picture the report did not link stays"


def test_a_bad_filter_gives_one_line(store: Store, capsys: pytest.CaptureFixture) -> None:
    ensure_experiment(store.uri, "budgets")
    assert report(["budgets", "--tracking-uri", store.uri, "--filter", "tags.x = = 'a'"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(
        "codesign.report: error: --filter \"tags.x = = 'a'\" is not an MLflow filter (")


def test_a_half_written_run_file_gives_one_line(tmp_path: Path,
                                                capsys: pytest.CaptureFixture) -> None:
    job = tmp_path / "sweep" / "0" / "runs" / "abc"
    job.mkdir(parents=True)
    (job / "run.json").write_text('{"run_id": "abc", "tracking_u')
    assert report([str(tmp_path / "sweep")]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(
        f"codesign.report: error: {job / 'run.json'} is not a complete run file (")


def _meta(run_id: str, created: str, budget: int, **options: object) -> dict:
    return {"id": run_id, "created": created,
            "tags": {"method": "labo", "taskset": "quick", "protocol": "fast",
                     "budget": str(budget)},
            "params": {"method": {"name": "labo", "label": "labo", "options": options}}}


def test_two_configurations_of_one_method_never_share_a_row() -> None:
    metas = [_meta("a", "1", 200, surrogate="latent", k=1), _meta("b", "3", 200,
             surrogate="latent", k=1), _meta("c", "2", 200, surrogate="raw", k=1, extra=2),
             _meta("d", "4", 100, surrogate="raw", k=1),
             _meta("e", "5", 200, k=1, **LABO_ADDED)]  # options added later, at old values
    variants = method_variants(metas)
    assert variants == {"a": "", "b": "", "c": "labo with extra=2, surrogate=raw", "d": "",
                        "e": ""}
    runs = [RunResult(m["id"], "0", "labo", None, seed, "quick", "fast", 200,
                      dict.fromkeys(("power", "pinch", "lateral", "overall"), 0.5), 1.0,
                      np.zeros(200), variant=variants[m["id"]])
            for seed, m in enumerate(metas[:3])]
    groups = split_setups(runs)
    assert [(label, [r.run_id for r in group]) for label, group in groups] == [
        ("task set quick, protocol fast, budget 200", ["a", "b"]),
        ("task set quick, protocol fast, budget 200, labo with extra=2, surrogate=raw", ["c"])]
    with pytest.raises(ValueError, match="would average runs of 2 setups"):
        table1(runs)
