"""Optimizers on the unit cube behind one ask/tell interface.

``make_optimizer(name, dim, seed, **options)`` builds one of ``OPTIMIZERS``: ``uniform``
(random search), ``cmaes`` (pycma), ``bo`` (GP-UCB on the raw parameters) and ``labo``
(GP-UCB in a learned latent space). See ``docs/optimizers.md``.

The LABO names (``LABOConfig``, ``LABOOptimizer``, ``LABO_PRESETS``) are loaded on first
access, because they import Lightning.
"""

from __future__ import annotations

import importlib
from typing import Any

from codesign.optim.base import Config, Optimizer
from codesign.optim.bo import BOConfig, BOOptimizer
from codesign.optim.cmaes import CMAESConfig, CMAESOptimizer
from codesign.optim.registry import OPTIMIZERS, make_optimizer, optimizer_class
from codesign.optim.synthetic import PROBLEMS, SyntheticProblem, make_problem
from codesign.optim.uniform import UniformConfig, UniformOptimizer

__all__ = [
    "BOConfig",
    "BOOptimizer",
    "CMAESConfig",
    "CMAESOptimizer",
    "Config",
    "LABOConfig",
    "LABOOptimizer",
    "LABO_PRESETS",
    "OPTIMIZERS",
    "Optimizer",
    "PROBLEMS",
    "SyntheticProblem",
    "UniformConfig",
    "UniformOptimizer",
    "make_optimizer",
    "make_problem",
    "optimizer_class",
]

_LAZY = ("LABOConfig", "LABOOptimizer", "LABO_PRESETS")


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module("codesign.optim.labo"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
