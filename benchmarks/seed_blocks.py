"""How much of the runs' spread the seed carries, and what pairing by seed buys.

    .venv/bin/python benchmarks/seed_blocks.py [--budget 100]

For Table 1 (free finger count, by method) and Table 2 (LABO, by fixed finger count) over
the finished records of one budget, on the seeds every row ran: the rows x seeds table of
novel success, a two-way ANOVA without interaction (rows + seeds), the seed's share of the
variance that is not between rows (the intra-seed correlation, ``(MS_seed - MS_resid) /
rows`` over itself plus ``MS_resid``), and, pairing by seed, the spread of a per-seed
difference (``sqrt(2 MS_resid)``), the 95% half-width at 3 and 5 seeds and the seeds that
give 80% power for each gap the paper reports (paired t, ``seeds - 1`` degrees of freedom).
"""

from __future__ import annotations

import argparse
import math

import numpy as np
from scipy import stats as scipy_stats

from codesign.report.collect import from_records
from codesign.report.stats import LEVEL, POWER, labelled_rows, paper_gaps


def seeds_for(spread: float, gap: float) -> int:
    """The fewest paired seeds (at least 2) for ``POWER`` to resolve ``gap`` at ``LEVEL``."""
    def enough(n: int) -> bool:
        t = scipy_stats.t.ppf((1 + LEVEL) / 2, n - 1) + scipy_stats.t.ppf(POWER, n - 1)
        return n >= (t * spread / gap) ** 2

    return next(n for n in range(2, 100_000) if enough(n))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--records", default="results")
    parser.add_argument("--budget", type=int, default=100)
    args = parser.parse_args()
    results = [r for r in from_records(args.records).results
               if r.budget == args.budget and r.taskset == "quick"]
    for table, fixed in (("Table 1", False), ("Table 2", True)):
        rows = [(label, runs) for label, runs in labelled_rows(results)
                if (runs[0].fingers is not None) == fixed]
        seeds = sorted(set.intersection(*({r.seed for r in runs} for _, runs in rows)))
        values = np.array([[np.mean([r.test["overall"] for r in runs if r.seed == s])
                            for s in seeds] for _, runs in rows])
        n_rows, n_seeds = values.shape
        grand = values.mean()
        row_effect = values.mean(axis=1, keepdims=True) - grand
        seed_effect = values.mean(axis=0, keepdims=True) - grand
        resid = values - grand - row_effect - seed_effect
        ms_seed = n_rows * float(np.sum(seed_effect ** 2)) / (n_seeds - 1)
        ms_resid = float(np.sum(resid ** 2)) / ((n_rows - 1) * (n_seeds - 1))
        f = ms_seed / ms_resid
        p = scipy_stats.f.sf(f, n_seeds - 1, (n_rows - 1) * (n_seeds - 1))
        share = max(0.0, (ms_seed - ms_resid) / n_rows)
        share /= share + ms_resid
        spread = math.sqrt(2 * ms_resid)
        print(f"{table}, budget {args.budget}: {n_rows} rows x seeds {seeds}")
        for (label, _), row in zip(rows, values, strict=True):
            print(f"  {label:<18} " + "  ".join(f"{v:.2f}" for v in row))
        print(f"  seeds: F = {f:.2f} (p = {p:.3f}); the seed carries {share:.0%} of the variance "
              f"not between rows; a per-seed difference spreads by {spread:.3f}")
        t = {n: scipy_stats.t.ppf((1 + LEVEL) / 2, n - 1) for n in (3, 5)}
        halves = ", ".join(f"±{t[n] * spread / math.sqrt(n):.2f} with {n}" for n in t)
        print(f"  paired {LEVEL:.0%} half-width: {halves} seeds")
        for claim, gap in paper_gaps([r for _, runs in rows for r in runs]):
            need = seeds_for(spread, gap) if gap > 0 else "- (the paper's means do not order them)"
            print(f"  {claim}: the paper's gap {gap:+.2f}, paired seeds for {POWER:.0%} "
                  f"power: {need}")


if __name__ == "__main__":
    main()
