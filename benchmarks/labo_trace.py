"""Trace LABO on Hartmann-6 in 185-d: why the tuned LABO of before stalled.

Per proposal (batch 2), one JSON line: evaluations so far, best so far, the drift of the
told designs' latents across that iteration's training phase (mean absolute change in
units of their spread), the share of proposal latents at the latent cube's faces, the
proposals' distance to the nearest told design (in theta), the seconds of the ask and
the two scores. Summarized in docs/optimizers.md ("Why the tuned LABO stalled").

Examples::

    python benchmarks/labo_trace.py --variant before --budget 82 > before.jsonl
    python benchmarks/labo_trace.py --variant default --budget 92 > default.jsonl
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np
import torch

from codesign.optim import make_optimizer
from codesign.optim.synthetic import make_problem

#: ``before``: the tuned LABO the app shipped before (q-UCB on the whole latent cube, no
#: warm start); ``default``: today's defaults (qLogNEI in a latent trust region).
VARIANTS = {
    "before": {"acquisition": "qucb", "trust_region": False, "warm_start": False},
    "default": {},
}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--variant", choices=sorted(VARIANTS), default="default")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--budget", type=int, default=100, help="evaluations (>= 12)")
    args = parser.parse_args(argv)
    if args.budget < 12:
        parser.error(f"--budget must be >= 12, got {args.budget}")
    torch.set_num_threads(1)
    problem = make_problem("hartmann6")
    opt = make_optimizer("labo", 185, args.seed, **VARIANTS[args.variant])
    best = -np.inf
    while len(opt.history) < args.budget:
        before = opt.space.encode(opt.history.X) if len(opt.history) else None
        start = time.perf_counter()
        X = opt.ask(2)
        row: dict[str, float | list[float]] = {"n": len(opt.history)}
        if opt.gp is not None and before is not None and not opt.in_initial_design:
            after = opt.space.encode(opt.history.X)
            row["drift"] = float(np.abs(after - before).mean() / max(after.std(0).mean(), 1e-9))
            Z = opt.space.encode(X)
            row["face"] = float(((Z < 0.01) | (Z > 0.99)).mean())
            gaps = np.linalg.norm(X[:, None] - opt.history.X[None], axis=-1).min(1)
            row["nearest"] = float(gaps.mean())
            row["secs"] = time.perf_counter() - start
        y = problem(X)
        opt.tell(X, y, problem.labels(X))
        best = max(best, float(y.max()))
        row["best"], row["y"] = best, y.tolist()
        print(json.dumps(row), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
