"""``python -m codesign.eval``: one design on a task set, per object, grasp type and
complexity class, with its GIFs and MLflow run; bad input is one line and writes nothing."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from mlflow.tracking import MlflowClient

from codesign.app.ledger import class_summary, success_summary
from codesign.design import decode, reference_theta
from codesign.design.source import LAYOUT_VERSION, design_fields
from codesign.eval import REPORT_FILE, SOURCE_TAG, main
from codesign.sim import evaluate, get_protocol, load_taskset

REPO = Path(__file__).resolve().parents[1]


def _fixed_record() -> tuple[Path, dict]:
    """A committed record of a fixed-finger run whose theta alone says another count."""
    for path in sorted((REPO / "results").glob("*/*/record.json")):
        meta = json.loads(path.read_text())
        final = meta.get("final")
        if final and decode(np.array(final["theta"])).n_fingers != final["fingers"]:
            return path.parent, meta
    raise AssertionError("no such record")


@pytest.mark.slow
def test_a_record_on_the_smoke_set(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    folder, meta = _fixed_record()
    out, uri = tmp_path / "out", f"sqlite:///{tmp_path / 'mlflow.db'}"
    assert main([str(folder), "--taskset", "smoke", "--protocol", "rapid", "--out", str(out),
                 "--gifs", "--mlflow", uri]) == 0
    printed = capsys.readouterr().out
    final = meta["final"]
    assert f"({final['fingers']} fingers, segments {'-'.join(map(str, final['segments']))}" \
        in printed
    result = json.loads((out / REPORT_FILE).read_text())
    assert result["world"] == "v2", "a record made before worlds had names is world v2's"
    tasks = load_taskset("smoke", world="v2").test
    assert result["seed"] == meta["params"]["seed"] != 0, "the run's own trial seed"
    [reference] = evaluate([np.array(final["theta"])], tasks, get_protocol("rapid"),
                           seed=result["seed"], fingers=meta["params"]["fingers"])
    assert [row["task"] for row in result["tasks"]] == [t.name for t in tasks]
    assert [row["success"] for row in result["tasks"]] == reference.successes.tolist()
    assert result["success"] == success_summary(reference.successes,
                                                [t.grasp_type for t in tasks])
    assert result["by_class"] == class_summary(reference.successes,
                                               [t.complexity for t in tasks])
    assert set(result["success"]) == {"power", "pinch", "lateral", "overall"}
    assert "by grasp type  power" in printed and "by complexity  low" in printed
    gifs = sorted(p.name for p in out.glob("grasp_*.gif"))
    assert gifs == ["grasp_lateral.gif", "grasp_pinch.gif", "grasp_power.gif"]
    client = MlflowClient(tracking_uri=uri)
    [run] = client.search_runs([client.get_experiment_by_name("eval").experiment_id])
    assert run.data.tags[SOURCE_TAG] == meta["id"] and run.data.tags["codesign.role"] == \
        "evaluation"
    assert run.data.metrics["eval/success_overall"] == result["success"]["overall"]
    assert {a.path for a in client.list_artifacts(run.info.run_id)} == {REPORT_FILE, *gifs}


@pytest.mark.parametrize(("source", "flags", "world"), [
    ("record", [], "v2"),  # the committed records name no world: v2's
    ("record", ["--world", "v3"], "v3"),
    ("design", [], "v3"),  # a design file alone: the default world
])
def test_the_world_is_the_records_unless_told(tmp_path: Path, source: str, flags: list[str],
                                               world: str) -> None:
    from codesign.eval import _parser, load_inputs
    from codesign.sim.grasps import WORLDS

    path = _fixed_record()[0] if source == "record" else _design_file(tmp_path / "d.json")
    args = _parser().parse_args([str(path), "--taskset", "smoke", *flags])
    _, tasks = load_inputs(args)
    assert args.world == world
    assert [t.grasp for t in tasks] == [WORLDS[world][t.grasp_type] for t in tasks]


def _design_file(path: Path, **change: object) -> Path:
    theta = reference_theta()
    path.write_text(json.dumps({**design_fields(theta, None), "theta": list(theta), **change}))
    return path


@pytest.mark.parametrize(("args", "said"), [
    (["{tmp}/no-such-record", "--taskset", "smoke"], "cannot read it"),
    (["{design}", "--taskset", "{tmp}/no-such-folder"], "no such task set or folder"),
    (["{other_layout}", "--taskset", "smoke"],
     f"layout version {LAYOUT_VERSION + 1}; this code reads version {LAYOUT_VERSION}"),
    (["{bare}", "--taskset", "smoke"], "add --fingers K"),
    (["{design}", "--taskset", "smoke", "--workers", "0"], "--workers must be at least 1"),
])
def test_bad_input_is_one_line_and_nothing_is_written(
        tmp_path: Path, capsys: pytest.CaptureFixture, args: list[str], said: str) -> None:
    bare = tmp_path / "bare.json"
    bare.write_text(json.dumps(list(reference_theta())))
    names = {"tmp": tmp_path, "design": _design_file(tmp_path / "design.json"),
             "other_layout": _design_file(tmp_path / "other.json",
                                          layout_version=LAYOUT_VERSION + 1),
             "bare": bare}
    before = sorted(tmp_path.rglob("*"))
    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    assert main([a.format(**names) for a in args]
                + ["--out", str(tmp_path / "out"), "--gifs", "--mlflow", uri]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("codesign.eval: error: ") and said in err[0], err
    assert sorted(tmp_path.rglob("*")) == before, "nothing written"
