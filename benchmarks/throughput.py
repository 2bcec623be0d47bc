"""Evaluator throughput: trials/s per core, designs/hour, overhead, parallel speed-up.

    .venv/bin/python benchmarks/throughput.py --designs 4 --out docs/throughput.md
    .venv/bin/python benchmarks/throughput.py --only overhead parallel --designs 4

Prints (and writes as markdown with ``--out``):
* trials per second on one core for 3x3 and 6x6 hands under each protocol
  (``paper``, ``fast``, ``rapid``; random controls on the ``quick`` training tasks);
* designs per hour on the ``quick`` and ``paper`` training task sets, from the
  measured time per trial of uniform random feasible designs;
* the evaluator's overhead against a bare PyBullet loop that steps the same
  scene through the same schedule (same forces, release and lift) and
  measures nothing;
* the speed-up of the process executor with 2 workers over 1;
* what makes a big hand slow: the bare loop of a 3x3 and a 6x6 hand as simulated, without
  self-collision, and at 50 solver iterations (``--only size``; measurements only: the
  simulator keeps its physics).
"""

from __future__ import annotations

import argparse
import contextlib
import time
from collections.abc import Iterator
from dataclasses import replace

import numpy as np
import pybullet as pb

from codesign.design import DIM, LAYOUT, decode, random_feasible
from codesign.sim import PROTOCOLS as sim_protocols
from codesign.sim import evaluate, get_protocol, load_taskset
from codesign.sim import scene as scene_module
from codesign.sim.executors import ProcessExecutor
from codesign.sim.rewards import perturb_directions
from codesign.sim.scene import build_scene
from codesign.sim.trial import Simulator

PROTOCOLS = tuple(sim_protocols)  # paper first: the baseline of the ratios


def hand_theta(rng: np.random.Generator, fingers: int, segments: int) -> np.ndarray:
    """A random feasible theta with the given finger and segment counts."""
    while True:
        theta = rng.random(DIM)
        theta[LAYOUT.slice("n_fingers")] = LAYOUT.block("n_fingers").to_unit(np.array([fingers]))
        theta[LAYOUT.slice("n_segments")] = LAYOUT.block("n_segments").to_unit(np.full(6, segments))
        theta[LAYOUT.slice("mount_offset")] = 0.5  # evenly spread
        if decode(theta).rejection is None:
            return theta


def time_trials(thetas: list[np.ndarray], tasks) -> dict[str, tuple[float, int]]:
    """Per protocol of ``PROTOCOLS``: seconds per trial (serial, one core), trials timed.

    The protocols take turns design by design, so that a slow spell of the machine
    falls on all of them rather than on one.
    """
    seconds, trials = dict.fromkeys(PROTOCOLS, 0.0), dict.fromkeys(PROTOCOLS, 0)
    for theta in thetas:
        for name in PROTOCOLS:
            start = time.perf_counter()
            [ev] = evaluate([theta], tasks, get_protocol(name), executor="serial")
            seconds[name] += time.perf_counter() - start
            trials[name] += len(ev.trials)
    return {name: (seconds[name] / trials[name], trials[name]) for name in PROTOCOLS}


def bare_loop_seconds(theta: np.ndarray, task, protocol) -> float:
    """Step the trial's scene through the paper schedule with no measurement at all."""
    design = decode(theta)
    with Simulator() as sim:
        c = sim.client
        start = time.perf_counter()
        scene = build_scene(c, design, task, protocol)
        magnitudes = np.random.default_rng(0).uniform(*protocol.force_range,
                                                      size=protocol.perturb_directions)
        directions = perturb_directions(protocol.perturb_directions)
        for _ in range(protocol.close_steps):
            pb.stepSimulation(physicsClientId=c)
        drive = task.grasp.transfer(c, scene, protocol)  # release the plate, lift the hand
        for k in range(protocol.transfer_steps):
            if drive is not None:
                drive(k)
            pb.stepSimulation(physicsClientId=c)
        for d in range(protocol.perturb_directions):
            force = (magnitudes[d] * directions[d]).tolist()
            for _ in range(protocol.perturb_steps):
                pos, _ = pb.getBasePositionAndOrientation(scene.obj, physicsClientId=c)
                pb.applyExternalForce(scene.obj, -1, force, pos, pb.WORLD_FRAME, physicsClientId=c)
                pb.stepSimulation(physicsClientId=c)
        return time.perf_counter() - start


def trials_section(rng: np.random.Generator, designs: int) -> list[str]:
    """Trials per second on one core, 3x3 and 6x6 hands, each protocol (markdown lines)."""
    tasks = load_taskset("quick").train
    lines = ["## Trials per second, one core (quick training tasks)", "",
             "| hand | protocol | s / trial | trials / s | trials timed |",
             "| --- | --- | --- | --- | --- |"]
    for fingers, segments in ((3, 3), (6, 6)):
        thetas = [hand_theta(rng, fingers, segments) for _ in range(max(2, designs // 3))]
        rates = {}
        for name, (per_trial, n) in time_trials(thetas, tasks).items():
            rates[name] = 1 / per_trial
            lines.append(f"| {fingers}x{segments} | {name} | {per_trial:.3f} | {1 / per_trial:.2f} "
                         f"| {n} |")
        for name in PROTOCOLS[1:]:
            lines.append(f"| {fingers}x{segments} | {name} / paper | | "
                         f"{rates[name] / rates['paper']:.2f}x | |")
    return lines


def designs_section(rng: np.random.Generator, designs: int) -> list[str]:
    """Designs per hour on one core for the quick and paper training sets (markdown lines)."""
    quick, paper_set = load_taskset("quick"), load_taskset("paper")
    lines = ["## Designs per hour, one core (uniform random feasible designs)", "",
             "| protocol | s / trial | quick (train tasks) | paper (train tasks) |",
             "| --- | --- | --- | --- |"]
    thetas = list(random_feasible(designs, rng))
    for name, (per_trial, _) in time_trials(thetas, quick.train).items():
        cells = [f"{3600 / (per_trial * len(ts.train)):.0f} ({len(ts.train)} tasks)"
                 for ts in (quick, paper_set)]
        lines.append(f"| {name} | {per_trial:.3f} | {' | '.join(cells)} |")
    return lines


def overhead_section(rng: np.random.Generator, designs: int) -> list[str]:
    """The evaluator against a bare PyBullet loop, paper protocol, 3 tasks (markdown lines)."""
    tasks = load_taskset("quick").train
    lines = ["## Overhead against a bare PyBullet loop (paper protocol, same scene and "
             "schedule)", "",
             "| task | bare s | evaluator s | overhead |", "| --- | --- | --- | --- |"]
    paper = get_protocol("paper")
    theta = hand_theta(rng, 3, 3)
    total_bare = total_eval = 0.0
    for task in tasks[:: max(1, len(tasks) // 3)][:3]:
        bare = min(bare_loop_seconds(theta, task, paper) for _ in range(2))
        ev = min(_timed_trial(theta, task, paper) for _ in range(2))
        total_bare, total_eval = total_bare + bare, total_eval + ev
        lines.append(f"| {task.name} | {bare:.3f} | {ev:.3f} | {100 * (ev - bare) / bare:+.1f}% |")
    lines.append(f"| all | {total_bare:.3f} | {total_eval:.3f} | "
                 f"{100 * (total_eval - total_bare) / total_bare:+.1f}% |")
    return lines


def parallel_section(rng: np.random.Generator, designs: int) -> list[str]:
    """Seconds of one batch on 1 and 2 started process workers, fast protocol (markdown)."""
    tasks = load_taskset("quick").train
    lines = ["## Parallel speed-up (process executor, fast protocol, workers started)", "",
             "| workers | s | speed-up |", "| --- | --- | --- |"]
    thetas = [hand_theta(rng, 3, 3) for _ in range(designs)]
    fast = get_protocol("fast")
    times = {}
    for workers in (1, 2):
        with ProcessExecutor(workers) as pool:  # as in a run: the workers outlive each batch
            evaluate(thetas[:1], tasks[:workers], fast, executor=pool)
            start = time.perf_counter()
            evaluate(thetas, tasks, fast, executor=pool)
            times[workers] = time.perf_counter() - start
        lines.append(f"| {workers} | {times[workers]:.2f} | {times[1] / times[workers]:.2f}x |")
    return lines


@contextlib.contextmanager
def no_self_collision() -> Iterator[None]:
    """Load hands without self-collision inside the block (this process only)."""
    kept = scene_module.SELF_COLLISION_FLAGS
    scene_module.SELF_COLLISION_FLAGS = 0
    try:
        yield
    finally:
        scene_module.SELF_COLLISION_FLAGS = kept


def size_section(rng: np.random.Generator, designs: int) -> list[str]:
    """Bare-loop seconds per trial of 3x3 and 6x6 hands (fast protocol, 3 quick training
    tasks, the best of 2 each): as simulated, without self-collision, and at 50 solver
    iterations instead of 200 (markdown lines)."""
    tasks = load_taskset("quick").train
    picked = tasks[:: max(1, len(tasks) // 3)][:3]
    fast = get_protocol("fast")
    variants = {"as simulated": (contextlib.nullcontext, fast),
                "no self-collision": (no_self_collision, fast),
                "50 solver iterations": (contextlib.nullcontext,
                                         replace(fast, solver_iterations=50))}
    lines = ["## What a big hand costs (bare loop, fast protocol, s per trial)", "",
             "| hand | " + " | ".join(variants) + " |", "|" + " --- |" * (len(variants) + 1)]
    for fingers, segments in ((3, 3), (6, 6)):
        theta = hand_theta(rng, fingers, segments)
        cells = []
        for context, protocol in variants.values():
            with context():
                trials = [min(bare_loop_seconds(theta, t, protocol) for _ in range(2))
                          for t in picked]
            cells.append(f"{np.mean(trials):.2f}")
        lines.append(f"| {fingers}x{segments} | " + " | ".join(cells) + " |")
    return lines


SECTIONS = {"trials": trials_section, "designs": designs_section,
            "overhead": overhead_section, "parallel": parallel_section, "size": size_section}


def main(argv: list[str] | None = None) -> None:
    """Measure the sections asked for; print them and (``--out``) write them as a page."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--designs", type=int, default=6, help="designs per measurement")
    parser.add_argument("--only", nargs="+", choices=list(SECTIONS), default=list(SECTIONS),
                        help="sections to measure (default: all); each draws its designs "
                             "from its own seed, so a section measures the same alone")
    parser.add_argument("--out", help="also write the tables as markdown here")
    args = parser.parse_args(argv)
    lines: list[str] = []
    for seed, (name, section) in enumerate(SECTIONS.items()):
        if name in args.only:
            lines += [*section(np.random.default_rng(seed), args.designs), ""]
    text = "\n".join(lines)
    print(text)
    if args.out:
        only = "" if len(args.only) == len(SECTIONS) else f" --only {' '.join(args.only)}"
        with open(args.out, "w") as f:
            f.write("# Evaluator throughput\n\nMeasured by `python benchmarks/throughput.py "
                    f"--designs {args.designs}{only}`.\n\n{text}")


def _timed_trial(theta: np.ndarray, task, protocol) -> float:
    """Seconds of one evaluator trial, scene building included (as in the bare loop)."""
    design = decode(theta)
    with Simulator() as sim:
        start = time.perf_counter()
        sim.run(design, task, protocol, 0)
        return time.perf_counter() - start


if __name__ == "__main__":
    main()
