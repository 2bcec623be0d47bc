"""The installable package: its wheel carries every module and ``conf/``, and the console
script ``codesign``, installed into a fresh virtual environment outside the checkout, runs a
smoke run from a project folder and writes everything there.

The new environment gets the wheel alone (``--no-deps``); its dependencies are this
environment's, named by a ``.pth`` file (a folder named there is put on ``sys.path``, but
its own ``.pth`` files, such as an editable install's, are not read), so the checkout
cannot be imported there."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import venv
import zipfile
from pathlib import Path

import pytest
from omegaconf import OmegaConf

REPO = Path(__file__).resolve().parents[1]
HANG_S = 900  # a guard against a hung command, never a verdict on speed
pytestmark = pytest.mark.xdist_group("wheel")  # one build of the wheel under pytest -n
# The smallest run: two uniform designs on the smoke set, cheap trials, in one process.
SMOKE_RUN = ("method=uniform", "fingers=3", "budget=2", "taskset=smoke", "protocol=rapid",
             "+protocol.overrides.solver_iterations=50", "executor=serial")


def _run(command: list[str], cwd: Path, env: dict[str, str] | None = None) -> str:
    done = subprocess.run(command, cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=HANG_S)
    assert done.returncode == 0, f"{command} failed:\n{done.stdout}\n{done.stderr}"
    return done.stdout


@pytest.fixture(scope="module")
def wheel(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The wheel, built from a copy of the project's files (nothing is written here)."""
    source = tmp_path_factory.mktemp("source")
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(REPO / name, source / name)
    ignore = shutil.ignore_patterns("__pycache__", "*.egg-info")
    for name in ("src", "conf"):
        shutil.copytree(REPO / name, source / name, ignore=ignore)
    out = tmp_path_factory.mktemp("dist")
    _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation",
          "--no-index", "--disable-pip-version-check", "-q", "-w", str(out), str(source)],
         cwd=out)
    (built,) = out.glob("codesign-*.whl")
    return built


@pytest.fixture(scope="module")
def installed(wheel: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A fresh virtual environment holding the wheel, with this one's packages beside it
    (named after the install, so that pip never sees this environment's codesign)."""
    env = tmp_path_factory.mktemp("venv")
    venv.EnvBuilder(with_pip=False, symlinks=True).create(env)
    _run([sys.executable, "-m", "pip", "--python", str(env / "bin" / "python"), "install",
          "--no-deps", "--no-index", "--disable-pip-version-check", "-q", str(wheel)], cwd=env)
    site = Path(sysconfig.get_path("purelib", vars={"base": str(env), "platbase": str(env)}))
    ours = dict.fromkeys(p for p in sys.path if Path(p).name == "site-packages")
    (site / "dev-packages.pth").write_text("".join(f"{path}\n" for path in ours))
    return env


def _clean_env() -> dict[str, str]:
    """This process's environment less what points at the checkout or its records."""
    return {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "CODESIGN_RESULTS")}


def test_the_wheel_holds_every_module_and_config(wheel: Path) -> None:
    names = set(zipfile.ZipFile(wheel).namelist())
    modules = {str(p.relative_to(REPO / "src")) for p in (REPO / "src").rglob("*.py")}
    configs = {f"codesign/conf/{p.relative_to(REPO / 'conf')}"
               for p in (REPO / "conf").rglob("*.yaml")}
    assert "codesign/conf/config.yaml" in configs and "codesign/conf/method/labo.yaml" in configs
    assert modules <= names, f"modules left out: {sorted(modules - names)}"
    assert configs <= names, f"configs left out: {sorted(configs - names)}"
    entry_points = next(n for n in names if n.endswith(".dist-info/entry_points.txt"))
    assert "codesign = codesign.run.main:cli" in zipfile.ZipFile(wheel).read(entry_points).decode()


@pytest.mark.slow
def test_the_installed_console_script_runs_in_the_working_directory(
        installed: Path, tmp_path: Path) -> None:
    project = tmp_path / "project"
    project.mkdir()
    env = _clean_env()
    where = _run([str(installed / "bin" / "python"), "-c",
                  "import codesign, codesign.app.config as c; "
                  "print(codesign.__file__); print(c.CONF_DIR); print(c.CHECKOUT)"],
                 cwd=project, env=env).split()
    package = Path(where[0]).parent
    assert package.is_relative_to(installed), f"codesign imported from {package}"
    assert where[1:] == [str(package / "conf"), "None"]
    refused = subprocess.run([str(installed / "bin" / "python"), "-m", "codesign", "fingers=7"],
                             cwd=project, env=env, capture_output=True, text=True, timeout=HANG_S)
    assert refused.returncode == 2 and refused.stderr.startswith("codesign: error: fingers: 7")

    out = _run([str(installed / "bin" / "codesign"), *SMOKE_RUN], cwd=project, env=env)
    assert "python -m codesign.tracking ui, then http" in out  # no Makefile to point at
    assert (project / "mlflow.db").is_file() and (project / "mlruns").is_dir()
    (record,) = (project / "results" / "codesign").glob("*/record.json")
    meta = json.loads(record.read_text())
    assert meta["status"] == "FINISHED" and meta["tags"]["git_commit"] == "unknown"
    (hydra,) = (project / "outputs").glob("*/*/.hydra/hydra.yaml")
    sources = OmegaConf.load(hydra).hydra.runtime.config_sources
    (main,) = [s for s in sources if s["provider"] == "main"]
    assert main["path"] == str(package / "conf")
    exported = _run([str(installed / "bin" / "python"), "-m", "codesign.design", meta["id"],
                     "-o", "hand.urdf"], cwd=project, env=env)
    assert (project / "hand.urdf").is_file(), exported  # the run id found in ./results
