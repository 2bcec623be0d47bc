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
    assert main(["--theta", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"codesign.design: error: {path}: ")
    assert said in err[0]


def test_a_theta_file_and_an_unwritable_output(tmp_path: Path,
                                               capsys: pytest.CaptureFixture) -> None:
    path = tmp_path / "theta.json"
    path.write_text(json.dumps({"theta": GOOD, "score": 1.0}))
    out = tmp_path / "hand.urdf"
    assert main(["--theta", str(path), "-o", str(out)]) == 0
    assert "<robot" in out.read_text()
    capsys.readouterr()
    assert main(["--theta", str(path), "-o", str(tmp_path / "no" / "hand.urdf")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cannot write it" in err[0]
    assert main(["--theta", str(tmp_path / "missing.json")]) == 2
    assert "cannot read it" in capsys.readouterr().err
