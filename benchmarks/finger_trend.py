"""Table 2 read two more ways than the report's unpaired claims (exploratory: chosen after
seeing the budget-100 means, docs/results.md).

    .venv/bin/python benchmarks/finger_trend.py [--records results/fingers] [--budget 100]

Prints, over the finished LABO fixed-finger records of one budget:
* the least-squares slope of novel success on the finger count, with its 95% t interval
  (runs - 2 degrees of freedom), and Spearman's rho;
* each of the paper's finger claims (3 and 4 fingers above 2, 5 and 6) paired by seed
  (a seed's runs start from the same designs), as a t interval of the mean per-seed
  difference at 95% and Bonferroni-corrected for the six claims.
"""

from __future__ import annotations

import argparse

from scipy import stats as scipy_stats

from codesign.report.stats import BEST_FINGERS, LEVEL, OTHER_FINGERS, mean_interval
from codesign.results.record import find


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--records", default="results/fingers")
    parser.add_argument("--budget", default="100")
    args = parser.parse_args()
    success = {(int(r.meta["tags"]["fingers"]), int(r.meta["tags"]["seed"])):
               r.meta["final"]["test_success"]["overall"]
               for r in find(args.records)
               if r.meta["status"] == "FINISHED" and r.meta["tags"]["budget"] == args.budget}
    fingers, values = zip(*((n, v) for (n, _), v in sorted(success.items())), strict=True)
    fit = scipy_stats.linregress(fingers, values)
    half = scipy_stats.t.ppf((1 + LEVEL) / 2, len(values) - 2) * fit.stderr
    rho = scipy_stats.spearmanr(fingers, values).statistic
    print(f"{len(values)} runs: novel success {fit.slope:+.3f} per finger, {LEVEL:.0%} t "
          f"interval [{fit.slope - half:+.3f}, {fit.slope + half:+.3f}], p = {fit.pvalue:.3f}; "
          f"Spearman rho {rho:.2f}")
    claims = [(a, b) for a in BEST_FINGERS for b in OTHER_FINGERS]
    corrected = 1 - (1 - LEVEL) / len(claims)
    for a, b in claims:
        seeds = sorted(s for n, s in success if n == a and (b, s) in success)
        diffs = [success[(a, s)] - success[(b, s)] for s in seeds]
        if len(diffs) < 2:
            continue
        mean, low, high = mean_interval(diffs)
        _, low_c, high_c = mean_interval(diffs, level=corrected)
        print(f"{a} > {b} fingers, paired over seeds {seeds}: {mean:+.2f}, {LEVEL:.0%} "
              f"[{low:+.2f}, {high:+.2f}], Bonferroni {corrected:.1%} [{low_c:+.2f}, "
              f"{high_c:+.2f}]; per seed {', '.join(f'{d:+.2f}' for d in diffs)}")


if __name__ == "__main__":
    main()
