"""How often an interval of a difference of two rows' means resolves a difference that
is not there, at the seeds a row of the campaign has.

    .venv/bin/python benchmarks/intervals.py [--trials 2000] [--sides 2 3 5 10]
        [--family 4 15] [--seeds 3 5]

Each trial draws two sides of ``n`` runs from one normal distribution (no true
difference) and asks whether the 95% interval excludes 0: the report's Welch t interval
(``codesign.report.stats.welch_difference``) and the percentile bootstrap it replaced
(10,000 resamples of each side, as it was). A calibrated interval does so in 5% of
trials. Prints one line per side size and interval.

Then the family: each trial draws ``m`` null claims of ``n`` paired seeds (independent
per-seed differences) and asks whether any reads resolved, by the paired t test alone
(``codesign.report.stats.t_test_p`` under 0.05) and after Holm's adjustment
(``codesign.report.stats.holm``). The report's claims share rows, so they are not
independent; independence is the case Holm must hold in too. Prints one line per family
size and seed count.
"""

from __future__ import annotations

import argparse

import numpy as np

from codesign.report.stats import LEVEL, holm, t_test_p, welch_difference

BOOTSTRAP_RESAMPLES = 10_000


def bootstrap_difference(a: np.ndarray, b: np.ndarray, rng: np.random.Generator) -> \
        tuple[float, float]:
    """The percentile bootstrap interval of ``mean(a) - mean(b)`` at ``LEVEL``."""
    means_a = a[rng.integers(0, a.size, (BOOTSTRAP_RESAMPLES, a.size))].mean(axis=1)
    means_b = b[rng.integers(0, b.size, (BOOTSTRAP_RESAMPLES, b.size))].mean(axis=1)
    low, high = np.quantile(means_a - means_b, [(1 - LEVEL) / 2, (1 + LEVEL) / 2])
    return float(low), float(high)


def false_resolution(n: int, trials: int, seed: int) -> dict[str, float]:
    """The share of ``trials`` null comparisons of ``n`` runs a side that each interval
    resolves (the interval excludes 0)."""
    rng = np.random.default_rng(seed)
    wrong = {"welch": 0, "bootstrap": 0}
    for _ in range(trials):
        a, b = rng.normal(0.3, 0.1, n), rng.normal(0.3, 0.1, n)
        _, low, high = welch_difference(a, b)
        wrong["welch"] += low > 0 or high < 0
        low, high = bootstrap_difference(a, b, rng)
        wrong["bootstrap"] += low > 0 or high < 0
    return {name: count / trials for name, count in wrong.items()}


def family_error(m: int, n: int, trials: int, seed: int) -> dict[str, float]:
    """The share of ``trials`` families of ``m`` null paired claims over ``n`` seeds in
    which at least one claim reads resolved, uncorrected and with Holm's adjustment."""
    rng = np.random.default_rng(seed)
    wrong = {"uncorrected": 0, "holm": 0}
    alpha = 1 - LEVEL
    for _ in range(trials):
        p = [t_test_p(rng.normal(0.0, 0.1, n)) for _ in range(m)]
        wrong["uncorrected"] += min(p) < alpha
        wrong["holm"] += min(holm(p)) < alpha
    return {name: count / trials for name, count in wrong.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--trials", type=int, default=2000)
    parser.add_argument("--sides", type=int, nargs="+", default=[2, 3, 5, 10])
    parser.add_argument("--family", type=int, nargs="+", default=[4, 15],
                        help="claims in a family (the report's tables at budget 200 and 100)")
    parser.add_argument("--seeds", type=int, nargs="+", default=[3, 5],
                        help="paired seeds of each claim in a family")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    for n in args.sides:
        shares = false_resolution(n, args.trials, args.seed)
        for name, share in shares.items():
            print(f"{n:>3} runs a side, {name:<9}: resolves no difference in {share:6.1%} "
                  f"of {args.trials} trials (nominal {1 - LEVEL:.0%})")
    for m in args.family:
        for n in args.seeds:
            shares = family_error(m, n, args.trials, args.seed)
            for name, share in shares.items():
                print(f"{m:>3} null claims, {n} paired seeds, {name:<11}: any resolved in "
                      f"{share:6.1%} of {args.trials} families (nominal {1 - LEVEL:.0%})")


if __name__ == "__main__":
    main()
