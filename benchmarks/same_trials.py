"""Do two versions of the code give the same trials? Record a fixed sample, compare records.

    # with each version's code first on PYTHONPATH, each with its own object cache:
    CODESIGN_CACHE=/tmp/a PYTHONPATH=/path/to/old/src python benchmarks/same_trials.py \
        run /tmp/old.json
    CODESIGN_CACHE=/tmp/b PYTHONPATH=src python benchmarks/same_trials.py run /tmp/new.json
    python benchmarks/same_trials.py compare /tmp/old.json /tmp/new.json

``run`` evaluates the reference and ``--designs - 1`` other designs (alternately uniform
random feasible and near-threshold: the reference moved part of the way to a random
point) on every ``quick`` training task under ``fast`` (seed 0), ``paper`` (seed 0) and
``rapid`` (seed 1), in one process, and writes every trial's record. It uses only the
public API (``evaluate``, ``load_taskset``), so it runs on older versions too.
``compare`` says, per run, how many records (task, reward, success, failure, steps) and
scores are identical, and shows the first differences; it exits 1 on any difference.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from codesign.design import DIM, decode, reference_theta
from codesign.sim import evaluate, load_taskset

RUNS = (("fast", 0), ("paper", 0), ("rapid", 1))


def sample_designs(n: int, seed: int = 0) -> np.ndarray:
    """The reference, then alternately random feasible and near-threshold designs, (n, 185)."""
    rng = np.random.default_rng(seed)
    ref = reference_theta()
    out = [ref]
    while len(out) < n:
        if len(out) % 2 == 1:
            theta = rng.random(DIM)
        else:
            theta = np.clip(ref + rng.uniform(0.05, 0.5) * (rng.random(DIM) - ref), 0, 1)
        if decode(theta).rejection is None:
            out.append(theta)
    return np.stack(out)


def run(out: Path, n_designs: int) -> None:
    thetas = sample_designs(n_designs)
    tasks = load_taskset("quick").train
    result = {}
    for proto, seed in RUNS:
        start = time.perf_counter()
        evals = evaluate(list(thetas), tasks, proto, seed=seed)
        result[f"{proto}{seed}"] = {
            "seconds": time.perf_counter() - start,
            "scores": [e.score for e in evals],
            "trials": [[t.task, t.reward, t.success, t.failure, t.steps]
                       for e in evals for t in e.trials],
        }
        print(f"{proto} (seed {seed}): {result[f'{proto}{seed}']['seconds']:.0f} s", flush=True)
        out.write_text(json.dumps(result))


def compare(a_path: Path, b_path: Path) -> bool:
    a, b = json.loads(a_path.read_text()), json.loads(b_path.read_text())
    total = same = 0
    for name in a:
        ta, tb = a[name]["trials"], b[name]["trials"]
        diffs = [(x, y) for x, y in zip(ta, tb, strict=True) if x != y]
        total, same = total + len(ta), same + len(ta) - len(diffs)
        print(f"{name}: {len(ta)} trials, {sum(t[2] for t in ta)} successes, "
              f"{sum(t[4] for t in ta)} steps; identical records {len(ta) - len(diffs)}/"
              f"{len(ta)}; scores identical: {a[name]['scores'] == b[name]['scores']}")
        for x, y in diffs[:5]:
            print(f"  differs: {x}\n       vs: {y}")
    print(f"all runs: {same}/{total} identical records")
    return same == total and all(a[k]["scores"] == b[k]["scores"] for k in a)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    run_cmd = sub.add_parser("run", help="record the sample's trials")
    run_cmd.add_argument("out", type=Path)
    run_cmd.add_argument("--designs", type=int, default=9)
    cmp_cmd = sub.add_parser("compare", help="compare two recordings")
    cmp_cmd.add_argument("a", type=Path)
    cmp_cmd.add_argument("b", type=Path)
    args = parser.parse_args()
    if args.command == "run":
        run(args.out, args.designs)
        return 0
    return 0 if compare(args.a, args.b) else 1


if __name__ == "__main__":
    raise SystemExit(main())
