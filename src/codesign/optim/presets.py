"""Named method configurations: the plain names are the settings that work best here
(each config class's defaults), the ``_paper`` names the paper's supplementary.

The Hydra app ships one ``conf/method/<name>.yaml`` per entry with exactly these values
(tested), so ``method=bo_paper`` on the command line and ``make_optimizer(*PRESETS["bo_paper"])``
in a script give the same optimizer.
"""

from __future__ import annotations

from typing import Any

from codesign.optim.configs import BO_PAPER, CMAES_PAPER, LABO_PAPER
from codesign.optim.registry import OPTIMIZERS

__all__ = ["PRESETS", "preset"]


#: Config name -> (method, options that differ from the method's defaults).
PRESETS: dict[str, tuple[str, dict[str, Any]]] = {
    "uniform": ("uniform", {}),
    "cmaes": ("cmaes", {}),
    "cmaes_paper": ("cmaes", dict(CMAES_PAPER)),
    "bo": ("bo", {}),
    "bo_paper": ("bo", dict(BO_PAPER)),
    "turbo": ("turbo", {}),
    "labo": ("labo", {}),
    "labo_paper": ("labo", dict(LABO_PAPER)),
    "tpe": ("tpe", {}),
    "ngopt": ("ngopt", {}),
    "structured": ("structured", {}),
}
#: A method without a named configuration (one the registry found) runs its defaults.
PRESETS |= {name: (name, {}) for name in OPTIMIZERS if name not in PRESETS}


def preset(name: str) -> tuple[str, dict[str, Any]]:
    """The method and options of a named configuration.

    Raises:
        ValueError: For an unknown name, naming the known ones.
    """
    if name not in PRESETS:
        raise ValueError(f"unknown method config {name!r}; known: {', '.join(PRESETS)}")
    method, options = PRESETS[name]
    return method, dict(options)
