"""Optimizers on the unit cube behind one ask/tell interface.

``make_optimizer(name, dim, seed, **options)`` builds one of ``OPTIMIZERS``: ``uniform``
(random search), ``cmaes`` (pycma, separable by default), ``bo`` (a GP on the raw
parameters, qLogNEI), ``turbo`` (TuRBO-1), ``labo`` (BO in a learned latent space), and
the peers from other libraries: ``tpe`` (Optuna's TPE) and ``ngopt`` (Nevergrad's NGOpt).
``PRESETS`` names their configurations (``bo``, ``bo_paper``, ...); ``StartFrom`` starts
any of them from given designs. See ``docs/optimizers.md``.

The configs, presets and registry import no torch (the app registers the configs as Hydra
schemas cheaply); the optimizer classes are loaded on first access.
"""

from __future__ import annotations

import importlib
from typing import Any

from codesign.optim.configs import (
    BO_PAPER,
    CMAES_PAPER,
    LABO_PAPER,
    BOConfig,
    CMAESConfig,
    Config,
    LABOConfig,
    NGOptConfig,
    TPEConfig,
    TuRBOConfig,
    UniformConfig,
)
from codesign.optim.presets import PRESETS, preset
from codesign.optim.registry import OPTIMIZERS, config_class, make_optimizer, optimizer_class

__all__ = [
    "BOConfig",
    "BOOptimizer",
    "BO_PAPER",
    "CMAESConfig",
    "CMAESOptimizer",
    "CMAES_PAPER",
    "Config",
    "LABOConfig",
    "LABOOptimizer",
    "LABO_PAPER",
    "NGOptConfig",
    "NGOptOptimizer",
    "OPTIMIZERS",
    "Optimizer",
    "PRESETS",
    "PROBLEMS",
    "StartFrom",
    "SyntheticProblem",
    "TPEConfig",
    "TPEOptimizer",
    "TuRBOConfig",
    "TuRBOOptimizer",
    "UniformConfig",
    "UniformOptimizer",
    "config_class",
    "make_optimizer",
    "make_problem",
    "optimizer_class",
    "preset",
]

#: Names loaded on first access (they import torch, BoTorch or Lightning).
_LAZY = {
    "Optimizer": "codesign.optim.base",
    "BOOptimizer": "codesign.optim.bo",
    "CMAESOptimizer": "codesign.optim.cmaes",
    "LABOOptimizer": "codesign.optim.labo",
    "TuRBOOptimizer": "codesign.optim.turbo",
    "TPEOptimizer": "codesign.optim.tpe",
    "NGOptOptimizer": "codesign.optim.ngopt",
    "UniformOptimizer": "codesign.optim.uniform",
    "StartFrom": "codesign.optim.start",
    "PROBLEMS": "codesign.optim.synthetic",
    "SyntheticProblem": "codesign.optim.synthetic",
    "make_problem": "codesign.optim.synthetic",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
