"""Real runs of the app (smoke task set, fast protocol, serial) into a temporary MLflow store."""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass
from pathlib import Path
from unittest.mock import patch

import pytest
from mlflow.tracking import MlflowClient

from codesign.run.main import cli

# LABO with its schedules cut to the bone: the loop, not the optimizer, is under test.
TINY_LABO = ("method=labo", "method.options.n_init=2", "method.options.pretrain_samples=256",
             "method.options.pretrain_steps=50", "method.options.train_steps=20",
             "method.options.num_restarts=2", "method.options.raw_samples=64")
# Real PyBullet trials on the smoke set, on a cheap schedule (1/120 s steps, 50 solver
# iterations): the app's bookkeeping, not the grasp physics, is under test here.
CHEAP_TRIALS = ("protocol=rapid", "+protocol.overrides.solver_iterations=50")
SMOKE = ("taskset=smoke", *CHEAP_TRIALS, "executor=serial")


@dataclass(frozen=True)
class Store:
    """A temporary MLflow store, a place for job folders and a folder of run records."""

    root: Path

    @property
    def uri(self) -> str:
        return f"sqlite:///{self.root / 'mlflow.db'}"

    @property
    def results(self) -> Path:
        """Where the app's run records go."""
        return self.root / "results"

    @property
    def client(self) -> MlflowClient:
        return MlflowClient(tracking_uri=self.uri)

    def app(self, *overrides: str, out: str | None = None, sweep: bool = False) -> int:
        """Run ``python -m codesign`` in this process; ``out`` names the job (sweep) folder."""
        folder = self.root / (out or "out")
        where = f"hydra.sweep.dir={folder}" if sweep else f"hydra.run.dir={folder}"
        argv = ["codesign", *(["-m"] if sweep else []), *overrides, f"tracking.uri={self.uri}",
                f"results_dir={self.results}", where]
        with patch.object(sys, "argv", argv):
            return cli()

    def run_folder(self, out: str) -> Path:
        """The folder of the (one) run of job folder ``out``."""
        (path,) = (self.root / out).glob("runs/*/run.json")
        return path.parent

    def run_id(self, out: str) -> str:
        return json.loads((self.run_folder(out) / "run.json").read_text())["run_id"]


@pytest.fixture(scope="session")
def store(tmp_path_factory: pytest.TempPathFactory) -> Store:
    """The store (``tests/conftest.py`` already points ``CODESIGN_CACHE`` at a temp folder)."""
    return Store(tmp_path_factory.mktemp("store"))


@pytest.fixture(scope="session")
def labo_run(store: Store) -> str:
    """The end-to-end run: LABO, 3 fingers, 4 evaluations, in experiment ``paper``."""
    assert store.app(*SMOKE, *TINY_LABO, "fingers=3", "budget=4", "tracking.experiment=paper",
                     out="labo") == 0
    return store.run_id("labo")


@pytest.fixture(scope="session")
def sweep(store: Store, labo_run: str) -> Path:
    """A sweep of two methods over two seeds into the same experiment."""
    assert store.app(*SMOKE, "method=uniform,cmaes", "seed=0,1", "budget=4",
                     "tracking.experiment=paper", out="sweep", sweep=True) == 0
    return store.root / "sweep"
