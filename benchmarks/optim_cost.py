"""Seconds one optimizer iteration costs: LABO's training, the GP fit, the acquisition.

Each timed method is told ``--told`` designs of Hartmann-6 embedded in 185 dimensions
(uniform random, with their labels), then asked ``--q`` designs ``--repeats`` times, each
ask followed by a tell of what it proposed (so warm starts and retraining work as in a
run). Prints, per method, the median seconds of ``prepare`` (LABO's network training),
``fit`` (encoding and GP fit) and ``acquisition`` (and decoding), on ``--threads``
torch threads (default 1; the app leaves torch its default, one thread per core, and its
process workers are idle while the optimizer is asked).

Examples::

    python benchmarks/optim_cost.py
    python benchmarks/optim_cost.py --methods bo bo_paper --told 200 --repeats 3
    python benchmarks/optim_cost.py --methods bo --threads 2
    python benchmarks/optim_cost.py --methods labo "labo:surrogate=raw" --told 200
"""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any

import numpy as np
import torch

from codesign.optim import make_optimizer
from codesign.optim.synthetic import make_problem

try:
    from benchmarks.optimizers import resolve_method
except ImportError:  # run as a script: benchmarks/ itself is on the path
    from optimizers import resolve_method  # type: ignore[no-redef]

DIM = 185


def time_method(spec: str, told: int, q: int, repeats: int, seed: int) -> dict[str, Any]:
    """Time ``repeats`` asks of ``q`` designs after ``told`` uniform designs; ``spec`` is a
    method config name, optionally with ``:key=value,...`` options (as in
    ``benchmarks/optimizers.py``).

    Returns:
        Median seconds per phase (``prepare``, ``fit``, ``acquisition``, ``total``) and
        the one-off seconds of the first ask (LABO's pretraining included).
    """
    method, options = resolve_method(spec)
    if method == "labo":
        options = {**options, "cache": False}
    problem = make_problem("hartmann6", DIM)
    opt = make_optimizer(method, DIM, seed, **options)
    X = np.random.default_rng(seed).random((told, DIM))
    opt.tell(X, problem(X), problem.labels(X))
    rows, first = [], 0.0
    for i in range(repeats + 1):
        start = time.perf_counter()
        Xq = opt.ask(q)
        seconds = time.perf_counter() - start
        opt.tell(Xq, problem(Xq), problem.labels(Xq))
        if i == 0:
            first = seconds  # one-off work (pretraining) lands in the first ask
            continue
        timings = dict(getattr(opt, "last_timings", {}))
        timings["total"] = seconds
        rows.append(timings)
    keys = ("prepare", "fit", "acquisition", "total")
    return {"first": first, **{k: float(np.median([r.get(k, 0.0) for r in rows])) for k in keys}}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--methods", nargs="+", default=["bo", "turbo", "labo"],
                        metavar="SPEC", help="method configs, e.g. bo or labo:surrogate=raw")
    parser.add_argument("--told", type=int, default=200, help="designs told before timing")
    parser.add_argument("--q", type=int, default=2, help="designs per ask")
    parser.add_argument("--repeats", type=int, default=3, help="timed asks per method")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threads", type=int, default=1, help="torch threads")
    args = parser.parse_args(argv)
    if args.told < 2 or args.q < 1 or args.repeats < 1 or args.threads < 1:
        parser.error("--told must be >= 2, --q, --repeats and --threads >= 1")
    torch.set_num_threads(args.threads)
    print(f"d={DIM}, {args.told} told designs, q={args.q}, median of {args.repeats} asks, "
          f"torch threads {torch.get_num_threads()}")
    print("| method | prepare s | fit s | acquisition s | total s | first ask s |")
    print("| --- | --- | --- | --- | --- | --- |")
    for name in args.methods:
        t = time_method(name, args.told, args.q, args.repeats, args.seed)
        print(f"| {name} | {t['prepare']:.2f} | {t['fit']:.2f} | {t['acquisition']:.2f} | "
              f"{t['total']:.2f} | {t['first']:.2f} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
