"""The calibration command on a tiny sample: its report, its checks, its input errors."""

from __future__ import annotations

import pytest

from codesign.sim.calibrate import main


def test_calibration_reports_per_type_checks(tmp_path) -> None:
    out = tmp_path / "calibration.md"
    code = main(["--taskset", "smoke", "--protocol", "fast", "--designs", "1", "--workers", "1",
                 "--types", "lateral", "--world", '{"object_friction": {"lateral": 0.3}}',
                 "--out", str(out), "--records", str(tmp_path / "records.csv")])
    text = out.read_text()
    assert "Training tasks: 1 (1 lateral); 2 trials" in text and "Partial" not in text
    assert "World: `{'lateral': {" in text and "'object_friction': 0.3" in text
    assert "| reference >= 0.5 | yes |" in text  # the reference holds the smoke plate
    assert "| random mean in [0.02, 0.15] |" in text and "| best random < reference |" in text
    assert "| lateral | " in text.split("How the random designs' trials ended")[1]
    rows = (tmp_path / "records.csv").read_text().splitlines()
    assert rows[0].startswith("design,hand_height") and len(rows) == 3  # reference + 1 design
    assert code == (0 if "All targets met: yes" in text else 1)


def test_a_resumed_calibration_simulates_only_what_its_records_lack(tmp_path, capsys) -> None:
    """Cut after the reference and one design (the first batch), resumed to two: the
    records and report equal one uninterrupted run's, and only the missing design ran."""
    common = ["--taskset", "smoke", "--protocol", "rapid", "--workers", "1", "--batch", "2",
              "--types", "lateral"]
    whole, cut = tmp_path / "whole.csv", tmp_path / "cut.csv"
    main([*common, "--designs", "2", "--records", str(whole), "--out", str(tmp_path / "w.md")])
    main([*common, "--designs", "1", "--records", str(cut)])
    capsys.readouterr()
    main([*common, "--designs", "2", "--records", str(cut), "--resume",
          "--out", str(tmp_path / "c.md")])
    assert "resuming: 2 designs read from" in capsys.readouterr().out
    assert cut.read_text() == whole.read_text()
    tables = [(tmp_path / f).read_text().split("World:")[1] for f in ("w.md", "c.md")]
    assert tables[0] == tables[1] and "random, mean of 2" in tables[0]
    with pytest.raises(SystemExit):  # other settings than the records were made with
        main([*common[:3], "fast", *common[4:], "--designs", "2", "--records", str(cut),
              "--resume"])
    assert "protocol differ" in capsys.readouterr().err


@pytest.mark.parametrize("world", ['{"solver_iterations": 5}', "not json", "[1]"])
def test_calibration_refuses_a_bad_world(world: str, capsys) -> None:
    with pytest.raises(SystemExit):
        main(["--taskset", "smoke", "--world", world])
    assert "--world" in capsys.readouterr().err


def test_world_overrides_per_grasp_type_or_for_all() -> None:
    """A dict sets the grasp types it names, a number every type; fields a grasp task
    lacks (``lift_height`` off pinch) are left out; the calibrated tasks stay as they are."""
    from codesign.sim import load_taskset
    from codesign.sim.tasksets import retune

    tasks = {t.grasp_type: t for t in load_taskset("smoke").train}
    world = {"object_mass": {"power": 2.0}, "object_friction": 0.5, "lift_height": 0.3}
    power, pinch = retune(tasks["power"], world), retune(tasks["pinch"], world)
    assert (power.grasp.object_mass, power.grasp.object_friction) == (2.0, 0.5)
    assert pinch.grasp.object_mass == tasks["pinch"].grasp.object_mass
    assert (pinch.grasp.object_friction, pinch.grasp.lift_height) == (0.5, 0.3)
    assert tasks["power"].grasp == load_taskset("smoke").train[0].grasp != power.grasp
    with pytest.raises(ValueError, match="power.object_mass must be > 0"):
        retune(tasks["power"], {"object_mass": 0.0})
