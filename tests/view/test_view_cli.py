"""``python -m codesign.view``: a page from a design source; bad input is one line on
stderr, exit status 2, and nothing written."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from codesign.design import DIM, decode, reference_theta
from codesign.design.source import design_fields
from codesign.view.__main__ import main


def _design_file(folder: Path, theta: np.ndarray, fingers: int | None) -> Path:
    path = folder / "theta.json"
    path.write_text(json.dumps({"theta": theta.tolist(), **design_fields(theta, fingers)}))
    return path


def _rejected_theta() -> np.ndarray:
    rng = np.random.default_rng(0)
    while decode(theta := rng.random(DIM)).rejection is None:
        pass
    return theta


def test_a_design_file_on_the_smoke_set(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    source = _design_file(tmp_path, reference_theta(), 3)
    out = tmp_path / "hand.html"
    assert main([str(source), "--taskset", "smoke", "--protocol", "rapid", "--out",
                 str(out)]) == 0
    printed = capsys.readouterr().out
    assert f"wrote {out}" in printed and "power" in printed and "lateral" in printed
    assert out.as_uri() in printed
    assert out.read_text().count('"grasp":') == 3


def test_hand_only_draws_a_rejected_design(tmp_path: Path) -> None:
    source = _design_file(tmp_path, _rejected_theta(), None)
    out = tmp_path / "hand.html"
    assert main([str(source), "--hand-only", "--out", str(out)]) == 0
    assert '"trials":[]' in out.read_text()


@pytest.mark.parametrize("args, says", [
    (["{missing}"], "cannot read it"),
    (["{design}", "--out", "{tmp}/hand.png"], "ending in .html"),
    (["{design}", "--out", "{tmp}/no/such/hand.html"], "no such folder"),
    (["{design}", "--taskset", "{tmp}/nowhere"], "no such task set or folder"),
    (["{rejected}"], "add --hand-only"),
])
def test_bad_input_is_one_line_and_writes_nothing(tmp_path: Path, capsys: pytest.CaptureFixture,
                                                   args: list[str], says: str) -> None:
    names = {"tmp": tmp_path, "missing": tmp_path / "missing.json",
             "design": _design_file(tmp_path, reference_theta(), 3)}
    (tmp_path / "r").mkdir()
    names["rejected"] = _design_file(tmp_path / "r", _rejected_theta(), None)
    before = sorted(tmp_path.rglob("*"))
    argv = [a.format(**names) for a in args]
    if "--out" not in argv:
        argv += ["--out", str(tmp_path / "hand.html")]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("codesign.view: error: ") and says in err
    assert err.count("\n") == 1
    assert sorted(tmp_path.rglob("*")) == before
