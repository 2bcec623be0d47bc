"""The common part of the optimizers that wrap another library's ask/tell (Optuna, Nevergrad).

``LibraryOptimizer`` keeps the project's interface on top of a library object that asks
and is told one design at a time:

- ``ask(n)`` asks the library ``n`` times; each design stays *pending* with the library's
  handle (an Optuna trial, a Nevergrad candidate) until it is told.
- ``tell`` matches each told row to a pending design equal to it (within
  ``SAME_DESIGN_ATOL`` in every coordinate) and tells the library through that handle.
  A row that equals none (a given start design, a replayed batch whose re-asked designs
  differ from the recorded ones) takes the place of the oldest pending design, as in
  ``bo``: that design is dropped (``_drop``) and the row is told as a design the library
  did not ask.
- A rejected design (score ``None``) is told per ``rejected``: ``worst``: with the worst
  score told so far (a design rejected before any was simulated is excluded);
  ``exclude``: as the library's "no result" (``_tell`` with ``None``).
- The library's randomness: it is seeded with the optimizer's seed, and every call into
  it runs with numpy's global generator swapped for a private one seeded alike (Nevergrad
  draws from ``np.random`` in places), so asks depend only on the seed and the tells.

State without pickle: the library objects are not plain data, so the state is the log of
every ask (the designs) and tell (designs and scores). Loading replays the log into a
fresh library object seeded alike and checks that the replayed asks equal the logged ones
within ``SAME_DESIGN_ATOL``: another CPU's float kernels (numpy's AVX-512 against AVX2, say)
move a library's numbers in the last digits, and the log is the one a run made where it
started. A resume therefore costs as much optimizer time as the run had spent asking so far.
"""

from __future__ import annotations

from abc import abstractmethod
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from typing import Any

import numpy as np
import torch

from codesign.optim.base import Optimizer, check_tell
from codesign.optim.configs import Config

__all__ = ["SAME_DESIGN_ATOL", "LibraryOptimizer"]

#: Two designs closer than this in every coordinate are the same design. Nevergrad's CMA
#: replayed on an AVX-512 CPU a log made on an AVX2 one differs by up to 2.5e-9 after 100
#: evaluations; a different design differs by far more than 1e-6.
SAME_DESIGN_ATOL = 1e-6


class LibraryOptimizer(Optimizer):
    """Ask/tell bookkeeping, rejected designs, global-RNG isolation and replayed state.

    Subclasses implement ``_new`` (a fresh seeded library object), ``_ask_one``,
    ``_tell`` and ``_drop``, and give their config a ``rejected`` field.

    Args:
        dim: Dimension of the design space.
        seed: Seed of the library and of the private global generator.
        config: The method's config.
    """

    def __init__(self, dim: int, seed: int, config: Config) -> None:
        super().__init__(dim, seed, config)
        self._reset()

    def _reset(self) -> None:
        """A fresh library object and empty records."""
        self._global_rng = np.random.RandomState(self.seed).get_state()
        self._pending: list[tuple[np.ndarray, Any]] = []
        self._worst: float | None = None
        self._log: list[dict[str, Any]] = []
        with self._library_rng():
            self._new()

    @contextmanager
    def _library_rng(self) -> Iterator[None]:
        """Run the block with numpy's global generator in this optimizer's private state."""
        outer = np.random.get_state()
        np.random.set_state(self._global_rng)
        try:
            yield
        finally:
            self._global_rng = np.random.get_state()
            np.random.set_state(outer)

    @abstractmethod
    def _new(self) -> None:
        """Make the library object, seeded with ``self.seed``."""

    @abstractmethod
    def _ask_one(self) -> tuple[np.ndarray, Any]:
        """One design, shape (dim,), in [0, 1], and the library's handle of it."""

    @abstractmethod
    def _tell(self, handle: Any | None, x: np.ndarray, score: float | None) -> None:
        """Tell the library one design: through its ``handle``, or as a design it did not
        ask (``handle`` None); ``score`` None: the design has no result (excluded)."""

    @abstractmethod
    def _drop(self, handle: Any) -> None:
        """Forget a pending design that will never be told."""

    def ask(self, n: int) -> np.ndarray:
        """Ask the library for ``n`` designs, shape (n, dim), in [0, 1]."""
        n = self._check_n(n)
        with self._library_rng():
            asked = [self._ask_one() for _ in range(n)]
        X = np.stack([np.clip(np.asarray(x, dtype=np.float64), 0.0, 1.0) for x, _ in asked])
        self._pending += [(x, h) for x, (_, h) in zip(X, asked, strict=True)]
        self._log.append({"ask": torch.from_numpy(X.copy())})
        return X.copy()

    def tell(
        self,
        X: np.ndarray,
        scores: Sequence[float | None] | np.ndarray,
        labels: np.ndarray | None = None,
    ) -> None:
        """Tell the library (see the module docstring; labels are unused)."""
        told = check_tell(self.dim, X, scores, labels)
        self._log.append(
            {"tell": torch.from_numpy(told.X.copy()), "scores": torch.from_numpy(told.scores)}
        )
        feasible = told.scores[told.feasible]
        if len(feasible):
            low = float(feasible.min())
            self._worst = low if self._worst is None else min(self._worst, low)
        handles: list[Any | None] = []
        for x in told.X:
            hit = self._pending_match(x)
            handles.append(None if hit is None else self._pending.pop(hit)[1])
        with self._library_rng():
            for _ in range(min(handles.count(None), len(self._pending))):
                self._drop(self._pending.pop(0)[1])
            for handle, x, score in zip(handles, told.X, told.scores, strict=True):
                self._tell(handle, x, self._result(score))

    def _pending_match(self, x: np.ndarray) -> int | None:
        """The index of the pending design closest to ``x`` if it is within
        ``SAME_DESIGN_ATOL``, else None."""
        if not self._pending:
            return None
        gaps = [float(np.abs(p - x).max()) for p, _ in self._pending]
        best = int(np.argmin(gaps))
        return best if gaps[best] <= SAME_DESIGN_ATOL else None

    def _result(self, score: float) -> float | None:
        """The score told to the library for one design (NaN: rejected)."""
        if not np.isnan(score):
            return float(score)
        return self._worst if self.config.rejected == "worst" else None  # type: ignore[attr-defined]

    @property
    def pending(self) -> np.ndarray:
        """Designs asked and not yet told back, shape (p, dim)."""
        return np.array([x for x, _ in self._pending]).reshape(-1, self.dim)

    def _extra_state(self) -> dict[str, Any]:
        return {"log": [dict(entry) for entry in self._log]}

    def _load_extra_state(self, state: dict[str, Any]) -> None:
        self._reset()
        for entry in state["log"]:
            if "ask" in entry:
                logged = entry["ask"].numpy()
                gap = float(np.abs(self.ask(len(logged)) - logged).max(initial=0.0))
                if gap > SAME_DESIGN_ATOL:
                    raise ValueError(
                        f"the {self.name} log does not replay to the logged asks (they differ "
                        f"by up to {gap:.3g}, above {SAME_DESIGN_ATOL:g}: another library "
                        "version?)"
                    )
            else:
                scores = entry["scores"].numpy()
                self.tell(entry["tell"].numpy(), [None if np.isnan(s) else s for s in scores])
