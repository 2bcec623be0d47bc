"""Test-session set-up: a private cache, so tests neither read nor write ``~/.cache``."""

from __future__ import annotations

import os
import tempfile

import torch


def pytest_configure(config) -> None:  # noqa: ANN001 - pytest's hook signature
    """Point ``CODESIGN_CACHE`` (objects, pretrained VAEs) and ``CODESIGN_RESULTS`` (run
    records) at fresh folders; subprocesses inherit them."""
    os.environ["CODESIGN_CACHE"] = tempfile.mkdtemp(prefix="codesign-test-cache-")
    os.environ["CODESIGN_RESULTS"] = tempfile.mkdtemp(prefix="codesign-test-results-")
    torch.set_num_threads(1)
