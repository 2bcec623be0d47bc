"""The fidelity benchmark (benchmarks/fidelity.py) on a tiny sample: real trials under
``paper`` (two perturbation seeds) and ``rapid``, its report, and its paper-run cache."""

from __future__ import annotations

import json

from benchmarks import fidelity
from codesign.sim.protocol import PAPER

SAMPLE = ["--designs", "3", "--tasks-per-design", "1", "--workers", "1", "--seed", "0",
          "--protocol", "rapid"]


def test_report_compares_protocols_and_reuses_the_paper_runs(tmp_path, capsys) -> None:
    cache, out = tmp_path / "paper.json", tmp_path / "fidelity.md"
    fidelity.main([*SAMPLE, "--paper-cache", str(cache), "--out", str(out)])
    text = out.read_text()
    # 3 designs (reference, random, near-threshold) x 1 task, each run under paper 0 / 1, rapid 0
    assert "| all | 3 |" in text and "| reference | 1 |" in text
    assert "| random | 1 |" in text and "| near-threshold | 1 |" in text
    steps = text.split("Simulated steps per trial: ")[1]
    paper_steps = int(steps.split("paper ")[1].split(",")[0])
    rapid_steps = int(steps.split("rapid ")[1].split(" ")[0])
    assert paper_steps == PAPER.total_steps  # the paper protocol never ends a trial early
    assert 0 < rapid_steps < paper_steps  # rapid: twice the time step, and early stops
    assert "paper 1 (noise floor)" in text and "rapid 0" in text
    kept = json.loads(cache.read_text())
    assert kept["sample"] == {"designs": 3, "seed": 0, "tasks_per_design": 1}
    assert len(kept["paper0"]["success"]) == len(kept["paper1"]["success"]) == 3
    capsys.readouterr()

    # Again with the cache: the paper runs are read, not simulated (their wall times and
    # outcomes are the cached ones), and the report's paper columns do not change.
    kept["paper0"]["seconds"] = 12345.0
    cache.write_text(json.dumps(kept))
    fidelity.main([*SAMPLE, "--paper-cache", str(cache)])
    again = capsys.readouterr().out
    assert "paper 12345 s" in again
    assert _row(again, "all") == _row(text, "all")


def _row(report: str, name: str) -> str:
    """The line of a report's first table whose first cell is ``name``."""
    return next(line for line in report.splitlines() if line.startswith(f"| {name} |"))

