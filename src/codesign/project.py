"""Where a user's project lives: the checkout this code runs from, or, for an installed
package, the working directory. Runs write their MLflow store, ``results/``,
``outputs/`` and ``multirun/`` there; commands that look up a run id look there."""

from __future__ import annotations

from pathlib import Path

__all__ = ["CHECKOUT", "PACKAGE_DIR", "checkout_root", "project_root"]

PACKAGE_DIR = Path(__file__).resolve().parent  # the codesign package


def checkout_root(package: Path = PACKAGE_DIR) -> Path | None:
    """The repository root when ``package`` is a checkout's ``src/codesign`` with ``conf/``
    beside ``src/`` (an editable install too); None for an installed package."""
    root = package.parents[1]
    in_checkout = package.parent.name == "src" and (root / "conf" / "config.yaml").is_file()
    return root if in_checkout else None


#: The checkout this code runs from; None when it runs as an installed package.
CHECKOUT = checkout_root()


def project_root() -> Path:
    """The checkout's root, else (an installed package) the working directory."""
    return CHECKOUT or Path.cwd()
