"""Kill points for the fault tests: ``python -m codesign.run.faults POINT:N[:term] -- OVERRIDES``.

Runs ``python -m codesign OVERRIDES`` in this process and SIGKILLs it (no
handler, no cleanup: as ``kill -9`` or a lost machine would) the ``N``-th time
it reaches ``POINT`` (1-based, counted in this process); with ``:term`` it sends
itself SIGTERM there instead (a stop the app handles, at a known point whatever
the machine's speed):

- ``step``: a physics step of a grasp trial (mid-trial);
- ``evaluated``: a batch evaluated, before anything of it is recorded;
- ``recorded``: a batch in the ledger and its metrics logged, before the optimizer is told
  (tells that replay the ledger on resume count too);
- ``told``: the optimizer told, before its state is saved (idem);
- ``ledger-upload``: half of a ledger batch file copied into the artifact store;
- ``state-upload``: half of the optimizer state file copied into the artifact store.

Upload points need a local artifact store (a ``sqlite:///`` tracking URI).
``run_chain`` starts a run killed at one point, resumes it killed at the next,
and so on, then lets it finish; ``fingerprint`` is what must come out equal to
the same run left alone. Used by ``tests/app/test_faults.py``; nothing here runs
unless called.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from urllib.parse import unquote, urlparse

POINTS = ("step", "evaluated", "recorded", "told", "ledger-upload", "state-upload")


def _die(signum: int = signal.SIGKILL) -> None:
    sys.stdout.flush()
    sys.stderr.flush()
    os.kill(os.getpid(), signum)


def _counting(n: int, original: Callable[..., Any], before: bool,
              signum: int = signal.SIGKILL) -> Callable[..., Any]:
    """``original`` that sends the process ``signum`` at its ``n``-th call (before or
    after it)."""
    calls = 0

    def wrapper(*args: Any, **kwargs: Any) -> Any:
        nonlocal calls
        calls += 1
        if calls == n and before:
            _die(signum)
        result = original(*args, **kwargs)
        if calls == n:
            _die(signum)
        return result

    return wrapper


def _half_upload(n: int, folder: str) -> None:
    """``Run.log_artifact`` that, at its ``n``-th call into ``folder``, copies half the file."""
    from codesign.app.tracking import Run

    original = Run.log_artifact
    calls = 0

    def log_artifact(self: Run, path: Path, artifact_path: str | None = None) -> None:
        nonlocal calls
        if artifact_path == folder:
            calls += 1
            if calls == n:
                root = urlparse(self.client.get_run(self.run_id).info.artifact_uri)
                dst = Path(unquote(root.path)) / folder / Path(path).name
                dst.parent.mkdir(parents=True, exist_ok=True)
                data = Path(path).read_bytes()
                dst.write_bytes(data[:len(data) // 2])
                _die()
        original(self, path, artifact_path)

    Run.log_artifact = log_artifact  # type: ignore[method-assign]


def install(point: str, n: int, signum: int = signal.SIGKILL) -> None:
    """Arrange ``signum`` (SIGKILL; SIGTERM at a point that is not an upload) at the
    ``n``-th time this process reaches ``point``.

    Raises:
        ValueError: an unknown point, a count below 1, or SIGTERM at an upload point.
    """
    if point not in POINTS or n < 1:
        raise ValueError(f"{point}:{n}: use one of {', '.join(POINTS)} with a count >= 1")
    if signum != signal.SIGKILL and point.endswith("-upload"):
        raise ValueError(f"{point}:{n}:term: an upload point only kills; term works at "
                         f"{', '.join(p for p in POINTS if not p.endswith('-upload'))}")
    import pybullet

    from codesign.app import loop

    if point == "step":
        pybullet.stepSimulation = _counting(n, pybullet.stepSimulation, True, signum)
    elif point == "evaluated":
        loop.to_records = _counting(n, loop.to_records, True, signum)
    elif point == "recorded":
        loop._tell = _counting(n, loop._tell, True, signum)
    elif point == "told":
        loop._tell = _counting(n, loop._tell, False, signum)
    elif point == "ledger-upload":
        _half_upload(n, loop.ARTIFACT_DIR)
    else:
        _half_upload(n, str(Path(loop.STATE_ARTIFACT).parent))


def _timeless(record: dict[str, Any]) -> dict[str, Any]:
    """A ledger record's JSON without its times (they differ between two runs of it)."""
    out = {k: v for k, v in record.items() if k not in ("seconds", "cpu_seconds")}
    if out.get("rescore"):
        out["rescore"] = {k: v for k, v in out["rescore"].items() if k != "cpu_seconds"}
    return out


def fingerprint(uri: str, run_id: str, scratch: Path) -> dict[str, Any]:
    """What a finished run must share with the same run left alone: its status, every
    ledger record (evaluation, theta, score, cost, rejection, per-task successes), every
    metric's ``(step, value)`` history (a duplicated step shows; of ``train/seconds`` and
    ``train/cpu_seconds``, times, the steps alone) and the best design."""
    from mlflow.tracking import MlflowClient

    from codesign.app.loop import CPU_METRIC, SECONDS_METRIC

    client = MlflowClient(tracking_uri=uri)
    run = client.get_run(run_id)
    folder = Path(client.download_artifacts(run_id, "ledger", str(scratch / run_id)))
    records, owners = [], set()
    for path in sorted(folder.glob("batch-*.json")):
        payload = json.loads(path.read_text())
        owners.add(payload.get("run_id"))
        records += [_timeless(r) for r in payload["records"]]
    best = json.loads(Path(client.download_artifacts(run_id, "best/theta.json",
                                                     str(scratch / run_id))).read_text())
    metrics = {key: sorted((m.step, None if key in (SECONDS_METRIC, CPU_METRIC) else m.value)
                           for m in client.get_metric_history(run_id, key))
               for key in run.data.metrics}
    return {"status": run.info.status, "records": records, "owners": sorted(map(str, owners)),
            "metrics": metrics, "best_theta": best["theta"], "best_score": best["score"]}


def recorded(uri: str, run_id: str, scratch: Path) -> list[dict[str, Any]]:
    """The evaluations a resume of the run can use now: its ledger's valid batches."""
    from codesign.app.ledger import Ledger
    from codesign.app.tracking import Run

    run = Run(uri, run_id)
    folder = scratch / "ledger"
    if run.download("ledger", scratch) is None:
        return []
    return [{"evaluation": r.evaluation, "theta": list(r.theta), "score": r.score}
            for r in Ledger.load(folder, run_id)]


_RESUMED = re.compile(r"resumed with (\d+) recorded evaluations")


@dataclass
class Chain:
    """The outcome of ``run_chain``.

    Attributes:
        run_id: the run.
        kills: per kill point, whether it was reached (the process died of SIGKILL); a
            process that finishes before its point ends the chain.
        lost: evaluations recorded at some kill and missing (or different) at the end.
        recomputed: recorded evaluations a resume did not start from (evaluated again).
        evaluated: evaluations each process simulated and recorded (budget in all, if none
            was recomputed).
    """

    run_id: str
    kills: list[tuple[str, bool]] = field(default_factory=list)
    lost: int = 0
    recomputed: int = 0
    evaluated: list[int] = field(default_factory=list)


def run_chain(overrides: Sequence[str], uri: str, kills: Sequence[str], root: Path,
              finish: Callable[[list[str]], int] | None = None, timeout: float = 600) -> Chain:
    """Start a run killed at ``kills[0]``, resume it killed at each later point, then finish it.

    Args:
        overrides: the run's ``python -m codesign`` overrides (a seeded, local-store run).
        uri: its ``sqlite:///`` tracking URI.
        kills: ``POINT:N`` per process.
        root: folder for the job folders and scratch files.
        finish: runs the last, unkilled resume with these arguments and returns its exit
            status (default: another ``python -m codesign`` process).
        timeout: s per process.

    Raises:
        RuntimeError: a process that neither finished nor died of SIGKILL, or a run that
            is not FINISHED at the end (the message holds the process's last output).
    """
    run_id: str | None = None
    chain: Chain | None = None
    before: list[dict[str, Any]] = []
    for k, spec in enumerate([*kills, None]):
        out = root / f"job-{k}"
        args = [*overrides, f"tracking.uri={uri}", f"hydra.run.dir={out}"]
        if run_id is not None:
            args.append(f"resume={run_id}")
        if spec is None and finish is not None:
            returncode, text = finish(args), ""
        else:
            command = [sys.executable, "-m", "codesign.run.faults", spec, "--", *args] if spec \
                else [sys.executable, "-m", "codesign", *args]
            done = subprocess.run(command, capture_output=True, text=True, timeout=timeout)
            returncode, text = done.returncode, done.stdout + done.stderr
        if returncode not in (0, -signal.SIGKILL):
            raise RuntimeError(f"{spec or 'the final resume'} exited {returncode}: "
                               f"{text[-2000:]}")
        if run_id is None:
            files = sorted(out.glob("runs/*/run.json"))
            if not files:
                raise RuntimeError(f"{spec} died before its run existed: {text[-2000:]}")
            run_id = json.loads(files[0].read_text())["run_id"]
            chain = Chain(run_id)
        assert chain is not None
        start = 0
        if k:
            log_file = out / "codesign.log"
            match = _RESUMED.search(log_file.read_text() if log_file.is_file() else "")
            # no such line: killed before its restore ended, so it evaluated nothing
            start = int(match.group(1)) if match else len(before)
            chain.recomputed += max(len(before) - start, 0)
        now = recorded(uri, run_id, root / f"scratch-{k}")
        chain.evaluated.append(len(now) - start)
        if spec is not None:
            chain.kills.append((spec, returncode == -signal.SIGKILL))
        chain.lost += sum(1 for r in before if r not in now)
        before = now
        if returncode == 0:  # finished before its kill point: the later ones are not reached
            chain.kills += [(later, False) for later in kills[k + 1:]]
            break
    return chain


def main(argv: list[str]) -> int:
    """``POINT:N[:term] [--] OVERRIDES...``: install the kill point, then run the app."""
    parts = argv[0].split(":") if argv else []
    if len(parts) not in (2, 3) or parts[2:] not in ([], ["term"]):
        print(f"usage: python -m codesign.run.faults POINT:N[:term] -- OVERRIDES (POINT: "
              f"{', '.join(POINTS)})", file=sys.stderr)
        return 2
    point, count = parts[:2]
    try:
        install(point, int(count), signal.SIGTERM if parts[2:] else signal.SIGKILL)
    except ValueError as err:
        print(f"codesign.run.faults: error: {err}", file=sys.stderr)
        return 2
    from codesign.run.main import cli

    rest = argv[1:][1:] if argv[1:2] == ["--"] else argv[1:]
    sys.argv = ["codesign", *rest]
    return cli()


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
