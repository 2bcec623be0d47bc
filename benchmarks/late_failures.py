"""Why ``fast`` decides most failing trials late: what the hand and object do meanwhile.

    .venv/bin/python -m benchmarks.late_failures [--per-type 8] [--out FILE]

Takes the fidelity sample's trials (``benchmarks/fidelity.py``: 30 designs x 3 tasks,
seed 0) that fail under ``paper`` with the object out of the vicinity when the
perturbations begin (the largest group of fast's failing steps, docs/fidelity.md), the
first ``--per-type`` of each grasp type, and runs each under ``fast`` with a per-step
observer. Per trial it prints the steps ``fast`` simulated and, over the closing phase,
the share of steps in which the hand touches the object, the share in which the object
is at rest (linear and angular speed under the protocol's ``rest_speed``), the median of
the fastest finger joint's speed in the phase's second half, and what the hand touches
then (another of its links, the object, anything else, nothing). ``fast`` ends a phase
only once the joints and the object rest, and decides a failure in the grasp phase only
for an object the hand does not touch and cannot reach (``codesign.sim.termination``):
these columns say which of those conditions held.
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from pathlib import Path

import numpy as np
import pybullet as pb

from benchmarks.fidelity import sample_pairs
from codesign.design import GRASP_TYPES, decode
from codesign.sim.protocol import get_protocol
from codesign.sim.rollout import OUT_WHEN_PERTURBED
from codesign.sim.scene import Scene
from codesign.sim.trial import Simulator

PAPER_RUNS = Path(__file__).with_name("fidelity_paper_runs_v2.json")
SAMPLE = {"designs": 30, "seed": 0, "tasks_per_design": 3}


class StepLog:
    """An observer (called every step) that keeps the speeds and contacts of a trial."""

    def __init__(self, second_half: range, rest_speed: float) -> None:
        self.second_half = second_half
        self.rest_speed = rest_speed  # rad/s and m/s
        self.joint_speed: list[float] = []  # fastest finger joint, rad/s
        self.object_still: list[bool] = []
        self.touching: list[bool] = []
        self.contacts: Counter[str] = Counter()  # over second_half

    def __call__(self, client: int, scene: Scene) -> None:
        step = len(self.joint_speed)
        states = pb.getJointStates(scene.hand, scene.joints, physicsClientId=client)
        self.joint_speed.append(max((abs(s[1]) for s in states), default=0.0))
        lin, ang = pb.getBaseVelocity(scene.obj, physicsClientId=client)
        self.object_still.append(max(np.linalg.norm(lin), np.linalg.norm(ang)) < self.rest_speed)
        hits = pb.getContactPoints(bodyA=scene.hand, physicsClientId=client)
        self.touching.append(any(h[2] == scene.obj for h in hits))
        if step in self.second_half:
            kinds = {"own link" if h[2] == scene.hand else "object" if h[2] == scene.obj
                     else "other" for h in hits} or {"nothing"}
            self.contacts.update(kinds)


def main(argv: list[str] | None = None) -> None:
    """Run the selected trials and print (``--out``: also write) the table."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--per-type", type=int, default=8, help="trials per grasp type")
    parser.add_argument("--out", help="also write the table (markdown) here")
    args = parser.parse_args(argv)
    paper = json.loads(PAPER_RUNS.read_text())
    assert paper["sample"] == SAMPLE, f"{PAPER_RUNS} holds another sample"
    fast = get_protocol("fast")
    close = fast.close_steps
    lines = ["| trial | task | fast steps | touching (closing) | object at rest (closing) "
             "| fastest joint, median rad/s (2nd half) | hand touches (2nd half, share of steps) |",
             "| --- " * 7 + "|"]
    chosen: Counter[str] = Counter()
    for index, ((theta, _, task), failure) in enumerate(
            zip(sample_pairs(**SAMPLE), paper["paper0"]["failure"], strict=True)):
        if (failure is None or not failure.startswith(OUT_WHEN_PERTURBED)
                or chosen[task.grasp_type] >= args.per_type):
            continue
        chosen[task.grasp_type] += 1
        log = StepLog(range(close // 2, close), fast.rest_speed)
        with Simulator() as sim:
            record = sim.run(decode(theta), task, fast, 0, observer=log, observe_every=1)
        n = min(close, len(log.touching))
        half = log.joint_speed[close // 2:n] or [float("nan")]
        observed = max(1, n - close // 2)  # steps of the second half that ran
        touches = ", ".join(f"{k} {v / observed:.2f}" for k, v in log.contacts.most_common())
        lines.append(f"| {index} | {task.name} | {record.steps} | {np.mean(log.touching[:n]):.2f} "
                     f"| {np.mean(log.object_still[:n]):.2f} | {np.median(half):.3f} "
                     f"| {touches} |")
    lines.append("")
    counts = ", ".join(f"{chosen[g]} {g}" for g in GRASP_TYPES)
    lines.append(f"{sum(chosen.values())} trials ({counts}); rest: under {fast.rest_speed} "
                 f"rad/s and m/s for {fast.rest_steps} steps.")
    text = "\n".join(lines)
    print(text)
    if args.out:
        Path(args.out).write_text(f"Command: `python -m benchmarks.late_failures --per-type "
                                  f"{args.per_type}`\n\n{text}\n")


if __name__ == "__main__":
    main()
