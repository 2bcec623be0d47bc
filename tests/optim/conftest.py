"""Shared pieces of the optimizer tests (the session's cache folder is set in tests/)."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from pytorch_lightning.loggers import Logger

from codesign.optim import make_optimizer
from codesign.optim.synthetic import make_problem, run

torch.set_num_threads(1)


@pytest.fixture(scope="session")
def uniform_hartmann() -> list[np.ndarray]:
    """Scores of 30 uniform designs (in asks of 5) on Hartmann-6 in 185-d, seeds 0..9.

    BO and LABO with seed s start from the same 10 designs as uniform search with seed s.
    """
    problem = make_problem("hartmann6")
    return [run(make_optimizer("uniform", 185, s), problem, 30, 5) for s in range(10)]


class MetricsRecorder(Logger):
    """A Lightning logger that keeps what it receives: ``rows`` of (step, metrics), and
    whether it was finalized (a run's logger must stay open between training phases)."""

    def __init__(self) -> None:
        super().__init__()
        self.rows: list[tuple[int | None, dict[str, float]]] = []
        self.finalized = False

    @property
    def name(self) -> str:
        return "recorder"

    @property
    def version(self) -> int:
        return 0

    def log_metrics(self, metrics: dict[str, float], step: int | None = None) -> None:
        self.rows.append((step, dict(metrics)))

    def log_hyperparams(self, params, *args, **kwargs) -> None:  # noqa: ANN001 - Lightning's
        pass

    def finalize(self, status: str) -> None:
        self.finalized = True


@pytest.fixture
def recorder() -> MetricsRecorder:
    """A fresh ``MetricsRecorder``."""
    return MetricsRecorder()
