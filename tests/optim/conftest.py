"""Shared pieces of the optimizer tests (the session's cache folder is set in tests/)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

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
