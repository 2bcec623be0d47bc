"""A design source gives the hand its run evaluated: every committed run record, exported
through ``python -m codesign.design``, and the design files and bare lists around them."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from codesign.design import DIM, decode, reference_theta
from codesign.design.__main__ import main
from codesign.design.source import (
    LAYOUT_VERSION,
    SourceError,
    design_fields,
    read_source,
)

REPO = Path(__file__).resolve().parents[2]
ALL_RECORDS = sorted(p.parent for p in (REPO / "results").glob("*/*/record.json"))


def _has_design(folder: Path) -> bool:
    """Whether a record holds a design: a final one, or a best one so far (a run stopped
    before its first batch holds none)."""
    meta = json.loads((folder / "record.json").read_text())
    return bool(meta.get("final") or meta.get("best"))


RECORDS = [folder for folder in ALL_RECORDS if _has_design(folder)]


def _urdf_hand(path: Path) -> dict[str, object]:
    """Fingers, segments per finger, segment lengths (m) and movable joints of a URDF file."""
    root = ET.parse(path).getroot()
    tips = [link.get("name") for link in root.iter("link") if link.get("name").endswith("_tip")]
    lengths = []
    for i in range(1, len(tips) + 1):
        segments = [link for link in root.iter("link")
                    if link.get("name").startswith(f"finger{i}_seg")]
        lengths.append(tuple(float(s.find("visual/geometry/cylinder").get("length"))
                             for s in segments))
    joints = [j.get("name") for j in root.iter("joint") if j.get("type") == "revolute"]
    return {"fingers": len(tips), "segments": [len(f) for f in lengths], "lengths": lengths,
            "joints": joints}


def test_the_committed_records_are_many_and_some_fix_fingers_theta_disagrees_with() -> None:
    metas = [json.loads((folder / "record.json").read_text()) for folder in RECORDS]
    assert len(RECORDS) >= 100
    disagree = [m for m in metas if m.get("final") and m["params"]["fingers"] is not None
                and decode(np.array(m["final"]["theta"])).n_fingers != m["final"]["fingers"]]
    assert len(disagree) >= 20, "the records this guards against are there"


@pytest.mark.parametrize("folder", RECORDS, ids=[f"{p.parent.name}/{p.name[:8]}" for p in RECORDS])
def test_a_record_exports_the_hand_its_run_evaluated(folder: Path, tmp_path: Path,
                                                     capsys: pytest.CaptureFixture) -> None:
    meta = json.loads((folder / "record.json").read_text())
    final, fixed = meta.get("final"), meta["params"]["fingers"]
    chosen = final or meta["best"]
    evaluated = decode(np.array(chosen["theta"]), fingers=fixed)
    out = tmp_path / "hand.urdf"
    assert main([str(folder), "-o", str(out)]) == 0, capsys.readouterr().err
    hand = _urdf_hand(out)
    if final:
        assert (hand["fingers"], hand["segments"]) == (final["fingers"], final["segments"])
    if fixed is not None:
        assert hand["fingers"] == fixed
    assert hand["segments"] == list(evaluated.segments)
    for got, want in zip(hand["lengths"], evaluated.segment_lengths, strict=True):
        assert got == pytest.approx(want, rel=1e-8)
    assert hand["joints"] == [f"finger{i + 1}_joint{k}" for i, n in enumerate(evaluated.segments)
                              for k in range(1, n + 1)]
    by_id = tmp_path / "by_id.urdf"
    assert main([folder.name, "--results", str(folder.parents[1]), "-o", str(by_id)]) == 0
    assert main([str(folder / "record.json"), "-o", str(tmp_path / "json.urdf")]) == 0
    design_file = tmp_path / "theta.json"  # what the run writes as best/theta.json
    design_file.write_text(json.dumps({**design_fields(np.array(chosen["theta"]), fixed),
                                       "theta": chosen["theta"]}))
    assert main([str(design_file), "-o", str(tmp_path / "file.urdf")]) == 0
    for other in ("by_id.urdf", "json.urdf", "file.urdf"):
        assert (tmp_path / other).read_text() == out.read_text(), other


def _fixed_record() -> tuple[Path, dict]:
    """A record of a fixed-finger run whose theta alone decodes to another finger count."""
    for folder in RECORDS:
        meta = json.loads((folder / "record.json").read_text())
        final = meta.get("final")
        if final and decode(np.array(final["theta"])).n_fingers != final["fingers"]:
            return folder, meta
    raise AssertionError("no such record")


def test_a_bare_list_says_no_finger_count_and_is_refused_in_one_line(
        tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    _, meta = _fixed_record()
    bare = tmp_path / "bare.json"
    bare.write_text(json.dumps(meta["final"]["theta"]))
    assert main([str(bare), "-o", str(tmp_path / "hand.urdf")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--fingers" in err[0] and str(bare) in err[0]
    assert not (tmp_path / "hand.urdf").exists()
    fingers = meta["final"]["fingers"]
    assert read_source(str(bare), fingers).design.n_fingers == fingers
    assert read_source(str(bare), "free").design == decode(np.array(meta["final"]["theta"]))
    wrapped = tmp_path / "wrapped.json"  # an object with theta alone says no more
    wrapped.write_text(json.dumps({"theta": meta["final"]["theta"], "score": 1.0}))
    with pytest.raises(SourceError, match="--fingers"):
        read_source(str(wrapped))


def test_a_source_that_says_its_hand_refuses_another_finger_count(tmp_path: Path) -> None:
    folder, meta = _fixed_record()
    own = decode(np.array(meta["final"]["theta"])).n_fingers
    with pytest.raises(SourceError, match=f"its hand has {meta['final']['fingers']} fingers"):
        read_source(str(folder), own)
    with pytest.raises(SourceError, match="would make another hand"):
        read_source(str(folder), "free")
    assert read_source(str(folder), meta["final"]["fingers"]).fixed_fingers == \
        meta["params"]["fingers"]


@pytest.mark.parametrize(("change", "said"), [
    ({"layout_version": LAYOUT_VERSION + 1},
     f"written for design layout version {LAYOUT_VERSION + 1}; this code reads version "
     f"{LAYOUT_VERSION}"),
    ({"segments": [6, 6, 6]}, "says segments [6, 6, 6] but its theta decodes to"),
    ({"fingers": 7}, "fingers is 7; give an integer in 2..6"),
    ({"theta": [0.5] * (DIM - 1)}, f"theta has {DIM - 1} values"),
])
def test_a_design_file_of_another_layout_is_refused(tmp_path: Path, change: dict,
                                                    said: str) -> None:
    theta = reference_theta()
    path = tmp_path / "theta.json"
    path.write_text(json.dumps({**design_fields(theta, None), "theta": list(theta), **change}))
    with pytest.raises(SourceError, match="^" + str(path).replace(".", r"\.")) as err:
        read_source(str(path))
    assert said in str(err.value) and "\n" not in str(err.value)


def test_a_record_of_another_layout_is_refused(tmp_path: Path) -> None:
    folder, meta = _fixed_record()
    meta["final"]["segments"] = [s + 1 if s < 6 else 2 for s in meta["final"]["segments"]]
    (tmp_path / "record.json").write_text(json.dumps(meta))
    with pytest.raises(SourceError, match="it was written for another design layout"):
        read_source(str(tmp_path))


def test_run_ids_and_folders_that_name_nothing(tmp_path: Path) -> None:
    with pytest.raises(SourceError, match="no run record with that id under"):
        read_source("0123456789abcdef", results_dir=tmp_path)
    with pytest.raises(SourceError, match="a folder without record.json"):
        read_source(str(tmp_path))
    with pytest.raises(SourceError, match="cannot read it"):
        read_source(str(tmp_path / "missing.json"))
    meta = {"format": "codesign-record/1", "status": "RUNNING", "params": {"fingers": None}}
    (tmp_path / "record.json").write_text(json.dumps(meta))
    with pytest.raises(SourceError, match="no best design yet"):
        read_source(str(tmp_path))


def test_a_design_file_carries_the_evaluated_hand() -> None:
    _, meta = _fixed_record()
    theta, fixed = np.array(meta["final"]["theta"]), meta["params"]["fingers"]
    fields = design_fields(theta, fixed)
    assert fields == {"fingers": meta["final"]["fingers"], "segments": meta["final"]["segments"],
                      "fixed_fingers": fixed, "layout_version": LAYOUT_VERSION}
