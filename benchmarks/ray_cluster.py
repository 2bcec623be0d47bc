"""Ray: a worker node killed mid-run (issue 14). A local cluster started with ``ray start``
(a head node and one worker node on this machine, 1 CPU each), a seeded app run with
``executor=ray`` pointed at its address, the worker node killed (SIGKILL to its raylet
and every process it started) while one of its trials runs; then the run's ledger is
compared with the same run under ``executor=serial``.

    .venv/bin/python benchmarks/ray_cluster.py [--kill-after 2] [--timeout 600]

If the run stops on the batch's infrastructure errors it is resumed (``resume=<id>``) on
the head node alone before the comparison. Prints: seconds, which batch the kill hit,
how many Ray tasks failed with NODE_DIED and how many Ray resubmitted (``max_retries=1``,
from the driver's log), the infrastructure errors logged, and whether every evaluation's
theta, score and per-task successes equal the serial run's.

Each node's processes carry an environment marker, so the teardown (always, also on
failure) kills exactly those by pid: ``ray stop --force`` would stop every Ray of this
user on the machine, other jobs' included.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from codesign.app.config import REPO_ROOT
from codesign.run.faults import fingerprint

RAY = Path(sys.executable).with_name("ray")
MARKER = "CODESIGN_RAY_NODE"
RUN = ["taskset=smoke", "protocol=fast", "method=uniform", "budget=6", "batch=2", "seed=0"]
COMPARED = ("evaluation", "theta", "score", "rejection", "successes", "success")
RESUBMITTED = "Attempting to resubmit task"  # the driver's core-worker log, per Ray retry
TRIAL_TITLE = b"ray::_run_in_worker"  # a Ray worker's process title while it runs a trial


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def node_pids(tag: str) -> list[int]:
    """Pids of the processes whose environment holds ``MARKER=tag``."""
    needle = f"{MARKER}={tag}\0".encode()
    pids = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                if needle in (entry / "environ").read_bytes():
                    pids.append(int(entry.name))
            except OSError:
                continue
    return pids


def running_trial(tag: str) -> bool:
    """Whether a process of the node ``tag`` is running a trial now."""
    for pid in node_pids(tag):
        try:
            if Path(f"/proc/{pid}/cmdline").read_bytes().startswith(TRIAL_TITLE):
                return True
        except OSError:
            continue
    return False


def kill(pids: list[int], sig: int) -> None:
    for pid in pids:
        try:
            os.kill(pid, sig)
        except ProcessLookupError:
            pass


def start_node(tag: str, env: dict[str, str], args: list[str], timeout: float) -> None:
    """``ray start`` one node (1 CPU, its own agent ports) marked ``tag``."""
    ports = ["--node-manager-port", "--object-manager-port", "--dashboard-agent-listen-port",
             "--dashboard-agent-grpc-port", "--runtime-env-agent-port", "--metrics-export-port"]
    command = [str(RAY), "start", *args, "--num-cpus", "1", "--object-store-memory",
               str(200 * 2**20), "--disable-usage-stats"]
    for flag in ports:
        command += [flag, str(free_port())]
    done = subprocess.run(command, env={**env, MARKER: tag}, capture_output=True, text=True,
                          timeout=timeout)
    if done.returncode:
        raise RuntimeError(f"ray start ({tag}) exited {done.returncode}: "
                           f"{(done.stdout + done.stderr)[-2000:]}")


STARTED: list[subprocess.Popen] = []  # app processes, killed at the teardown if still running


def app(overrides: list[str], out: Path, env: dict[str, str]) -> subprocess.Popen:
    """Start ``python -m codesign`` with the run's overrides, its job folder ``out``."""
    STARTED.append(subprocess.Popen([sys.executable, "-m", "codesign", *RUN, *overrides,
                             f"hydra.run.dir={out}"], cwd=REPO_ROOT, env=env,
                                    stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                    text=True))
    return STARTED[-1]


def evaluations_logged(out: Path) -> int:
    log = out / "codesign.log"
    return log.read_text().count("codesign.app.progress") if log.is_file() else 0


def run_id_of(out: Path) -> str:
    (run_file,) = out.glob("runs/*/run.json")
    return json.loads(run_file.read_text())["run_id"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--kill-after", type=int, default=2,
                        help="evaluations logged before the kill (2: it hits batch 2)")
    parser.add_argument("--timeout", type=float, default=600, help="s per wait")
    args = parser.parse_args()
    os.environ["MLFLOW_ENABLE_ARTIFACTS_PROGRESS_BAR"] = "false"  # for fingerprint, here
    root = Path(tempfile.mkdtemp(prefix="rc-", dir="/tmp"))  # short: Ray's socket paths
    uri = f"sqlite:///{root / 'mlflow.db'}"
    env = {**os.environ, "OMP_NUM_THREADS": "1",
           "PYTHONPATH": os.pathsep.join([str(REPO_ROOT / "src"),
                                          os.environ.get("PYTHONPATH", "")])}
    common = [f"tracking.uri={uri}", f"results_dir={root / 'results'}"]
    token = f"{os.getpid()}-{time.time_ns()}"
    head, worker = f"{token}-head", f"{token}-worker"
    port = free_port()
    address = f"127.0.0.1:{port}"
    began = time.monotonic()
    try:
        serial_out = root / "serial"
        serial = app(["executor=serial", *common], serial_out, env)  # runs beside the cluster

        start_node(head, env, ["--head", "--port", str(port), "--include-dashboard", "false",
                               "--temp-dir", str(root / "ray")], args.timeout)
        start_node(worker, env, ["--address", address], args.timeout)
        print(f"cluster up at {address} in {time.monotonic() - began:.0f} s "
              f"(head {len(node_pids(head))} processes, worker {len(node_pids(worker))})",
              flush=True)

        ray_out = root / "ray-run"
        ray_args = ["executor=ray", f"executor.address={address}", "executor.workers=2", *common]
        ray_began = time.monotonic()
        run = app(ray_args, ray_out, env)
        killed_at, hit_trial = None, False
        while run.poll() is None and time.monotonic() - ray_began < args.timeout:
            done = evaluations_logged(ray_out)
            if done >= args.kill_after and running_trial(worker):
                hit_trial = True
                killed_at = done
                kill(node_pids(worker), signal.SIGKILL)
                break
            time.sleep(0.2)
        if killed_at is None:
            raise RuntimeError("the worker node ran no trial after "
                               f"{args.kill_after} evaluations; nothing was killed")
        batch = killed_at // 2 + 1
        print(f"killed the worker node ({'mid-trial' if hit_trial else 'idle'}) "
              f"{time.monotonic() - ray_began:.0f} s into the run, after {killed_at} "
              f"evaluations: in batch {batch}", flush=True)
        text = run.communicate(timeout=args.timeout)[0]
        run_seconds = time.monotonic() - ray_began
        run_id = run_id_of(ray_out)
        resumed = False
        if run.returncode:
            print(f"the run exited {run.returncode}: {text.strip().splitlines()[-1]}", flush=True)
            again = app([*ray_args, f"resume={run_id}"], root / "ray-resume", env)
            text = again.communicate(timeout=args.timeout)[0]
            if again.returncode:
                raise RuntimeError(f"the resume exited {again.returncode}: {text[-2000:]}")
            resumed = True
        print(f"ray run finished{' after a resume' if resumed else ''}: "
              f"{time.monotonic() - ray_began:.0f} s (the first process {run_seconds:.0f} s)",
              flush=True)

        serial_text = serial.communicate(timeout=args.timeout)[0]
        if serial.returncode:
            raise RuntimeError(f"the serial run exited {serial.returncode}: {serial_text[-2000:]}")
        ours = fingerprint(uri, run_id, root / "fp-ray")
        alone = fingerprint(uri, run_id_of(serial_out), root / "fp-serial")
        infra = sum(v for _, v in ours["metrics"].get("train/infra_errors", []))
        logs = list((root / "ray").glob("session_*/logs/*core-driver*.log"))
        driver_log = "".join(p.read_text(errors="replace") for p in logs)
        died, retries = driver_log.count("error NODE_DIED"), driver_log.count(RESUBMITTED)
        equal = [[r[k] for k in COMPARED] for r in ours["records"]] == \
                [[r[k] for k in COMPARED] for r in alone["records"]]
        print(f"infrastructure errors logged: {infra:g}; Ray tasks failed with NODE_DIED: "
              f"{died}, resubmitted by Ray (max_retries=1): {retries}", flush=True)
        print(f"status {ours['status']} (serial {alone['status']}); {len(ours['records'])} "
              f"evaluations; theta, score and successes per evaluation equal to the serial "
              f"run: {'yes' if equal else 'no'}; best score {ours['best_score']} "
              f"(serial {alone['best_score']}); {time.monotonic() - began:.0f} s in all",
              flush=True)
    finally:
        for process in STARTED:
            if process.poll() is None:
                process.kill()
        pids = node_pids(head) + node_pids(worker)
        kill(pids, signal.SIGTERM)
        deadline = time.monotonic() + 15
        while node_pids(head) + node_pids(worker) and time.monotonic() < deadline:
            time.sleep(0.5)
        left = node_pids(head) + node_pids(worker)
        kill(left, signal.SIGKILL)
        print(f"teardown: {len(pids)} cluster processes stopped ({len(left)} by SIGKILL); "
              f"files in {root}", flush=True)


if __name__ == "__main__":
    main()
