"""Does the fast protocol decide trials as the paper protocol does?

    .venv/bin/python benchmarks/fidelity.py --designs 100 --workers 2 --out docs/fidelity.md

``--paper-cache FILE`` keeps the two paper runs (the expensive part) in a JSON
file and reuses them when the sample is the same, to compare fast variants
(``--fast field=value ...``) against one set of paper outcomes.

A fixed sample of designs (the reference, uniform random feasible designs, and
near-threshold designs interpolated between the reference and random ones),
each tried on ``--tasks-per-design`` training tasks of the ``quick`` set
(rotating through grasp types and objects). Every trial runs three times: paper protocol with
perturbation seeds 0 and 1, and fast protocol with seed 0. The table gives the
share of trials whose success agrees between paper(0) and fast(0), next to the
share that agrees between paper(0) and paper(1) -- the noise floor -- and where
the fast protocol's simulated steps go (per grasp type and outcome), with the
speed-up its successful trials alone allow.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np

from codesign.design import DIM, GRASP_TYPES, decode, reference_theta
from codesign.sim.calibrate import random_feasible_thetas
from codesign.sim.evaluator import TrialJob, run_jobs
from codesign.sim.protocol import get_protocol
from codesign.sim.tasksets import load_taskset


def sample_designs(n: int, seed: int) -> tuple[list[np.ndarray], list[str]]:
    """The reference, then alternately random and near-threshold designs."""
    rng = np.random.default_rng(seed)
    ref = reference_theta()
    thetas, kinds = [ref], ["reference"]
    randoms = random_feasible_thetas(n, seed)
    for i in range(n - 1):
        if i % 2 == 0:
            thetas.append(randoms[i])
            kinds.append("random")
            continue
        while True:
            alpha = rng.uniform(0.05, 0.5)
            theta = np.clip(ref + alpha * (rng.random(DIM) - ref), 0, 1)
            if decode(theta).rejection is None:
                break
        thetas.append(theta)
        kinds.append("near-threshold")
    return thetas, kinds


def _override(item: str) -> tuple[str, object]:
    """``field=value`` parsed with the type of the fast protocol's field."""
    key, value = item.split("=", 1)
    kind = type(getattr(get_protocol("fast"), key))
    return key, value.lower() in ("1", "true", "yes") if kind is bool else kind(value)


def steps_table(grasp: np.ndarray, success: np.ndarray, paper_steps: np.ndarray,
                fast_steps: np.ndarray) -> list[str]:
    """Markdown lines: mean fast steps per grasp type and outcome, and the successes' ceiling.

    Args:
        grasp: grasp type per trial, shape (n,); success: the fast outcome, shape (n,).
        paper_steps, fast_steps: simulated steps per trial under each protocol, shape (n,).
    """
    lines = ["| trials (fast outcome) | n | fast steps per trial | share of all fast steps |",
             "| --- | --- | --- | --- |"]
    for g in GRASP_TYPES:
        for outcome, label in ((True, "success"), (False, "failure")):
            mask = (grasp == g) & (success == outcome)
            if mask.any():
                lines.append(f"| {g} {label} | {mask.sum()} | {fast_steps[mask].mean():.0f} | "
                             f"{fast_steps[mask].sum() / fast_steps.sum():.0%} |")
    held = fast_steps[success].sum()
    if held:
        lines += ["", "Were every failing trial free, the successful trials alone would cap the "
                      f"fast protocol at {paper_steps.sum() / held:.2f}x fewer steps than the "
                      "paper's."]
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--designs", type=int, default=100)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--tasks-per-design", type=int, default=3, choices=(1, 2, 3),
                        help="grasp types each design is tried on (rotating through them)")
    parser.add_argument("--fast", nargs="*", default=[], metavar="FIELD=VALUE",
                        help="overrides of the fast protocol to validate, "
                             "e.g. solver_iterations=100")
    parser.add_argument("--paper-cache", metavar="FILE",
                        help="JSON file to keep the paper runs in and reuse them from")
    parser.add_argument("--out")
    args = parser.parse_args()
    fast = get_protocol("fast", **dict(_override(item) for item in args.fast))
    tasks = load_taskset("quick").train
    by_type = {g: [t for t in tasks if t.grasp_type == g] for g in GRASP_TYPES}
    thetas, kinds = sample_designs(args.designs, args.seed)
    pairs = []
    for i, (theta, kind) in enumerate(zip(thetas, kinds, strict=True)):
        for j in range(args.tasks_per_design):
            grasp = GRASP_TYPES[(i + j) % len(GRASP_TYPES)]
            pairs.append((theta, kind, by_type[grasp][i % len(by_type[grasp])]))
    outcomes, seconds, steps = {}, {}, {}
    executor = "process" if args.workers > 1 else "serial"
    paper = get_protocol("paper")
    sample = {"designs": args.designs, "seed": args.seed, "tasks_per_design": args.tasks_per_design}
    cached = {}
    if args.paper_cache and os.path.exists(args.paper_cache):
        with open(args.paper_cache) as f:
            cached = json.load(f)
        if cached.get("sample") != sample:
            cached = {}
    for label, proto, seed in (("paper0", paper, 0), ("paper1", paper, 1), ("fast0", fast, 0)):
        if label in cached:
            run = cached[label]
        else:
            jobs = [TrialJob(theta, None, task, proto, seed) for theta, _, task in pairs]
            start = time.perf_counter()
            records = run_jobs(jobs, executor, args.workers)
            run = {"success": [r.success for r in records], "steps": [r.steps for r in records],
                   "seconds": time.perf_counter() - start}
        outcomes[label], steps[label] = np.array(run["success"]), np.array(run["steps"])
        seconds[label] = run["seconds"]
        if label.startswith("paper") and args.paper_cache:
            cached.update({"sample": sample, label: run})
            with open(args.paper_cache, "w") as f:
                json.dump(cached, f)
    grasp = np.array([task.grasp_type for _, _, task in pairs])
    kind = np.array([k for _, k, _ in pairs])
    lines = ["| trials | n | success rate (paper 0) | paper 0 vs paper 1 (noise floor) "
             "| paper 0 vs fast 0 | gap (points) |",
             "| --- | --- | --- | --- | --- | --- |"]
    groups = [("all", np.ones(len(pairs), bool))] + [(g, grasp == g) for g in GRASP_TYPES] + [
        (k, kind == k) for k in ("reference", "random", "near-threshold")]
    for name, mask in groups:
        p0, p1, f0 = (outcomes[k][mask] for k in ("paper0", "paper1", "fast0"))
        floor, agree = (p0 == p1).mean(), (p0 == f0).mean()
        lines.append(f"| {name} | {mask.sum()} | {p0.mean():.3f} | {floor:.3f} | {agree:.3f} | "
                     f"{100 * (floor - agree):+.1f} |")
    lines += ["", *steps_table(grasp, outcomes["fast0"], steps["paper0"], steps["fast0"])]
    fewer = steps["paper0"].sum() / steps["fast0"].sum()
    lines += ["", f"Simulated steps per trial: paper {steps['paper0'].mean():.0f}, fast "
              f"{steps['fast0'].mean():.0f} ({fewer:.2f}x fewer). "
              f"Wall time on {args.workers} worker(s): paper {seconds['paper0']:.0f} s, "
              f"fast {seconds['fast0']:.0f} s ({seconds['paper0'] / seconds['fast0']:.2f}x)."]
    text = "\n".join(lines)
    print(text)
    if args.out:
        with open(args.out, "w") as f:
            f.write(f"# Fast protocol fidelity\n\nCommand: `python benchmarks/fidelity.py "
                    f"--designs {args.designs} --tasks-per-design {args.tasks_per_design} "
                    f"--workers {args.workers} "
                    f"--seed {args.seed}"
                    f"{' --fast ' + ' '.join(args.fast) if args.fast else ''}`\n\n{text}\n")


if __name__ == "__main__":
    main()
