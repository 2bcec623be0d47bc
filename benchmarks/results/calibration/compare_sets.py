"""The same random designs on the `quick` and the `paper` training sets (docs/calibration.md):

    python benchmarks/results/calibration/compare_sets.py

Both calibrations (``quick-paper.csv``, ``paper-paper.csv``: protocol ``paper``, seed 0)
draw the same random feasible designs in the same order (design 0 is the reference), so
every design the paper-set run has reached was also tried on `quick`'s 12 tasks, which are
among the `paper` set's 84. Prints how many of those shared trials ended alike, then, per
grasp type, each design's success rate on both sets, the Spearman correlation over the
random designs, and both sets' means over those designs.
"""

import collections
import csv
import pathlib

from scipy.stats import spearmanr

HERE = pathlib.Path(__file__).parent
GRASPS = ("power", "pinch", "lateral")


def outcomes(name: str) -> dict[tuple[int, str], int]:
    """(design, task) -> success (0 or 1), from one calibration's CSV."""
    rows = csv.DictReader(open(HERE / f"{name}.csv"))
    return {(int(r["design"]), r["task"]): int(r["success"]) for r in rows}


def rates(trials: dict[tuple[int, str], int]) -> dict[int, dict[str, float]]:
    """Per design, per grasp type (a task's name begins with it): the share of its
    trials that succeeded."""
    held: dict[int, dict[str, list[int]]] = collections.defaultdict(
        lambda: collections.defaultdict(list))
    for (design, task), success in trials.items():
        held[design][task.split("/")[0]].append(success)
    return {d: {g: sum(v) / len(v) for g, v in by.items()} for d, by in held.items()}


def main() -> None:
    quick_trials, paper_trials = outcomes("quick-paper"), outcomes("paper-paper")
    shared = [k for k in paper_trials if k in quick_trials]
    same = sum(quick_trials[k] == paper_trials[k] for k in shared)
    print(f"Trials in both runs (same design, same task): {len(shared)}; same outcome: {same}.")
    print()
    quick, paper = rates(quick_trials), rates(paper_trials)
    designs = sorted(set(quick) & set(paper))
    randoms = [d for d in designs if d > 0]
    print("| design | " + " | ".join(f"{g}: quick / paper" for g in GRASPS) + " |")
    print("| --- " * (1 + len(GRASPS)) + "|")
    for d in designs:
        cells = [f"{quick[d][g]:.2f} / {paper[d][g]:.2f}" for g in GRASPS]
        print(f"| {'reference' if d == 0 else d} | " + " | ".join(cells) + " |")
    print()
    print(f"| over the {len(randoms)} random designs | quick mean | paper mean | Spearman rho |")
    print("| --- | --- | --- | --- |")
    for g in GRASPS:
        q, p = [quick[d][g] for d in randoms], [paper[d][g] for d in randoms]
        varied = len(set(q)) > 1 and len(set(p)) > 1
        rho = f"{spearmanr(q, p).statistic:.2f}" if varied else "n/a (one set is constant)"
        print(f"| {g} | {sum(q) / len(q):.3f} | {sum(p) / len(p):.3f} | {rho} |")


if __name__ == "__main__":
    main()
