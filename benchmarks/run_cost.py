"""CPU core-hours of finished runs that recorded only wall seconds, estimated from a sample.

A record made before designs carried their CPU seconds (``Record.cpu_seconds``) has only
the wall seconds of each design, which grow with whatever else the machine ran. For each
record this draws ``--designs`` of its simulated designs (seeded), evaluates them again on
its training tasks under its own protocol, serially, measuring each trial's CPU time, and
scales the run's recorded wall seconds by the sample's CPU-to-wall ratio (a ratio
estimator: the load on the machine while the run ran is what the ratio removes). Where
``--also`` names another protocol, the sample is evaluated under it as well and the
per-design CPU ratio of the two protocols on the same designs is printed.

Examples::

    python benchmarks/run_cost.py results/table1/d0323e7b323e4b3e80a6a44f4b76b396
    python benchmarks/run_cost.py results/table1/<id> results/table1/<id> --designs 6 --also rapid
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from omegaconf import OmegaConf

from codesign.app.config import build_protocol, build_taskset
from codesign.results.record import read
from codesign.sim import Evaluator, get_protocol


def sample_cost(folder: Path, designs: int, also: str | None, seed: int) -> dict[str, float]:
    """The record's sampled costs: its wall and CPU seconds per design over the sample,
    their ratio, the estimated CPU core-hours of all its evaluations, and with ``also``
    the sample's CPU seconds per design under that protocol."""
    record = read(folder)
    cfg = OmegaConf.create(record.meta["config"])
    timed = [r for r in record.records if r.score is not None and r.seconds is not None]
    if not timed:
        raise SystemExit(f"run_cost: {folder} has no timed, simulated design")
    rng = np.random.default_rng(seed)
    picked = [timed[i] for i in sorted(rng.choice(len(timed), min(designs, len(timed)),
                                                  replace=False))]
    ts = build_taskset(cfg)
    thetas = [np.array(r.theta) for r in picked]
    protocols = [build_protocol(cfg)] + ([get_protocol(also)] if also else [])
    cpu = []
    for protocol in protocols:
        with Evaluator(ts.train, protocol, "serial", seed=cfg.seed, fingers=cfg.fingers) as run:
            cpu.append(sum(e.cpu_seconds for e in run(thetas, ts.train)))
    wall = sum(r.seconds for r in picked)
    every_wall = sum(r.seconds for r in record.records if r.seconds is not None)
    out = {"sampled": len(picked), "wall_per_design": wall / len(picked),
           "cpu_per_design": cpu[0] / len(picked), "ratio": cpu[0] / wall,
           "estimated_core_hours": every_wall * cpu[0] / wall / 3600,
           "wall_core_hours": every_wall / 3600}
    if also:
        out["also_cpu_per_design"] = cpu[1] / len(picked)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("records", nargs="+", type=Path, help="finished record folders")
    parser.add_argument("--designs", type=int, default=6, help="designs sampled per record")
    parser.add_argument("--also", default=None, help="another protocol to time the sample under")
    parser.add_argument("--seed", type=int, default=0, help="the sample's seed")
    args = parser.parse_args(argv)
    also = f" | CPU s/design under {args.also} | {args.also} / own" if args.also else ""
    print(f"| record | run | protocol | designs | wall s/design (recorded) | CPU s/design "
          f"(now) | CPU / wall | wall core-hours | estimated CPU core-hours{also} |")
    print("|" + " --- |" * (9 + 2 * bool(args.also)))
    for folder in args.records:
        record = read(folder)
        c = sample_cost(folder, args.designs, args.also, args.seed)
        row = (f"| {folder.name[:8]} | {record.meta['name']} | "
               f"{record.meta['tags']['protocol']} | {c['sampled']} | "
               f"{c['wall_per_design']:.1f} | {c['cpu_per_design']:.1f} | {c['ratio']:.2f} | "
               f"{c['wall_core_hours']:.2f} | {c['estimated_core_hours']:.2f} |")
        if args.also:
            row += (f" {c['also_cpu_per_design']:.1f} | "
                    f"{c['also_cpu_per_design'] / c['cpu_per_design']:.2f} |")
        print(row, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
