"""CONTRIBUTING.md's examples, run as written: each section in its own copy of ``src/`` and
``conf/`` (a checkout of its own: its MLflow store and records stay in it), blocks headed
``file=PATH`` written there, the other blocks run in order."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
GUIDE = REPO / "CONTRIBUTING.md"
BLOCK = re.compile(r"^```(\w+)([^\n]*)\n(.*?)^```$", re.S | re.M)


def sections() -> dict[str, list[tuple[str, str, str]]]:
    """Heading -> its code blocks as (language, info after it, text)."""
    found = {}
    for part in GUIDE.read_text().split("\n## ")[1:]:
        heading, body = part.split("\n", 1)
        found[heading] = [(m.group(1), m.group(2).strip(), m.group(3))
                          for m in BLOCK.finditer(body)]
    return found


def checkout(root: Path) -> Path:
    """A copy of the package and its config: the app finds ``conf/`` beside ``src/``."""
    ignore = shutil.ignore_patterns("__pycache__", "*.egg-info")
    shutil.copytree(REPO / "src", root / "src", ignore=ignore)
    shutil.copytree(REPO / "conf", root / "conf")
    return root


def run_section(blocks: list[tuple[str, str, str]], root: Path) -> str:
    """Write the files and run the rest in ``root``; their output."""
    env = {**os.environ, "PYTHONPATH": str(root / "src"), "CODESIGN_RESULTS": str(root / "results"),
           "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}"}
    output = []
    for number, (language, info, text) in enumerate(blocks):
        if info.startswith("file="):
            path = root / info.removeprefix("file=")
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(text)
            continue
        if language == "python":
            script = root / f"block_{number}.py"
            script.write_text(text)
            command = [sys.executable, str(script)]
        else:
            assert language == "bash", f"a {language} block that is not a file"
            command = ["bash", "-euo", "pipefail", "-c", text]
        done = subprocess.run(command, cwd=root, env=env, capture_output=True, text=True)
        assert done.returncode == 0, f"block {number} failed:\n{done.stdout}\n{done.stderr}"
        output.append(done.stdout + done.stderr)
    return "\n".join(output)


def records(root: Path) -> list[dict]:
    return [json.loads(p.read_text()) for p in sorted((root / "results").rglob("record.json"))]


def test_the_guide_has_its_three_examples() -> None:
    assert list(sections()) == ["An optimizer: one module and one YAML", "A grasp task",
                                "A task set from a mesh folder"]
    files = [info for blocks in sections().values() for _, info, _ in blocks if info]
    assert files == ["file=src/codesign/optim/random_walk.py", "file=conf/method/random_walk.yaml"]


@pytest.mark.slow
def test_a_new_optimizer_runs_from_its_module_and_yaml(tmp_path: Path) -> None:
    root = checkout(tmp_path)
    run_section(sections()["An optimizer: one module and one YAML"], root)
    (record,) = records(root)
    assert record["status"] == "FINISHED" and record["tags"]["optimizer"] == "random_walk"
    assert record["params"]["method"]["options"] == {"step": 0.2}
    assert record["evaluations"] == 4
    wrong = subprocess.run([sys.executable, "-m", "codesign", "method=random_walk",
                            "method.options.step=fast"], cwd=root, capture_output=True,
                           text=True, env={**os.environ, "PYTHONPATH": str(root / "src")})
    assert wrong.returncode == 2 and "method.options.step" in wrong.stderr


@pytest.mark.slow
def test_a_grasp_task_variant_judges_the_tasks_it_is_put_on(tmp_path: Path) -> None:
    printed = run_section(sections()["A grasp task"], checkout(tmp_path))
    assert printed.startswith("pinch/")


@pytest.mark.slow
def test_a_mesh_folder_is_a_task_set_a_run_uses(tmp_path: Path) -> None:
    root = checkout(tmp_path)
    printed = run_section(sections()["A task set from a mesh folder"], root)
    assert "lateral/tile" in printed and "lateral/brick" not in printed
    (record,) = records(root)
    assert record["status"] == "FINISHED"
    assert record["tags"]["taskset"] == "folder"
    assert record["params"]["taskset"]["path"] == str(root / "my_objects")
