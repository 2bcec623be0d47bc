"""``python -m codesign.design``: a design from a theta file, and one line for a bad one."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from codesign.design import DIM
from codesign.design.__main__ import main

GOOD = [0.5] * DIM


@pytest.mark.parametrize(("content", "said"), [
    (json.dumps({"theta": {"a": 1}}), "theta is a JSON object"),
    (json.dumps([{"a": 1}] * DIM), "theta[0] is {\"a\": 1}, not a number"),
    (json.dumps(GOOD[:-1] + [None]), f"theta[{DIM - 1}] is null, not a number"),
    (json.dumps(GOOD[:-1] + [True]), f"theta[{DIM - 1}] is true, not a number"),
    (json.dumps([0.5, 0.5]), "theta has 2 values"),
    (json.dumps("abc"), "theta is a JSON string"),
    (json.dumps({"x": GOOD}), "the JSON object has no 'theta' key"),
    ("[" * 100_000 + "]" * 100_000, "not JSON (maximum recursion depth"),
    ("[0.5, ", "not JSON (Expecting value"),
    (json.dumps(GOOD[:-1] + [2.0]), "theta must lie in [0, 1]"),
    ("[" + ",".join(["NaN"] * DIM) + "]", "theta has NaN"),
])
def test_a_bad_theta_file_gives_one_line(tmp_path: Path, capsys: pytest.CaptureFixture,
                                         content: str, said: str) -> None:
    path = tmp_path / "theta.json"
    path.write_text(content)
    assert main([str(path), "--fingers", "free"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"codesign.design: error: {path}: ")
    assert said in err[0]


def test_a_theta_file_and_an_unwritable_output(tmp_path: Path,
                                               capsys: pytest.CaptureFixture) -> None:
    path = tmp_path / "theta.json"
    path.write_text(json.dumps({"theta": GOOD, "score": 1.0}))
    out = tmp_path / "hand.urdf"
    assert main(["--theta", str(path), "--fingers", "free", "-o", str(out)]) == 0
    assert "<robot" in out.read_text()
    capsys.readouterr()
    assert main([str(path), "--fingers", "free", "-o", str(tmp_path / "no" / "hand.urdf")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cannot write it" in err[0]
    assert main([str(tmp_path / "missing.json")]) == 2
    assert "cannot read it" in capsys.readouterr().err


@pytest.mark.parametrize(("args", "said"), [
    (["--fingers", "7"], "--fingers must be free or an integer in 2..6, got '7'"),
    (["--format", "mjcf"], "--format and --scale need -o PATH"),
    (["-o", "hand.dae"], "cannot tell the format from the suffix; add --format"),
    (["-o", "hand.urdf", "--scale", "2"], "--scale applies to the mesh formats"),
    (["-o", "hand.stl", "--scale", "-1"], "scale must be a positive number, got -1"),
])
def test_bad_arguments_give_one_line_and_write_nothing(
        tmp_path: Path, capsys: pytest.CaptureFixture, monkeypatch: pytest.MonkeyPatch,
        args: list[str], said: str) -> None:
    monkeypatch.chdir(tmp_path)
    assert main(["--seed", "1", *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and said in err[0], err
    assert list(tmp_path.iterdir()) == []
