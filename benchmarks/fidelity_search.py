"""Searching at a cheap fidelity against searching at the reference one, paired by seed.

For every finished record of ``--method`` at ``--budget`` under the folders given (by
default Table 1's and the fidelity experiment's), per setup (its protocol label) and
seed: the best design's success on the novel objects, its training success under the
reference protocol (``--reference``: taken from the record where the run searched or
re-scored under it, else evaluated here on the record's training tasks), and the run's
core-hours (CPU seconds where every design measured them, else wall seconds, marked).
Then each setup against the reference setup (searched under ``--reference`` throughout),
paired by seed: the mean difference in novel success with a 95% t interval, and the ratio
of mean core-hours where both sides measured CPU time (wall seconds grow with the load the
machine had, so a ratio of them says little; ``benchmarks/run_cost.py`` estimates such a
run's CPU time).

Example::

    python benchmarks/fidelity_search.py results/table1 results/fidelity
"""

from __future__ import annotations

import argparse
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np
from omegaconf import OmegaConf
from scipy import stats

from codesign.app.config import build_taskset
from codesign.app.ledger import select
from codesign.results.record import RunRecord, find
from codesign.sim import Evaluator, get_protocol


def reference_success(record: RunRecord, reference: str) -> float:
    """The training success of the record's best design under ``reference``."""
    final, params = record.meta["final"], record.meta["params"]
    if params["protocol"]["name"] == reference and not params["protocol"]["overrides"]:
        return float(final["train_success"])
    if final.get("rescore_protocol") == reference:
        return float(final["train_success"])
    cfg = OmegaConf.create(record.meta["config"])
    ts = build_taskset(cfg)
    chosen = select(record.records, params.get("best_by", "score"))
    with Evaluator(ts.train, get_protocol(reference), "serial", seed=cfg.seed,
                   fingers=cfg.fingers) as run:
        (ev,) = run([np.array(chosen.theta)], ts.train)
    return float(np.mean(ev.successes))


def core_hours(record: RunRecord) -> tuple[float, str]:
    """The run's core-hours of evaluations (re-scores included) and their measure."""
    cpu = [r.total_cpu_seconds for r in record.records]
    if all(c is not None for c in cpu):
        return sum(cpu) / 3600, "CPU"
    return sum(r.seconds or 0.0 for r in record.records) / 3600, "wall"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("folders", nargs="*", type=Path,
                        default=[Path("results/table1"), Path("results/fidelity")])
    parser.add_argument("--method", default="turbo", help="the method label compared")
    parser.add_argument("--budget", type=int, default=200)
    parser.add_argument("--reference", default="fast", help="the reference protocol")
    args = parser.parse_args(argv)
    rows: dict[str, dict[int, tuple[float, float, float, str]]] = defaultdict(dict)
    for folder in args.folders:
        for record in find(folder):
            meta = record.meta
            if not record.finished or meta["params"]["method"]["label"] != args.method or \
                    meta["params"]["budget"] != args.budget or meta["params"]["fingers"]:
                continue
            hours, measure = core_hours(record)
            rows[meta["tags"]["protocol"]][int(meta["params"]["seed"])] = (
                float(meta["final"]["test_success"]["overall"]),
                reference_success(record, args.reference), hours, measure)
    print(f"| setup | seed | novel success | training success under {args.reference} | "
          "core-hours |")
    print("|" + " --- |" * 5)
    for setup, by_seed in sorted(rows.items()):
        for seed, (novel, train, hours, measure) in sorted(by_seed.items()):
            print(f"| {setup} | {seed} | {novel:.2f} | {train:.2f} | {hours:.2f} ({measure}) |")
    base = rows.get(args.reference, {})
    print(f"\n| setup | seeds paired with {args.reference} | novel success, mean | "
          f"difference (95% t interval) | core-hours, mean | ratio to {args.reference}'s |")
    print("|" + " --- |" * 6)
    for setup, by_seed in sorted(rows.items()):
        seeds = sorted(set(by_seed) & set(base))
        if setup == args.reference or not seeds:
            continue
        diff = np.array([by_seed[s][0] - base[s][0] for s in seeds])
        interval = "[one seed]"
        if len(seeds) > 1:
            half = stats.t.ppf(0.975, len(seeds) - 1) * diff.std(ddof=1) / np.sqrt(len(seeds))
            interval = f"[{diff.mean() - half:+.2f}, {diff.mean() + half:+.2f}]"
        mine = np.mean([by_seed[s][2] for s in seeds])
        theirs = np.mean([base[s][2] for s in seeds])
        both_cpu = all(by_seed[s][3] == base[s][3] == "CPU" for s in seeds)
        ratio = f"{mine / theirs:.2f}" if both_cpu else "- (wall time on a side)"
        print(f"| {setup} | {', '.join(map(str, seeds))} | "
              f"{np.mean([by_seed[s][0] for s in seeds]):.2f} | {diff.mean():+.2f} "
              f"{interval} | {mine:.2f} | {ratio} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
