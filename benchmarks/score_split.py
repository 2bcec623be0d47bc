"""Where a run's best score comes from: its best design re-simulated, task by task.

The score a run maximizes is the mean task reward less 0.1 x the morphology cost; the
success it is judged by is binary. For each run record given, this re-simulates the best
design on the run's training tasks (its task set, protocol and seed, as the run did:
the same trials) and prints, as Markdown, each task's reward, success and failure, and
the score split by outcome: successes, failures by when they were decided, the cost term.
Records written since the ledger keeps per-task rewards hold the same numbers unsimulated.

Example::

    python benchmarks/score_split.py results/table1/cb4cf72b616048aba3c0e164689e3274 \\
        results/table1/8e2fb00cbb394502af36e4687b4fdfb5
"""

from __future__ import annotations

import argparse
from collections import defaultdict
from collections.abc import Sequence

import numpy as np
from omegaconf import OmegaConf

from codesign.app.config import build_protocol, build_taskset, register
from codesign.results.record import read
from codesign.sim import TrialRecord, evaluate
from codesign.sim.evaluator import COST_WEIGHT


def outcome(trial: TrialRecord) -> str:
    """The trial's outcome class: success, or when its failure was decided."""
    if trial.success:
        return "success"
    text = trial.failure or ""
    if "under perturbation" in text:
        return "shaken out under perturbation"
    if "when the perturbations began" in text:
        return "out of the vicinity when the perturbations began"
    return "failed in the grasp phase"


def split(folder: str) -> list[str]:
    """Markdown lines: the record's best design, task by task, and its score split."""
    record = read(folder)
    best = record.meta["best"]
    cfg = OmegaConf.create(record.meta["config"])
    [ev] = evaluate([np.asarray(best["theta"])], build_taskset(cfg).train, build_protocol(cfg),
                    seed=int(cfg.seed), fingers=cfg.fingers)
    n = len(ev.trials)
    lines = [f"### {record.meta['name']} (record {record.id})", "",
             f"Best at evaluation {best['evaluation']}: score {best['score']:.3f} as recorded, "
             f"{ev.score:.3f} re-simulated; cost {ev.cost:.2f} ({ev.n_fingers} fingers).", "",
             "| task | reward | success | failure |", "| --- | --- | --- | --- |"]
    lines += [f"| {t.task} | {t.reward:.2f} | {int(t.success)} | {t.failure or ''} |"
              for t in ev.trials]
    groups: dict[str, list[float]] = defaultdict(list)
    for t in ev.trials:
        groups[outcome(t)].append(t.reward)
    lines += ["", "| part of the score | trials | mean reward | share of the score |",
              "| --- | --- | --- | --- |"]
    for name, rewards in groups.items():
        lines.append(f"| {name} | {len(rewards)} | {np.mean(rewards):.2f} | "
                     f"{sum(rewards) / n:.2f} |")
    lines += [f"| cost term (-{COST_WEIGHT} x cost) | | | {-COST_WEIGHT * ev.cost:.2f} |",
              f"| score | {n} | | {ev.score:.2f} |", ""]
    return lines


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("records", nargs="+", help="run record folders (results/<exp>/<id>)")
    args = parser.parse_args(argv)
    register()
    for folder in args.records:
        print("\n".join(split(folder)), flush=True)


if __name__ == "__main__":
    main()
