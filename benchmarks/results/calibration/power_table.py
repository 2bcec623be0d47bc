"""The power tuning rounds of docs/calibration.md, from the CSVs beside this file:

    python benchmarks/results/calibration/power_table.py

Each CSV is ``python -m codesign.sim.calibrate ... --types power --records`` of one
world (design 0 is the reference; 4 power training tasks of the `quick` set).
"""

import collections
import csv
import pathlib

HERE = pathlib.Path(__file__).parent
TASKS = 4  # power training tasks of `quick`
VARIANTS = (("calibrated", "as calibrated (scale 2.5, mass 0.3, friction 0.25, gap 0.95)"),
            ("fric", "friction 0.1"), ("mass", "mass 0.1"), ("scale", "scale 3.5"),
            ("fs1", "friction 0.1, scale 3.5"), ("fs2", "friction 0.05, scale 3.0"),
            ("g05", "gap 0.5"), ("g05fm", "gap 0.5, friction 0.1, mass 0.1"))


def height_bin(height: float) -> str:
    """The third of [-1, 1] m a hand height falls in."""
    return "< -1/3" if height < -1 / 3 else ("> 1/3" if height > 1 / 3 else "[-1/3, 1/3]")


def main() -> None:
    print("| power world (changes from the calibrated one) | reference | random: mean "
          "(first 10) | mean (all) | best | share with any success | designs |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    pooled: dict[str, list[int]] = collections.defaultdict(lambda: [0, 0])
    for name, label in VARIANTS:
        held: dict[int, int] = collections.defaultdict(int)
        for row in csv.DictReader(open(HERE / f"power-{name}.csv")):
            design, success = int(row["design"]), int(row["success"])
            held[design] += success
            if design > 0:
                for key in (f"{row['fingers']} fingers",
                            f"hand height {height_bin(float(row['hand_height']))}"):
                    pooled[key][0] += 1
                    pooled[key][1] += success
        n = max(held)
        rates = [held[d] / TASKS for d in range(1, n + 1)]
        print(f"| {label} | {held[0] / TASKS:.2f} | {sum(rates[:10]) / 10:.3f} | "
              f"{sum(rates) / n:.3f} | {max(rates):.2f} | "
              f"{sum(r > 0 for r in rates) / n:.2f} | {n} |")
    print("\n| random designs' power trials, all worlds pooled | trials | held |")
    print("| --- | --- | --- |")
    for key in sorted(pooled):
        trials, held_count = pooled[key]
        print(f"| {key} | {trials} | {held_count / trials:.2f} |")


if __name__ == "__main__":
    main()
