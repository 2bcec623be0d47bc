"""``python -m codesign.report`` on real runs: an MLflow experiment and a sweep folder."""

from __future__ import annotations

from pathlib import Path

import pytest

from codesign.report.cli import NOTES_MARKER
from codesign.report.cli import main as report

from .conftest import Store


@pytest.mark.slow
def test_report_of_an_experiment(store: Store, sweep: Path, tmp_path: Path,
                                 capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "results.md"
    assert report(["paper", "--tracking-uri", store.uri, "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "Table 1" in printed and "Table 2" in printed
    assert "protocol fast; budget 4 evaluations; seeds 0, 1; task set smoke; 5 runs" in printed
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
def test_report_keeps_the_notes_below_the_marker(store: Store, sweep: Path, tmp_path: Path) -> None:
    out = tmp_path / "results.md"
    notes = f"{NOTES_MARKER}\n\n## What the numbers say\n\nUniform wins here.\n"
    out.write_text("# stale tables\n\n" + notes)
    assert report(["paper", "--tracking-uri", store.uri, "--out", str(out), "--no-mlflow"]) == 0
    text = out.read_text()
    assert "stale tables" not in text and "| Uniform | ours |" in text
    assert text.endswith("\n" + notes) and text.count(NOTES_MARKER) == 1


@pytest.mark.slow
def test_report_of_a_sweep_folder(sweep: Path, capsys: pytest.CaptureFixture) -> None:
    assert report([str(sweep), "--no-mlflow"]) == 0
    printed = capsys.readouterr().out
    assert "Table 1" in printed and "Table 2" not in printed and "4 runs" in printed
    assert (sweep / "report" / "results.md").exists()


def test_report_of_nothing_fails_clearly(store: Store, capsys: pytest.CaptureFixture) -> None:
    assert report(["no-such-experiment", "--tracking-uri", store.uri]) == 1
    assert "no MLflow experiment 'no-such-experiment'" in capsys.readouterr().err
