"""Progress of a run: a tqdm bar on a terminal, plain log lines elsewhere (sweeps, CI)."""

from __future__ import annotations

import logging
import sys
import time
from types import TracebackType

from tqdm import tqdm

log = logging.getLogger(__name__)


class Progress:
    """Evaluations done of the budget, and the best score so far.

    Args:
        total: the budget.
        done: evaluations already recorded (a resumed run).
        bar: force the bar on or off; None picks it when stdout and stderr are terminals.
    """

    def __init__(self, total: int, done: int = 0, bar: bool | None = None) -> None:
        self.total = total
        self.done = done
        self._start = time.monotonic()
        self._start_done = done
        use_bar = sys.stdout.isatty() and sys.stderr.isatty() if bar is None else bar
        self._bar = tqdm(total=total, initial=done, unit="eval", dynamic_ncols=True,
                         file=sys.stderr) if use_bar else None

    def update(self, n: int, best: float | None, last: float | None) -> None:
        """Count ``n`` more evaluations; ``best`` and ``last`` are scores (None: none yet)."""
        self.done += n
        best_text = "n/a" if best is None else f"{best:.4f}"
        if self._bar is not None:
            self._bar.set_postfix_str(f"best {best_text}", refresh=False)
            self._bar.update(n)
            return
        rate = (time.monotonic() - self._start) / max(self.done - self._start_done, 1)
        last_text = "rejected" if last is None else f"{last:.4f}"
        log.info("evaluation %d/%d  score %s  best %s  (%.1f s/eval)",
                 self.done, self.total, last_text, best_text, rate)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()
