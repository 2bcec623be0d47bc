"""Who may write a run: a lease held through run tags, and a clean stop on SIGTERM/SIGINT.

The process working on a run writes ``codesign.owner`` (``host pid token``)
and refreshes ``codesign.heartbeat`` (Unix seconds) from a background thread
every ``BEAT_S``. Another process may take the run over when the owner is
gone: its process no longer exists (same host), or its heartbeat is older than
``LEASE_S`` (any host, so it works across machines sharing a tracking server).
Taking over writes the tags, waits ``SETTLE_S`` and reads them back: of two
processes claiming at once, the one whose claim was overwritten gives up; the
owner also checks the tag before recording each batch.
"""

from __future__ import annotations

import contextlib
import logging
import os
import signal
import socket
import threading
import time
import uuid
from collections.abc import Iterator
from dataclasses import dataclass
from types import FrameType

from codesign.app.tracking import Run

log = logging.getLogger(__name__)

OWNER_TAG = "codesign.owner"
HEARTBEAT_TAG = "codesign.heartbeat"
BEAT_S = 20.0  # s between heartbeats
LEASE_S = 120.0  # s without a heartbeat after which an owner on another host is presumed dead
SETTLE_S = 1.0  # s between writing a claim and reading it back


class RunHeld(RuntimeError):
    """The run belongs to another live process (a one-line message says which)."""


@dataclass(frozen=True)
class Owner:
    """A process holding a run: ``host``, ``pid`` and a ``token`` unique to the claim."""

    host: str
    pid: int
    token: str

    def __str__(self) -> str:
        return f"{self.host} {self.pid} {self.token}"

    @classmethod
    def parse(cls, text: str | None) -> Owner | None:
        parts = (text or "").split()
        if len(parts) != 3 or not parts[1].isdigit():
            return None
        return cls(parts[0], int(parts[1]), parts[2])

    def alive(self) -> bool | None:
        """Whether its process exists: True/False on this host, None (unknown) elsewhere."""
        if self.host != socket.gethostname():
            return None
        try:
            os.kill(self.pid, 0)
        except ProcessLookupError:
            return False
        except PermissionError:
            return True
        return True


def holder(tags: dict[str, str], now: float | None = None) -> tuple[Owner, float] | None:
    """The live owner of a run with these tags and its heartbeat's age (s), or None."""
    owner = Owner.parse(tags.get(OWNER_TAG))
    if owner is None:
        return None
    try:
        age = (time.time() if now is None else now) - float(tags.get(HEARTBEAT_TAG, "nan"))
    except ValueError:
        age = float("nan")
    alive = owner.alive()
    if alive is False or not age <= LEASE_S:  # NaN (no heartbeat) counts as expired
        return None
    return owner, age


class Lease:
    """This process's hold on ``run`` (a context manager: claimed on entry, released on exit).

    Raises:
        RunHeld: on entry, when another live process holds the run.
    """

    def __init__(self, run: Run, beat_s: float = BEAT_S, settle_s: float = SETTLE_S) -> None:
        self.run = run
        self.me = Owner(socket.gethostname(), os.getpid(), uuid.uuid4().hex[:12])
        self._beat_s = beat_s
        self._settle_s = settle_s
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.lost: str | None = None  # why the lease was lost, set by the heartbeat thread

    def _write(self) -> None:
        self.run.set_tags({OWNER_TAG: str(self.me), HEARTBEAT_TAG: f"{time.time():.3f}"})

    def _refuse(self, owner: Owner, age: float) -> RunHeld:
        where = "this machine" if owner.host == self.me.host else owner.host
        return RunHeld(f"run {self.run.run_id} is held by process {owner.pid} on {where} "
                       f"(heartbeat {age:.0f} s ago); stop that process, or wait until it "
                       f"has been silent for {LEASE_S:.0f} s")

    def claim(self) -> None:
        """Take the run, or raise ``RunHeld`` naming the process that holds it."""
        held = holder(self.run.tags)
        if held is not None and held[0] != self.me:
            raise self._refuse(*held)
        self._write()
        time.sleep(self._settle_s)
        self.check()
        self._thread = threading.Thread(target=self._beat, name="codesign-heartbeat",
                                        daemon=True)
        self._thread.start()

    def check(self) -> None:
        """Raise ``RunHeld`` when another process has taken the run over."""
        if self.lost:
            raise RunHeld(self.lost)
        owner = Owner.parse(self.run.tags.get(OWNER_TAG))
        if owner != self.me:
            tags = self.run.tags
            age = time.time() - float(tags.get(HEARTBEAT_TAG, time.time()))
            raise self._refuse(owner, age) if owner else RunHeld(
                f"run {self.run.run_id} lost its owner tag; another process released it")

    def _beat(self) -> None:
        while not self._stop.wait(self._beat_s):
            try:
                if Owner.parse(self.run.tags.get(OWNER_TAG)) != self.me:
                    self.lost = f"run {self.run.run_id} was taken over by another process"
                    return
                self.run.set_tags({HEARTBEAT_TAG: f"{time.time():.3f}"})
            except Exception as err:  # a store briefly unreachable: try again next beat
                log.warning("heartbeat of run %s failed: %s", self.run.run_id, err)

    def release(self) -> None:
        """Stop the heartbeat and clear the owner tag (if it is still ours)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
        with contextlib.suppress(Exception):
            if Owner.parse(self.run.tags.get(OWNER_TAG)) == self.me:
                self.run.delete_tag(OWNER_TAG)

    def __enter__(self) -> Lease:
        self.claim()
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()


class Stopped(BaseException):  # noqa: N818 - like KeyboardInterrupt, not an error
    """SIGTERM or SIGINT arrived; ``signum`` says which."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum
        self.reported = False  # whether the job has said what it kept


class StopSignals:
    """SIGTERM and SIGINT raise ``Stopped``, except inside ``held()``, which defers them
    to its end: a batch being evaluated is abandoned, one being recorded is finished.

    Installed only in the main thread (signals cannot be handled elsewhere);
    the previous handlers come back on exit.
    """

    SIGNALS = (signal.SIGTERM, signal.SIGINT)

    def __init__(self) -> None:
        self._holding = 0
        self._pending: int | None = None
        self._previous: dict[int, object] = {}

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        if self._holding:
            self._pending = signum
        else:
            raise Stopped(signum)

    @contextlib.contextmanager
    def held(self, last: bool = False) -> Iterator[None]:
        """Defer SIGTERM/SIGINT to the end of the block, then raise ``Stopped``; with
        ``last`` (the block that ends the job) a signal that came during it is dropped."""
        self._holding += 1
        try:
            yield
        finally:
            self._holding -= 1
        if not self._holding and self._pending is not None:
            signum, self._pending = self._pending, None
            if not last:
                raise Stopped(signum)

    def __enter__(self) -> StopSignals:
        if threading.current_thread() is threading.main_thread():
            self._previous = {s: signal.signal(s, self._handle) for s in self.SIGNALS}
        return self

    def __exit__(self, *exc: object) -> None:
        for signum, handler in self._previous.items():
            signal.signal(signum, handler)
