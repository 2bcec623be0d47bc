"""Fault benchmark: seeded runs SIGKILLed at many points, resumed each time, against the
same run left alone.

    .venv/bin/python benchmarks/faults.py [--method uniform] [--budget 6] [--batch 2]
        [--out faults.jsonl]

Each chain starts a run killed at its first point (``codesign.run.faults``), resumes it
killed at the next, and so on, then lets it finish. Prints, per chain and in total: kill
points reached, evaluations lost (recorded at a kill, missing or different at the end),
recomputed (recorded, yet evaluated again by a resume), duplicated (an evaluation number
or a metric step twice), whether the ledger, every metric's history and the best design
equal the run left alone, and the wall time. Each chain's figures are appended to
``--out`` as a JSON line when it ends.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from codesign.app.config import REPO_ROOT
from codesign.run.faults import fingerprint, run_chain

# With budget 6 and batch 2 (three batches): each list is one chain of processes. A point
# is not reached when its process finishes first (``recorded``/``told`` count the tells
# that replay the ledger too), which ends the chain: chains 4 and 5 reach the points
# that chains 1 and 3 do not.
CHAINS = (
    ("step:1", "evaluated:1", "recorded:1", "told:1", "ledger-upload:1", "state-upload:1",
     "step:2000"),
    ("ledger-upload:2", "recorded:2", "state-upload:2", "evaluated:2", "step:4000"),
    ("told:2", "step:300", "ledger-upload:1", "told:3"),
    ("state-upload:3", "recorded:4", "step:8000"),
    ("state-upload:2", "evaluated:1", "told:3", "step:4000"),
    ("step:8000", "state-upload:1", "recorded:3"),
)
COMPARED = ("status", "records", "metrics", "best_theta", "best_score")


def duplicated(fp: dict) -> int:
    """Evaluation numbers and metric steps recorded more than once."""
    numbers = [r["evaluation"] for r in fp["records"]]
    extra = len(numbers) - len(set(numbers))
    for history in fp["metrics"].values():
        steps = [s for s, _ in history]
        extra += len(steps) - len(set(steps))
    return extra


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--method", default="uniform")
    parser.add_argument("--budget", type=int, default=6)
    parser.add_argument("--batch", type=int, default=2)
    parser.add_argument("--seed", type=int, default=3)
    parser.add_argument("--chains", type=int, nargs="*", default=None,
                        help=f"which chains to run (default: all {len(CHAINS)})")
    parser.add_argument("--out", type=Path, default=None, help="append a JSON line per chain")
    args = parser.parse_args()
    os.environ.setdefault("MLFLOW_ENABLE_ARTIFACTS_PROGRESS_BAR", "false")
    overrides = ["taskset=smoke", "protocol=rapid", "executor=serial", f"method={args.method}",
                 f"budget={args.budget}", f"batch={args.batch}", f"seed={args.seed}"]
    root = Path(tempfile.mkdtemp(prefix="codesign-faults-"))
    uri = f"sqlite:///{root / 'mlflow.db'}"
    os.environ["CODESIGN_RESULTS"] = str(root / "results")  # the runs' records: not results/
    print(f"faults: {' '.join(overrides)}; store {uri}", flush=True)
    start = time.monotonic()
    alone_dir = root / "alone"
    subprocess.run([sys.executable, "-m", "codesign", *overrides, f"tracking.uri={uri}",
                    f"hydra.run.dir={alone_dir}"], cwd=REPO_ROOT, check=True,
                   capture_output=True)
    (run_file,) = alone_dir.glob("runs/*/run.json")
    alone = fingerprint(uri, json.loads(run_file.read_text())["run_id"], root / "fp-alone")
    print(f"left alone: {len(alone['records'])} evaluations, {time.monotonic() - start:.0f} s",
          flush=True)
    totals = {"kills": 0, "reached": 0, "lost": 0, "recomputed": 0, "duplicated": 0,
              "chains_equal": 0}
    chosen = range(len(CHAINS)) if args.chains is None else args.chains
    for i in chosen:
        kills = CHAINS[i]
        began = time.monotonic()
        chain = run_chain(overrides, uri, kills, root / f"chain-{i}")
        fp = fingerprint(uri, chain.run_id, root / f"fp-{i}")
        equal = {key: fp[key] == alone[key] for key in COMPARED}
        row = {"chain": i, "kills": chain.kills, "lost": chain.lost,
               "recomputed": chain.recomputed, "duplicated": duplicated(fp),
               "evaluated": chain.evaluated, "equal": equal,
               "seconds": round(time.monotonic() - began, 1)}
        reached = sum(hit for _, hit in chain.kills)
        totals["kills"] += len(chain.kills)
        totals["reached"] += reached
        for key in ("lost", "recomputed", "duplicated"):
            totals[key] += row[key]
        totals["chains_equal"] += all(equal.values())
        print(f"chain {i}: {reached}/{len(chain.kills)} kills reached "
              f"({', '.join(s + ('' if hit else ' (not reached)') for s, hit in chain.kills)}); "
              f"lost {row['lost']}, recomputed {row['recomputed']}, duplicated "
              f"{row['duplicated']}; evaluated per process {chain.evaluated}; equal to the run "
              f"left alone: {all(equal.values())} {equal}; {row['seconds']:.0f} s", flush=True)
        if args.out:
            with open(args.out, "a") as f:
                f.write(json.dumps(row) + "\n")
    print(f"total: {totals['reached']}/{totals['kills']} kill points reached, "
          f"{totals['lost']} lost, {totals['recomputed']} recomputed, "
          f"{totals['duplicated']} duplicated; {totals['chains_equal']}/{len(chosen)} chains "
          f"equal to the run left alone; {time.monotonic() - start:.0f} s in all")


if __name__ == "__main__":
    main()
