"""Test-session set-up: a private cache, so tests neither read nor write ``~/.cache``."""

from __future__ import annotations

import os
import tempfile

import torch


def pytest_configure(config) -> None:  # noqa: ANN001 - pytest's hook signature
    """Point ``CODESIGN_CACHE`` (objects, pretrained VAEs) at a fresh folder;
    subprocesses inherit it."""
    os.environ["CODESIGN_CACHE"] = tempfile.mkdtemp(prefix="codesign-test-cache-")
    torch.set_num_threads(1)
