"""Smoke test of benchmarks/throughput.py: its cheapest section, written as its page."""

from __future__ import annotations

from pathlib import Path

from benchmarks import throughput


def test_the_overhead_section_is_measured_and_written(tmp_path: Path) -> None:
    out = tmp_path / "throughput.md"
    throughput.main(["--designs", "1", "--only", "overhead", "--out", str(out)])
    text = out.read_text()
    assert text.startswith("# Evaluator throughput\n\nMeasured by `python benchmarks/"
                           "throughput.py --designs 1 --only overhead`.")
    rows = [line.split(" | ") for line in text.splitlines() if line.startswith("| ")][2:]
    assert [row[0].strip("| ").split("/")[0] for row in rows] == ["power", "pinch", "lateral",
                                                                  "all"]
    for row in rows:
        bare, evaluator = float(row[1]), float(row[2])
        assert bare > 0 and evaluator > 0  # seconds of real trials, whatever the machine
        assert row[3].strip(" |").endswith("%")
