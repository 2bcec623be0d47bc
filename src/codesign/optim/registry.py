"""``make_optimizer``: build any optimizer of this package by name."""

from __future__ import annotations

import ast
import importlib
from pathlib import Path
from typing import TYPE_CHECKING, Any

from codesign.optim.configs import (
    BOConfig,
    CMAESConfig,
    Config,
    LABOConfig,
    NGOptConfig,
    StructuredConfig,
    TPEConfig,
    TuRBOConfig,
    UniformConfig,
)

if TYPE_CHECKING:
    from codesign.optim.base import Optimizer

__all__ = ["OPTIMIZERS", "config_class", "make_optimizer", "optimizer_class"]

#: Method name -> module and class, imported on first use (LABO's loads Lightning,
#: which takes seconds; the peers load Optuna and Nevergrad).
_CLASSES = {
    "uniform": ("codesign.optim.uniform", "UniformOptimizer"),
    "cmaes": ("codesign.optim.cmaes", "CMAESOptimizer"),
    "bo": ("codesign.optim.bo", "BOOptimizer"),
    "turbo": ("codesign.optim.turbo", "TuRBOOptimizer"),
    "labo": ("codesign.optim.labo", "LABOOptimizer"),
    "tpe": ("codesign.optim.tpe", "TPEOptimizer"),
    "ngopt": ("codesign.optim.ngopt", "NGOptOptimizer"),
    "structured": ("codesign.optim.structured", "StructuredOptimizer"),
}
_CONFIGS: dict[str, type[Config]] = {
    "uniform": UniformConfig,
    "cmaes": CMAESConfig,
    "bo": BOConfig,
    "turbo": TuRBOConfig,
    "labo": LABOConfig,
    "tpe": TPEConfig,
    "ngopt": NGOptConfig,
    "structured": StructuredConfig,
}


def _declared(path: Path) -> tuple[str, str] | None:
    """(method, class) of the optimizer a module of this package declares, read from its
    source: a class whose body assigns ``name = "<method>"`` and ``config_class``."""
    for node in ast.parse(path.read_text(), str(path)).body:
        if isinstance(node, ast.ClassDef):
            assigned = {target.id: statement.value for statement in node.body
                        if isinstance(statement, ast.Assign) for target in statement.targets
                        if isinstance(target, ast.Name)}
            name = assigned.get("name")
            if isinstance(name, ast.Constant) and isinstance(name.value, str) \
                    and "config_class" in assigned:
                return name.value, node.name
    return None


def _discover() -> None:
    """Add the optimizer of each module of this package the tables above lack (a new
    ``codesign/optim/<module>.py``). Its module is imported here, for its config class."""
    listed = {module for module, _ in _CLASSES.values()}
    for path in sorted(Path(__file__).parent.glob("*.py")):
        module = f"{__package__}.{path.stem}"
        if module in listed or (declared := _declared(path)) is None:
            continue
        name, cls = declared
        _CLASSES[name] = (module, cls)
        _CONFIGS[name] = getattr(importlib.import_module(module), cls).config_class


_discover()

#: The methods: the paper's baselines, TuRBO, LABO, then the peers from other libraries
#: (Optuna's TPE, Nevergrad's NGOpt), ``structured``, then any found by ``_discover``.
OPTIMIZERS: tuple[str, ...] = tuple(_CLASSES)


def optimizer_class(name: str) -> type[Optimizer]:
    """The optimizer class of a method.

    Raises:
        ValueError: For an unknown method, naming the known ones.
    """
    if name not in _CLASSES:
        raise ValueError(f"unknown optimizer {name!r}; known: {', '.join(OPTIMIZERS)}")
    module, cls = _CLASSES[name]
    return getattr(importlib.import_module(module), cls)


def config_class(name: str) -> type[Config]:
    """The config dataclass of a method (the schema of its Hydra options), without
    importing the method's module.

    Raises:
        ValueError: For an unknown method, naming the known ones.
    """
    if name not in _CONFIGS:
        raise ValueError(f"unknown optimizer {name!r}; known: {', '.join(OPTIMIZERS)}")
    return _CONFIGS[name]


def make_optimizer(name: str, dim: int, seed: int, **options: Any) -> Optimizer:
    """Make an optimizer on ``[0, 1]^dim``.

    Args:
        name: One of ``OPTIMIZERS``.
        dim: Dimension of the design space.
        seed: Seed of all its random choices.
        **options: Fields of the method's config (``UniformConfig``, ``CMAESConfig``,
            ``BOConfig``, ``TuRBOConfig``, ``LABOConfig``, ``TPEConfig``, ``NGOptConfig``); LABO
            also takes ``logger``.

    Returns:
        The optimizer.

    Raises:
        ValueError: For an unknown method or option, or an invalid value.
    """
    return optimizer_class(name).from_options(dim, seed, options)
