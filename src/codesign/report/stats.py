"""A statistical statement for each ordering the paper claims: a seeded percentile
bootstrap confidence interval of the difference between two groups of runs.

The claims (Pan et al. 2021): on novel objects LABO > BO > CMA-ES > uniform sampling
(Table 1, read for the paper's settings and for ours), LABO's hands are the cheapest
(its text), and 3 or 4 fingers do best (Table 2). Each side of a comparison is the runs
of one row (one run: one value, its best design's), resampled with replacement on its own.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from codesign.report.collect import RunResult
from codesign.report.tables import METHODS, split_setups

RESAMPLES = 10_000
LEVEL = 0.95
SEED = 0
MIN_RUNS = 2  # a side of one run has no spread to resample
SUCCESS, COST = "novel success", "cost (lower)"  # the measures compared

# Table 1's chain, with the paper's settings and with ours: each method beats the next.
ORDERS = (("labo_paper", "bo_paper", "cmaes_paper", "uniform"), ("labo", "bo", "cmaes", "uniform"))
CHEAPEST = (("labo_paper", ("bo_paper", "cmaes_paper", "uniform")),
            ("labo", ("bo", "cmaes", "uniform")))
BEST_FINGERS, OTHER_FINGERS = (3, 4), (2, 5, 6)


def bootstrap_difference(a: Sequence[float], b: Sequence[float], resamples: int = RESAMPLES,
                         level: float = LEVEL, seed: int = SEED) -> tuple[float, float, float]:
    """``mean(a) - mean(b)`` and its percentile bootstrap interval at ``level``.

    Each of ``a`` and ``b`` is resampled with replacement, independently, ``resamples``
    times with ``numpy.random.default_rng(seed)``.

    Raises:
        ValueError: an empty side, ``resamples`` below 1, or ``level`` outside (0, 1).
    """
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.size == 0 or b.size == 0:
        raise ValueError(f"both sides need runs (got {a.size} and {b.size})")
    if resamples < 1:
        raise ValueError(f"resamples must be >= 1, got {resamples}")
    if not 0 < level < 1:
        raise ValueError(f"level must be in (0, 1), got {level}")
    rng = np.random.default_rng(seed)
    means_a = a[rng.integers(0, a.size, (resamples, a.size))].mean(axis=1)
    means_b = b[rng.integers(0, b.size, (resamples, b.size))].mean(axis=1)
    low, high = np.quantile(means_a - means_b, [(1 - level) / 2, (1 + level) / 2])
    return float(a.mean() - b.mean()), float(low), float(high)


@dataclass(frozen=True)
class Comparison:
    """One claim put to the runs.

    Attributes:
        claim: what the paper says, e.g. ``LABO > BO``.
        measure: ``SUCCESS`` (on novel objects) or ``COST`` (morphology cost, lower is better).
        n_better, n_worse: runs on the side claimed better and on the other.
        difference: the claimed-better side's advantage (success: better - worse; cost:
            worse - better), so that the claim holds when it is above 0.
        low, high: its confidence interval (NaN with fewer than ``MIN_RUNS`` a side).
    """

    claim: str
    measure: str
    n_better: int
    n_worse: int
    difference: float
    low: float
    high: float

    @property
    def verdict(self) -> str:
        """``holds`` (interval above 0), ``reversed`` (below), ``not resolved`` (holds 0)."""
        if np.isnan(self.low):
            return f"too few runs (needs {MIN_RUNS} a side)"
        if self.low > 0:
            return "holds"
        return "reversed" if self.high < 0 else "not resolved"


def _compare(claim: str, measure: str, better: Sequence[RunResult],
             worse: Sequence[RunResult]) -> Comparison:
    def values(results: Sequence[RunResult]) -> list[float]:
        return [(-r.cost if measure == COST else r.test["overall"]) for r in results]

    a, b = sorted(values(better)), sorted(values(worse))  # the same resamples in any order
    if min(len(a), len(b)) < MIN_RUNS:
        difference, low, high = float(np.mean(a) - np.mean(b)), np.nan, np.nan
    else:
        difference, low, high = bootstrap_difference(a, b)
    return Comparison(claim, measure, len(a), len(b), difference, low, high)


def paper_claims(results: Sequence[RunResult]) -> list[Comparison]:
    """Every claim of which both sides have runs.

    Raises:
        ValueError: runs of several setups (task set, protocol, budget): compare them one
            setup at a time (``split_setups``).
    """
    setups = [label for label, _ in split_setups(results)]
    if len(setups) > 1:
        raise ValueError(f"the claims would compare runs of {len(setups)} setups "
                         f"({'; '.join(setups)}): split them with split_setups")
    free: dict[str, list[RunResult]] = {}
    fixed: dict[int, list[RunResult]] = {}
    for r in results:
        if r.fingers is None:
            free.setdefault(r.method, []).append(r)
        elif r.method == "labo":
            fixed.setdefault(r.fingers, []).append(r)
    pairs = [(SUCCESS, METHODS[a], METHODS[b], free.get(a), free.get(b))
             for order in ORDERS for a, b in zip(order, order[1:], strict=False)]
    pairs += [(COST, METHODS[a], METHODS[b], free.get(a), free.get(b))
              for a, others in CHEAPEST for b in others]
    pairs += [(SUCCESS, f"LABO {a} fingers", f"{b} fingers", fixed.get(a), fixed.get(b))
              for a in BEST_FINGERS for b in OTHER_FINGERS]
    return [_compare(f"{name_a} > {name_b}" if measure == SUCCESS
                     else f"{name_a} cheaper than {name_b}", measure, a, b)
            for measure, name_a, name_b, a, b in pairs if a and b]


def to_markdown(comparisons: Sequence[Comparison], title: str) -> str:
    """The comparisons as a markdown table under a level-3 heading."""
    level = f"{LEVEL:.0%}"
    lines = [f"### {title}", "",
             f"| Claim (paper) | Measure | Runs (claimed better) | Runs (other) | Difference | "
             f"{level} CI | Verdict |", "|" + " --- |" * 7]
    for c in comparisons:
        interval = "-" if np.isnan(c.low) else f"[{c.low:+.2f}, {c.high:+.2f}]"
        lines.append(f"| {c.claim} | {c.measure} | {c.n_better} | {c.n_worse} | "
                     f"{c.difference:+.2f} | {interval} | {c.verdict} |")
    return "\n".join(lines)


def to_text(comparisons: Sequence[Comparison], title: str) -> str:
    """The comparisons in fixed-width columns, for the terminal."""
    rows = [(c.claim, c.measure, f"{c.n_better} v {c.n_worse}", f"{c.difference:+.2f}",
             "-" if np.isnan(c.low) else f"[{c.low:+.2f}, {c.high:+.2f}]", c.verdict)
            for c in comparisons]
    header = ("Claim (paper)", "Measure", "Runs", "Difference", f"{LEVEL:.0%} CI", "Verdict")
    widths = [max(len(r[i]) for r in (header, *rows)) for i in range(len(header))]
    fmt = "  ".join(f"{{:<{w}}}" for w in widths)
    return "\n".join([title, fmt.format(*header), *(fmt.format(*r) for r in rows)])
