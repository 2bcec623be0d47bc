"""The same random designs on the `quick` and the `paper` training sets (docs/calibration.md):

    python benchmarks/results/calibration/compare_sets.py

Both calibrations (``quick-paper.csv``, ``paper-paper.csv``: protocol ``paper``, seed 0)
draw the same random feasible designs in the same order (design 0 is the reference), so
every design the paper-set run has reached was also tried on `quick`'s 12 tasks. Prints,
per grasp type, each design's success rate on both sets, the Spearman correlation over
the random designs, and both sets' means over those designs.
"""

import collections
import csv
import pathlib

from scipy.stats import spearmanr

HERE = pathlib.Path(__file__).parent
GRASPS = ("power", "pinch", "lateral")


def rates(name: str) -> dict[int, dict[str, float]]:
    """Per design, per grasp type: the share of its trials that succeeded."""
    held: dict[int, dict[str, list[int]]] = collections.defaultdict(
        lambda: collections.defaultdict(list))
    for row in csv.DictReader(open(HERE / f"{name}.csv")):
        held[int(row["design"])][row["grasp_type"]].append(int(row["success"]))
    return {d: {g: sum(v) / len(v) for g, v in by.items()} for d, by in held.items()}


def main() -> None:
    quick, paper = rates("quick-paper"), rates("paper-paper")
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
