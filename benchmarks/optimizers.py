"""Benchmark the optimizers on the synthetic problems embedded in 185 dimensions.

Prints (and with ``--out`` writes as markdown):

1. per problem and method, the median and interquartile range over seeds of the best
   score found within each budget;
2. the seconds one iteration costs with 200 told designs, split into LABO's training
   (``prepare``), the GP fit and the acquisition, for BO and LABO at the paper's settings
   and at LABO's fast preset (pretraining is a one-off and timed apart);
3. what Lightning adds per training step to a bare torch loop on the same networks.

Examples::

    python benchmarks/optimizers.py --seeds 2 --budgets 20 40 --methods uniform bo
    python benchmarks/optimizers.py --out docs/optimizers_benchmark.md
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch

from codesign.optim import make_optimizer
from codesign.optim.synthetic import PROBLEMS, make_problem, run

DIM = 185
#: Benchmark name -> (method, options). The GP methods use cheap acquisition settings
#: (LABO's fast preset: 4 restarts, 256 raw samples) so that runs take minutes. The
#: ``labo-fast`` variant keeps the paper's loss and kernel; ``labo-tuned`` adds the two
#: changes that make LABO work here (KL weight 1e-4, BoTorch's current kernel).
VARIANTS: dict[str, tuple[str, dict[str, Any]]] = {
    "uniform": ("uniform", {}),
    "cmaes": ("cmaes", {}),
    "bo": ("bo", {"num_restarts": 4, "raw_samples": 256}),
    "bo-default": ("bo", {"kernel": "default", "num_restarts": 2, "raw_samples": 64}),
    "labo-fast": ("labo", {"preset": "fast"}),
    "labo-tuned": ("labo", {"preset": "fast", "kl_weight": 1e-4, "kernel": "default"}),
}
#: Settings timed per iteration: (label, method, options). LABO's pretraining is cut to
#: 200 steps here: it runs once, before the first iteration (see the Lightning table).
TIMED: list[tuple[str, str, dict[str, Any]]] = [
    ("bo (paper: 10 restarts, 1024 raw)", "bo", {}),
    ("bo, kernel=default (paper acq.)", "bo", {"kernel": "default"}),
    (
        "labo (paper: 2,000 steps, 10 restarts, 1024 raw)",
        "labo",
        {"pretrain_steps": 200, "cache": False},
    ),
    (
        "labo (fast preset: 200 steps, 4 restarts, 256 raw)",
        "labo",
        {"preset": "fast", "pretrain_steps": 200, "cache": False},
    ),
]


def best_at_budgets(
    variant: str, problem_name: str, seed: int, budgets: Sequence[int], batch: int
) -> list[float]:
    """Best score within each budget of one run (one run serves all budgets)."""
    method, options = VARIANTS[variant]
    problem = make_problem(problem_name, DIM)
    optimizer = make_optimizer(method, DIM, seed, **options)
    scores = run(optimizer, problem, max(budgets), batch)
    return [float(scores[:b].max()) for b in budgets]


def quality_table(
    variants: Sequence[str],
    problems: Sequence[str],
    seeds: int,
    budgets: Sequence[int],
    batch: int,
) -> str:
    """Markdown table of median [IQR] best scores over seeds."""
    header = "| problem (optimum) | method | " + " | ".join(f"best @ {b}" for b in budgets)
    lines = [header + " | seconds/run |", "|" + "---|" * (len(budgets) + 3)]
    print("\n".join(lines), flush=True)
    for problem_name in problems:
        optimum = make_problem(problem_name, DIM).optimum
        for variant in variants:
            start = time.perf_counter()
            best = np.array(
                [best_at_budgets(variant, problem_name, s, budgets, batch) for s in range(seeds)]
            )
            elapsed = (time.perf_counter() - start) / seeds
            cells = [
                f"{np.median(col):.3f} [{np.quantile(col, 0.25):.3f}, {np.quantile(col, 0.75):.3f}]"
                for col in best.T
            ]
            line = f"| {problem_name} ({optimum:.3f}) | {variant} | " + " | ".join(cells)
            lines.append(line + f" | {elapsed:.0f} |")
            print(lines[-1], flush=True)
    return "\n".join(lines)


def iteration_table(n_told: int = 200, q: int = 2) -> str:
    """Markdown table of the seconds one ``ask(q)`` takes with ``n_told`` told designs."""
    problem = make_problem("hartmann6", DIM)
    X = np.random.default_rng(0).random((n_told, DIM))
    lines = [
        f"| setting ({n_told} told, q = {q}) | training | GP fit | acquisition | total |",
        "|---|---|---|---|---|",
    ]
    print("\n".join(lines), flush=True)
    for label, method, options in TIMED:
        optimizer = make_optimizer(method, DIM, 0, **options)
        optimizer.tell(X, problem(X), problem.labels(X))
        optimizer.ask(q)
        t = optimizer.last_timings
        lines.append(
            f"| {label} | {t['prepare']:.2f} | {t['fit']:.2f} | {t['acquisition']:.2f} | "
            f"{sum(t.values()):.2f} |"
        )
        print(lines[-1], flush=True)
    return "\n".join(lines)


def lightning_overhead(steps: int = 2000, rounds: int = 3) -> str:
    """Markdown table: steps/s of the paper's VAE in a bare torch loop and in ``train``.

    Both loops run the same ``RepresentationModel.losses`` and fused Adam on the same
    pretraining data; rounds alternate to share the machine's load fairly.
    """
    from codesign.optim.vae import RepresentationModel, Source, train

    data = torch.rand(10_000, DIM, generator=torch.Generator().manual_seed(0))

    def bare() -> float:
        model = RepresentationModel(DIM, 32, lr=1e-4, kl_weight=1.0)
        model.train()
        idx = torch.randint(len(data), (steps, 32), generator=torch.Generator().manual_seed(0))
        start = time.perf_counter()
        for i in range(steps):
            loss = model.losses(data[idx[i]])["loss"]
            model.adam.zero_grad()
            loss.backward()
            model.adam.step()
        return time.perf_counter() - start

    def lightning() -> float:
        model = RepresentationModel(DIM, 32, lr=1e-4, kl_weight=1.0)
        start = time.perf_counter()
        train(model, [Source("pre", data)], steps, 32, seed=0)
        return time.perf_counter() - start

    times: dict[str, list[float]] = {"bare torch loop": [], "Lightning (train)": []}
    for _ in range(rounds):
        times["bare torch loop"].append(bare())
        times["Lightning (train)"].append(lightning())
    base = np.array(times["bare torch loop"])
    lines = ["| loop | steps/s (median) | added ms/step (median over rounds) |", "|---|---|---|"]
    print("\n".join(lines), flush=True)
    for name, values in times.items():
        t = np.array(values)
        added = np.median(t - base) / steps * 1e3
        lines.append(f"| {name} | {steps / np.median(t):.0f} | {added:+.3f} |")
        print(lines[-1], flush=True)
    per_step = np.median(times["Lightning (train)"]) / steps
    lines.append(
        f"\nAt this rate the paper's 100,000 pretraining steps take {100_000 * per_step / 60:.1f}"
        f" min and its 2,000 steps per iteration {2_000 * per_step:.1f} s."
    )
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--budgets", type=int, nargs="+", default=[50, 100, 200])
    parser.add_argument(
        "--methods",
        nargs="+",
        default=list(VARIANTS),
        choices=list(VARIANTS),
        help="variants (see VARIANTS)",
    )
    parser.add_argument("--problems", nargs="+", default=list(PROBLEMS), choices=list(PROBLEMS))
    parser.add_argument("--batch", type=int, default=2, help="designs per ask (paper: 2)")
    parser.add_argument("--skip-timing", action="store_true", help="no per-iteration table")
    parser.add_argument("--skip-overhead", action="store_true", help="no Lightning table")
    parser.add_argument("--out", help="write the tables to this markdown file")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)

    sections = [
        f"## Best score (median [IQR] over {args.seeds} seeds, batch {args.batch}, "
        f"dim {DIM})\n\n"
        + quality_table(args.methods, args.problems, args.seeds, args.budgets, args.batch)
    ]
    if not args.skip_timing:
        sections.append("## Seconds per iteration\n\n" + iteration_table())
    if not args.skip_overhead:
        sections.append("## Lightning overhead per training step\n\n" + lightning_overhead())
    if args.out:
        given = sys.argv[1:] if argv is None else list(argv)
        command = " ".join(["python benchmarks/optimizers.py", *given])
        with open(args.out, "w") as f:
            f.write(f"# Optimizer benchmark\n\n`{command}`\n\n" + "\n\n".join(sections) + "\n")


if __name__ == "__main__":
    main()
