"""Calibration report: do good hands exist, and do random ones mostly fail?

    python -m codesign.sim.calibrate --taskset quick --protocol paper --designs 50 \
        --workers 2 --out docs/calibration.md

Evaluates the reference design and ``--designs`` uniform random feasible
designs (rejection-sampled from a fixed seed) on the task set's training
tasks, and reports per grasp type the reference's success and the random
designs' mean success, spread and share with any success. The targets
(issue "The grasp world"): the reference succeeds on at least half of the
tasks of each grasp type; random designs succeed on at most 25% of tasks on
average, and on more than 0%.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import asdict

import numpy as np

from codesign.design import DIM, GRASP_TYPES, decode, reference_theta
from codesign.sim.evaluator import Evaluation, evaluate
from codesign.sim.protocol import get_protocol
from codesign.sim.tasksets import load_taskset


def random_feasible_thetas(n: int, seed: int) -> np.ndarray:
    """n uniform random designs that pass the rejection rule, shape (n, 185)."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        theta = rng.random(DIM)
        if decode(theta).rejection is None:
            out.append(theta)
    return np.stack(out)


def _row(label: str, values: dict[str, str]) -> str:
    return f"| {label} | " + " | ".join(values[g] for g in (*GRASP_TYPES, "overall")) + " |"


def report(reference: Evaluation, randoms: list[Evaluation]) -> tuple[str, bool]:
    """The markdown tables and whether both targets hold."""
    ref = reference.success_by_type()
    rates = {g: np.array([e.success_rate(None if g == "overall" else g) for e in randoms])
             for g in (*GRASP_TYPES, "overall")}
    lines = [
        "| design | " + " | ".join((*GRASP_TYPES, "overall")) + " |",
        "| --- | --- | --- | --- | --- |",
        _row("reference", {g: f"{ref[g]:.2f}" for g in ref}),
        _row(f"random, mean of {len(randoms)}",
             {g: f"{r.mean():.3f} (sd {r.std():.3f})" for g, r in rates.items()}),
        _row("random, best", {g: f"{r.max():.2f}" for g, r in rates.items()}),
        _row("random, share with any success",
             {g: f"{(r > 0).mean():.2f}" for g, r in rates.items()}),
    ]
    ref_ok = all(ref[g] >= 0.5 for g in GRASP_TYPES)
    mean = rates["overall"].mean()
    random_ok = 0 < mean <= 0.25
    lines += ["", f"- reference >= 0.5 on every grasp type: {'yes' if ref_ok else 'NO'}",
              f"- random mean success in (0, 0.25]: {'yes' if random_ok else 'NO'} ({mean:.3f})"]
    return "\n".join(lines), ref_ok and random_ok


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m codesign.sim.calibrate",
                                     description=__doc__.split("\n")[0])
    parser.add_argument("--taskset", default="quick")
    parser.add_argument("--protocol", default="paper")
    parser.add_argument("--designs", type=int, default=50)
    parser.add_argument("--seed", type=int, default=0, help="seed of the random designs")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", help="write the report (markdown) here")
    args = parser.parse_args(argv)

    taskset = load_taskset(args.taskset)
    protocol = get_protocol(args.protocol)
    start = time.perf_counter()
    executor = "process" if args.workers > 1 else "serial"
    thetas = np.vstack([reference_theta()[None], random_feasible_thetas(args.designs, args.seed)])
    evals = evaluate(list(thetas), taskset.train, protocol, workers=args.workers, executor=executor)
    elapsed = time.perf_counter() - start
    table, ok = report(evals[0], evals[1:])
    world = {t.grasp_type: asdict(t.grasp) for t in taskset.train}
    text = (
        f"# Calibration: task set `{args.taskset}`, protocol `{args.protocol}`\n\n"
        f"Command: `python -m codesign.sim.calibrate --taskset {args.taskset} --protocol "
        f"{args.protocol} --designs {args.designs} --seed {args.seed} --workers {args.workers}`\n\n"
        f"Training tasks: {len(taskset.train)} "
        "("
        f"{', '.join(f'{sum(t.grasp_type == g for t in taskset.train)} {g}' for g in GRASP_TYPES)}"
        "); "
        f"{len(evals) * len(taskset.train)} trials in {elapsed:.0f} s "
        f"on {args.workers} worker(s).\n\n"
        f"World: `{world}`\n\n{table}\n"
    )
    print(text)
    if args.out:
        with open(args.out, "w") as f:
            f.write(text)
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
