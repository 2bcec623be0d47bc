"""Does the fast protocol decide trials as the paper protocol does?

    .venv/bin/python benchmarks/fidelity.py --designs 100 --workers 2 --out docs/fidelity.md

``--protocol rapid`` validates the ``rapid`` protocol instead of ``fast``;
``--override field=value ...`` changes fields of the protocol under test, or of its world
(a grasp task's field such as ``object_mass``, for every grasp type that has it).
``--paper-cache FILE`` keeps the paper runs (the expensive part) in a JSON
file and reuses them when the sample is the same, to compare variants against
one set of paper outcomes.

A fixed sample of designs (the reference, uniform random feasible designs, and
near-threshold designs interpolated between the reference and random ones),
each tried on ``--tasks-per-design`` training tasks of the ``quick`` set
(rotating through grasp types and objects). Every trial runs three times: paper protocol with
perturbation seeds 0 and 1, and fast protocol with seed 0. The table gives the
share of trials whose success agrees between paper(0) and fast(0), next to the
share that agrees between paper(0) and paper(1) -- the noise floor -- and where
the fast protocol's simulated steps go (per grasp type and outcome), with the
speed-up its successful trials alone allow, and when its failing trials were
decided. A design-level table compares how each run ranks the designs (by their
mean trial reward and number of successes) with paper(0): what an optimizer sees.

``--physics-floor FIELD=VALUE ...`` adds a fourth run: the paper protocol, seed 0,
with an imperceptible change of its physics (e.g. ``solver_iterations=201``). Its
agreement with paper(0) is the physics floor: how often an outcome flips when the
simulation changes by as little as it can, the bar for a fast variant that changes
the physics (fewer iterations, a longer time step) rather than skipping steps.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from dataclasses import fields

import numpy as np
from scipy.stats import spearmanr

from codesign.design import DIM, GRASP_TYPES, decode, random_feasible, reference_theta
from codesign.sim.executors import TrialJob, make_executor
from codesign.sim.grasps import GRASPS
from codesign.sim.protocol import PROTOCOLS, get_protocol
from codesign.sim.rollout import OUT_WHEN_PERTURBED, SHAKEN_OUT
from codesign.sim.tasksets import Task, load_taskset
from codesign.sim.termination import FELL_IN_GRASP_PHASE

TOP_DESIGNS = 10  # the design-level table counts how many of paper 0's best designs a run shares


def sample_designs(n: int, seed: int) -> tuple[list[np.ndarray], list[str]]:
    """The reference, then alternately random and near-threshold designs."""
    rng = np.random.default_rng(seed)
    ref = reference_theta()
    thetas, kinds = [ref], ["reference"]
    randoms = random_feasible(n, seed)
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


def sample_pairs(designs: int, seed: int, tasks_per_design: int
                 ) -> list[tuple[np.ndarray, str, Task]]:
    """The sample's trials as (theta, kind, task): each design of ``sample_designs`` on
    ``tasks_per_design`` training tasks of ``quick``, rotating through grasp types and
    objects."""
    tasks = load_taskset("quick").train
    by_type = {g: [t for t in tasks if t.grasp_type == g] for g in GRASP_TYPES}
    thetas, kinds = sample_designs(designs, seed)
    pairs = []
    for i, (theta, kind) in enumerate(zip(thetas, kinds, strict=True)):
        for j in range(tasks_per_design):
            grasp = GRASP_TYPES[(i + j) % len(GRASP_TYPES)]
            pairs.append((theta, kind, by_type[grasp][i % len(by_type[grasp])]))
    return pairs


def _override(item: str) -> tuple[str, object]:
    """``field=value`` parsed with the type of the field, of the protocols or of the grasp
    tasks (the world: ``object_mass``, ...); ValueError if neither has it."""
    key, _, value = item.partition("=")
    paper = get_protocol("paper")
    owner = paper if hasattr(paper, key) else next(
        (g for g in GRASPS.values() if key in {f.name for f in fields(g)}), None)
    if owner is None or not value:
        raise ValueError(f"{item!r} is not FIELD=VALUE with a field of codesign.sim.Protocol "
                         "or of a grasp task (codesign.sim.grasps)")
    kind = type(getattr(owner, key))
    if kind is bool:
        return key, value.lower() in ("1", "true", "yes")
    if kind not in (int, float, str):
        raise ValueError(f"{key} is not a number or a flag; set it in Python instead")
    try:
        return key, kind(value)
    except ValueError:
        what = {int: "an integer", float: "a number", str: "a string"}[kind]
        raise ValueError(f"{item!r}: {key} takes {what}") from None


def _split(changes: dict[str, object]) -> tuple[dict[str, object], dict[str, object]]:
    """(protocol fields, grasp-task fields) of parsed overrides."""
    paper = get_protocol("paper")
    return ({k: v for k, v in changes.items() if hasattr(paper, k)},
            {k: v for k, v in changes.items() if not hasattr(paper, k)})


def _retuned(task, world: dict[str, object]):
    """The task with the grasp-task fields it has changed (``lift_height``: pinch only)."""
    own = {f.name for f in fields(task.grasp)}
    return task.retuned(**{k: v for k, v in world.items() if k in own})


def steps_table(grasp: np.ndarray, success: np.ndarray, paper_steps: np.ndarray,
                tested_steps: np.ndarray, name: str) -> list[str]:
    """Markdown lines: mean steps per grasp type and outcome of the protocol under test
    (``name``), and the successes' ceiling.

    Args:
        grasp: grasp type per trial, shape (n,); success: its outcome, shape (n,).
        paper_steps, tested_steps: simulated steps per trial under each protocol, shape (n,).
    """
    lines = [f"| trials ({name} outcome) | n | {name} steps per trial "
             f"| share of all {name} steps |",
             "| --- | --- | --- | --- |"]
    for g in GRASP_TYPES:
        for outcome, label in ((True, "success"), (False, "failure")):
            mask = (grasp == g) & (success == outcome)
            if mask.any():
                lines.append(f"| {g} {label} | {mask.sum()} | {tested_steps[mask].mean():.0f} | "
                             f"{tested_steps[mask].sum() / tested_steps.sum():.0%} |")
    held = tested_steps[success].sum()
    if held:
        lines += ["", "Were every failing trial free, the successful trials alone would cap the "
                      f"{name} protocol at {paper_steps.sum() / held:.2f}x fewer steps than the "
                      "paper's."]
    return lines


def decided_table(failures: list[str | None], steps: np.ndarray, paper_steps: int,
                  close_steps: int, name: str) -> list[str]:
    """Markdown lines: when the failing trials of the protocol under test (``name``) were
    decided, with their mean simulated steps, and what deciding the ones out of the
    vicinity at the first perturbation step earlier would save at most.

    Args:
        failures: failure reason per trial (None for a success), length n.
        steps: simulated steps per trial, shape (n,).
        paper_steps: the paper protocol's steps over all n trials.
        close_steps: the closing phase's steps under the protocol under test.
    """
    kinds = {FELL_IN_GRASP_PHASE: "certain in the grasp phase",
             OUT_WHEN_PERTURBED: "out of the vicinity when the perturbations began",
             SHAKEN_OUT: "shaken out under perturbation"}
    other = "other (blew up, crashed)"
    by_kind: dict[str, list[int]] = {label: [] for label in [*kinds.values(), other]}
    for i, reason in enumerate(failures):
        if reason is not None:
            label = next((k for prefix, k in kinds.items() if reason.startswith(prefix)), other)
            by_kind[label].append(i)
    n_failed = sum(map(len, by_kind.values()))
    lines = [f"| {name} failures decided | n | share | {name} steps per trial |",
             "| --- | --- | --- | --- |"]
    for label, hits in by_kind.items():
        if hits:
            lines.append(f"| {label} | {len(hits)} | {len(hits) / n_failed:.0%} | "
                         f"{steps[hits].mean():.0f} |")
    late = by_kind[kinds[OUT_WHEN_PERTURBED]]
    if late:
        at_close = steps.sum() - (steps[late] - np.minimum(steps[late], close_steps)).sum()
        free = steps.sum() - steps[late].sum()
        lines += ["", f"Were the {len(late)} trials out of the vicinity when the perturbations "
                      f"began decided at the end of the closing phase (step {close_steps}), "
                      f"{name} would simulate {paper_steps / at_close:.2f}x fewer steps than "
                      f"the paper's (now {paper_steps / steps.sum():.2f}x); were they free, "
                      f"{paper_steps / free:.2f}x."]
    return lines


def design_table(rewards: dict[str, np.ndarray], successes: dict[str, np.ndarray],
                 per_design: int) -> list[str]:
    """Markdown lines: how each run ranks the designs against paper 0.

    Per design, the mean of its trial rewards (no cost term, which no protocol
    changes) and its number of successes; a run is compared with paper 0 by the
    Spearman rank correlation of the mean rewards, the share of designs with the
    same number of successes, and how many of paper 0's ``TOP_DESIGNS`` best designs
    are among its own.

    Args:
        rewards, successes: per run label, per trial in design-major order, shape (n,).
        per_design: trials per design.
    """
    def by_design(values: np.ndarray) -> np.ndarray:
        return values.reshape(-1, per_design).astype(float)

    base_reward = by_design(rewards["paper0"]).mean(axis=1)
    base_count = by_design(successes["paper0"]).sum(axis=1)
    n_top = min(TOP_DESIGNS, len(base_reward))
    top = set(np.argsort(-base_reward)[:n_top])
    lines = ["| run vs paper 0 | Spearman rho, mean reward per design | "
             f"designs with the same successes | of paper 0's top {n_top} |",
             "| --- | --- | --- | --- |"]
    for label, reward in rewards.items():
        if label == "paper0":
            continue
        mean = by_design(reward).mean(axis=1)
        rho = spearmanr(base_reward, mean).statistic
        same = (by_design(successes[label]).sum(axis=1) == base_count).mean()
        shared = len(top & set(np.argsort(-mean)[:n_top]))
        lines.append(f"| {label} | {rho:.3f} | {same:.3f} | {shared} |")
    return lines


def main(argv: list[str] | None = None) -> None:
    """Run the sample under each protocol and print (``--out``: write) the report."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--designs", type=int, default=100)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--tasks-per-design", type=int, default=3, choices=(1, 2, 3),
                        help="grasp types each design is tried on (rotating through them)")
    parser.add_argument("--protocol", default="fast",
                        choices=[name for name in PROTOCOLS if name != "paper"],
                        help="the protocol to validate against the paper protocol")
    parser.add_argument("--override", nargs="*", default=[], metavar="FIELD=VALUE",
                        help="overrides of the protocol under test, e.g. solver_iterations=100")
    parser.add_argument("--physics-floor", nargs="*", default=[], metavar="FIELD=VALUE",
                        help="overrides of the paper protocol for a physics-floor run, "
                             "e.g. solver_iterations=201")
    parser.add_argument("--paper-cache", metavar="FILE",
                        help="JSON file to keep the paper runs in and reuse them from")
    parser.add_argument("--out")
    args = parser.parse_args(argv)
    try:
        tested_changes = _split(dict(map(_override, args.override)))
        floor_changes = _split(dict(map(_override, args.physics_floor)))
        candidate = get_protocol(args.protocol, **tested_changes[0])
        floor_protocol = get_protocol("paper", **floor_changes[0])
    except (TypeError, ValueError) as err:
        parser.error(str(err))
    tested = candidate.name
    pairs = sample_pairs(args.designs, args.seed, args.tasks_per_design)
    outcomes, seconds, steps, rewards, failures = {}, {}, {}, {}, {}
    executor = "process" if args.workers > 1 else "serial"
    paper = get_protocol("paper")
    sample = {"designs": args.designs, "seed": args.seed, "tasks_per_design": args.tasks_per_design}
    cached = {}
    if args.paper_cache and os.path.exists(args.paper_cache):
        with open(args.paper_cache) as f:
            cached = json.load(f)
        if cached.get("sample") != sample:
            cached = {}
    runs = [("paper0", paper, 0, {}), ("paper1", paper, 1, {}),
            ("tested0", candidate, 0, tested_changes[1])]
    floor_label = None
    if args.physics_floor:
        floor_label = "paper0 " + " ".join(sorted(args.physics_floor))
        runs.append((floor_label, floor_protocol, 0, floor_changes[1]))
    for label, proto, seed, world in runs:
        if label in cached and "reward" in cached[label]:
            run = cached[label]
        else:
            jobs = [TrialJob(theta, None, _retuned(task, world), proto, seed)
                    for theta, _, task in pairs]
            start = time.perf_counter()
            with make_executor(executor, args.workers) as runner:
                records = runner.run(jobs)
            run = {"success": [r.success for r in records], "steps": [r.steps for r in records],
                   "reward": [r.reward for r in records], "failure": [r.failure for r in records],
                   "seconds": time.perf_counter() - start}
        outcomes[label], steps[label] = np.array(run["success"]), np.array(run["steps"])
        rewards[label] = np.array(run["reward"])
        failures[label] = run["failure"]
        seconds[label] = run["seconds"]
        if label.startswith("paper") and args.paper_cache:
            cached.update({"sample": sample, label: run})
            with open(args.paper_cache, "w") as f:
                json.dump(cached, f)
    grasp = np.array([task.grasp_type for _, _, task in pairs])
    kind = np.array([k for _, k, _ in pairs])
    columns = ["trials", "n", "success rate (paper 0)", f"success rate ({tested} 0)",
               "paper 0 vs paper 1 (noise floor)", f"paper 0 vs {tested} 0", "gap (points)"]
    if floor_label:
        columns.append("paper 0 vs paper' 0 (physics floor)")
    lines = ["| " + " | ".join(columns) + " |", "| --- " * len(columns) + "|"]
    groups = [("all", np.ones(len(pairs), bool))] + [(g, grasp == g) for g in GRASP_TYPES] + [
        (k, kind == k) for k in ("reference", "random", "near-threshold")]
    for name, mask in groups:
        p0, p1, f0 = (outcomes[k][mask] for k in ("paper0", "paper1", "tested0"))
        floor, agree = (p0 == p1).mean(), (p0 == f0).mean()
        line = (f"| {name} | {mask.sum()} | {p0.mean():.3f} | {f0.mean():.3f} | {floor:.3f} | "
                f"{agree:.3f} | {100 * (floor - agree):+.1f} |")
        if floor_label:
            line += f" {(p0 == outcomes[floor_label][mask]).mean():.3f} |"
        lines.append(line)
    p0, f0 = outcomes["paper0"], outcomes["tested0"]
    lines += ["", f"Disagreements: {int((p0 & ~f0).sum())} trials succeed under paper 0 only, "
                  f"{int((~p0 & f0).sum())} under {tested} 0 only."]
    if floor_label:
        lines.append(f"Physics floor run: the paper protocol with {floor_label[7:]}, seed 0.")
    shown = {"paper0": "paper0", "paper1": "paper 1 (noise floor)", "tested0": f"{tested} 0"}
    if floor_label:
        shown[floor_label] = f"paper' 0 (physics floor: {floor_label[7:]})"
    lines += ["", *design_table({shown[k]: v for k, v in rewards.items()},
                                {shown[k]: v for k, v in outcomes.items()},
                                args.tasks_per_design)]
    lines += ["", *steps_table(grasp, outcomes["tested0"], steps["paper0"], steps["tested0"],
                               tested)]
    lines += ["", *decided_table(failures["tested0"], steps["tested0"],
                                 int(steps["paper0"].sum()), candidate.close_steps, tested)]
    fewer = steps["paper0"].sum() / steps["tested0"].sum()
    lines += ["", f"Simulated steps per trial: paper {steps['paper0'].mean():.0f}, {tested} "
              f"{steps['tested0'].mean():.0f} ({fewer:.2f}x fewer). "
              f"Wall time on {args.workers} worker(s): paper {seconds['paper0']:.0f} s, "
              f"{tested} {seconds['tested0']:.0f} s "
              f"({seconds['paper0'] / seconds['tested0']:.2f}x)."]
    text = "\n".join(lines)
    flags = "".join(f" --{name} {' '.join(items)}" for name, items in
                    (("protocol", [args.protocol] if args.protocol != "fast" else []),
                     ("override", args.override), ("physics-floor", args.physics_floor)) if items)
    print(text)
    cache = f" --paper-cache {args.paper_cache}" if args.paper_cache else ""
    if args.out:
        with open(args.out, "w") as f:
            f.write(f"# Fast protocol fidelity\n\nCommand: `python benchmarks/fidelity.py "
                    f"--designs {args.designs} --tasks-per-design {args.tasks_per_design} "
                    f"--workers {args.workers} "
                    f"--seed {args.seed}{cache}"
                    f"{flags}`\n\n{text}\n")


if __name__ == "__main__":
    main()
