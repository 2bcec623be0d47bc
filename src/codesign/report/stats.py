"""A statistical statement for each ordering the paper claims: a Welch t confidence
interval of the difference between two groups of runs, a paired t interval of their
difference seed by seed, the paired test's p and Holm's step-down adjustment of those p
over the claims of one table.

The claims (Pan et al. 2021): on novel objects LABO > BO > CMA-ES > uniform sampling
(Table 1, read for the paper's settings and for ours), LABO's hands are the cheapest
(its text), and 3 or 4 fingers do best (Table 2). Each side of a comparison is the runs
of one row (one run: one value, its best design's), a sample of its own variance. A
seed fixes every trial's perturbations and the uniform initial designs, so the runs of
one seed face the same draws and the paired interval removes what they share
(``seed_blocks`` measures that share). The paired verdict is the primary one from budget
200 on, the Welch one at budget 100; Holm's adjustment is a check beside it. Why these
tests and not a bootstrap, with the measurements behind the choice: docs/records.md.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np
from scipy import stats as scipy_stats

from codesign.app.ledger import PAPER_SELECTION
from codesign.report.collect import RunResult
from codesign.report.tables import (
    METHODS,
    PAPER_TABLE1,
    PAPER_TABLE2,
    method_order,
    split_setups,
)

LEVEL = 0.95
MIN_RUNS = 2  # a side of one run has no variance to estimate
SUCCESS, COST = "novel success", "cost (lower)"  # the measures compared

# Table 1's chain, with the paper's settings and with ours: each method beats the next.
ORDERS = (("labo_paper", "bo_paper", "cmaes_paper", "uniform"), ("labo", "bo", "cmaes", "uniform"))
CHEAPEST = (("labo_paper", ("bo_paper", "cmaes_paper", "uniform")),
            ("labo", ("bo", "cmaes", "uniform")))
BEST_FINGERS, OTHER_FINGERS = (3, 4), (2, 5, 6)
PEERS = ("tpe", "ngopt")  # other libraries' methods: never the reference of ``against_best``
POWER = 0.80  # the chance of resolving a true gap that ``Resolution.seeds_for`` plans for
FIRM_DOF = 6  # degrees of freedom below which a pooled spread is flagged as a rough guess
SHOWN_SEEDS = (3, 5, 10, 20)  # seeds a side at which ``resolution_markdown`` gives the width
_MOST_SEEDS = 100_000  # where ``Resolution.seeds_for`` stops looking


def _t_interval(centre: float, samples: Sequence[np.ndarray],
                level: float) -> tuple[float, float]:
    """``centre ± t se``: ``se² = Σ var/n`` over the samples (each one's sample variance,
    ddof 1, and size), ``t`` Student's at ``level`` with the Welch-Satterthwaite degrees
    of freedom. Every variance 0: the interval is ``centre`` itself."""
    parts = [(float(np.var(x, ddof=1)) / x.size, x.size) for x in samples]
    se2 = sum(v for v, _ in parts)
    if se2 == 0:
        return centre, centre
    dof = se2 ** 2 / sum(v ** 2 / (n - 1) for v, n in parts)
    half = float(scipy_stats.t.ppf((1 + level) / 2, dof)) * math.sqrt(se2)
    return centre - half, centre + half


def _checked(values: Sequence[float], level: float, what: str) -> np.ndarray:
    x = np.asarray(values, dtype=float)
    if x.size < MIN_RUNS:
        raise ValueError(f"{what} needs at least {MIN_RUNS} runs (got {x.size})")
    if not 0 < level < 1:
        raise ValueError(f"level must be in (0, 1), got {level}")
    return x


def welch_difference(a: Sequence[float], b: Sequence[float],
                     level: float = LEVEL) -> tuple[float, float, float]:
    """``mean(a) - mean(b)`` and its Welch t interval at ``level`` (each side's own
    sample variance, ddof 1).

    Raises:
        ValueError: a side of fewer than ``MIN_RUNS`` values, or ``level`` outside (0, 1).
    """
    a, b = _checked(a, level, "a side"), _checked(b, level, "a side")
    difference = float(a.mean() - b.mean())
    return (difference, *_t_interval(difference, [a, b], level))


def t_test_p(values: Sequence[float]) -> float:
    """The two-sided p of Student's one-sample t test that ``values`` have mean 0
    (size - 1 degrees of freedom). Every value equal: 0 where they are not 0, else 1.

    Raises:
        ValueError: fewer than ``MIN_RUNS`` values.
    """
    x = _checked(values, LEVEL, "a t test")
    mean, sd = float(x.mean()), float(x.std(ddof=1))
    if sd == 0:
        return 0.0 if mean != 0 else 1.0
    t = mean / (sd / math.sqrt(x.size))
    return float(2 * scipy_stats.t.sf(abs(t), x.size - 1))


def holm(p_values: Sequence[float]) -> list[float]:
    """Holm's step-down adjustment, in the order given: the i-th smallest of m p values
    becomes ``max over j <= i of min(1, (m - j + 1) p_(j))``. Rejecting each adjusted p
    below alpha keeps the chance of any false rejection among the m at most alpha."""
    order = sorted(range(len(p_values)), key=lambda i: p_values[i])
    adjusted, running = [0.0] * len(p_values), 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (len(p_values) - rank) * p_values[i]))
        adjusted[i] = running
    return adjusted


def mean_interval(values: Sequence[float], level: float = LEVEL) -> tuple[float, float, float]:
    """``mean(values)`` and its Student t interval at ``level`` (of paired differences,
    say).

    Raises:
        ValueError: fewer than ``MIN_RUNS`` values, or ``level`` outside (0, 1).
    """
    x = _checked(values, level, "a mean")
    mean = float(x.mean())
    return (mean, *_t_interval(mean, [x], level))


@dataclass(frozen=True)
class Comparison:
    """One claim put to the runs.

    Attributes:
        claim: what the paper says, e.g. ``LABO > BO``.
        measure: ``SUCCESS`` (on novel objects) or ``COST`` (morphology cost, lower is better).
        n_better, n_worse: runs on the side claimed better and on the other.
        difference: the claimed-better side's advantage (success: better - worse; cost:
            worse - better), so that the claim holds when it is above 0.
        low, high: its Welch confidence interval (NaN with fewer than ``MIN_RUNS`` a side).
        seeds: the seeds with runs on both sides.
        paired, paired_low, paired_high: the mean over those seeds of the per-seed
            advantage (a side's runs of one seed averaged), and its t interval (NaN with
            fewer than ``MIN_RUNS`` seeds).
        paired_p: the two-sided p of that paired t test (NaN with fewer than ``MIN_RUNS``
            seeds).
        holm_p, family: ``paired_p`` adjusted by Holm's step-down over the ``family``
            claims of its table that have a ``paired_p`` (``paper_claims`` sets them).
    """

    claim: str
    measure: str
    n_better: int
    n_worse: int
    difference: float
    low: float
    high: float
    seeds: int = 0
    paired: float = float("nan")
    paired_low: float = float("nan")
    paired_high: float = float("nan")
    paired_p: float = float("nan")
    holm_p: float = float("nan")
    family: int = 0

    @property
    def verdict(self) -> str:
        """``holds`` (the Welch interval above 0), ``reversed`` (below), ``not resolved``
        (holds 0)."""
        return _verdict(self.low, self.high, f"too few runs (needs {MIN_RUNS} a side)")

    @property
    def paired_verdict(self) -> str:
        """The verdict of the paired interval."""
        return _verdict(self.paired_low, self.paired_high,
                        f"too few seeds (needs {MIN_RUNS} on both sides)")

    @property
    def holm_verdict(self) -> str:
        """The paired verdict at the family's level: ``holds`` or ``reversed`` (by the
        paired difference's sign) where ``holm_p < 1 - LEVEL``, else ``not resolved``."""
        if np.isnan(self.holm_p):
            return f"too few seeds (needs {MIN_RUNS} on both sides)"
        if self.holm_p >= 1 - LEVEL:
            return "not resolved"
        return "holds" if self.paired > 0 else "reversed"


def _verdict(low: float, high: float, too_few: str) -> str:
    if np.isnan(low):
        return too_few
    if low > 0:
        return "holds"
    return "reversed" if high < 0 else "not resolved"


def _groups(results: Sequence[RunResult]) -> tuple[dict[str, list[RunResult]],
                                                     dict[int, list[RunResult]]]:
    """The runs by row: free finger count by method, LABO's fixed counts by finger count."""
    free: dict[str, list[RunResult]] = {}
    fixed: dict[int, list[RunResult]] = {}
    for r in results:
        if r.fingers is None:
            free.setdefault(r.method, []).append(r)
        elif r.method == "labo":
            fixed.setdefault(r.fingers, []).append(r)
    return free, fixed


def labelled_rows(results: Sequence[RunResult]) -> list[tuple[str, list[RunResult]]]:
    """The rows of Table 1 (free finger counts, by method, in its order) and Table 2
    (LABO's fixed counts), each with its label (``LABO (paper)``, ``LABO 3 fingers``)."""
    free, fixed = _groups(results)
    rows = [(METHODS.get(m, m), free[m]) for m in sorted(free, key=method_order)]
    return rows + [(f"LABO {n} fingers", runs) for n, runs in sorted(fixed.items())]


@dataclass(frozen=True)
class SeedBlock:
    """One table's rows x the seeds all of them ran, as a two-way ANOVA without
    interaction (novel success = mean + row + seed + residual).

    Attributes:
        table: ``Table 1`` (free finger count) or ``Table 2`` (LABO's fixed counts).
        values: novel success, shape (rows, seeds); a row's runs of one seed averaged.
        seeds: the seeds, in the columns' order.
    """

    table: str
    values: np.ndarray
    seeds: tuple[int, ...]

    def _parts(self) -> tuple[float, float]:
        """The seeds' and the residual sums of squares."""
        x = self.values
        seed = x.mean(axis=0) - x.mean()
        resid = x - x.mean(axis=1, keepdims=True) - x.mean(axis=0, keepdims=True) + x.mean()
        return x.shape[0] * float(np.sum(seed ** 2)), float(np.sum(resid ** 2))

    @property
    def resid_dof(self) -> int:
        return (self.values.shape[0] - 1) * (self.values.shape[1] - 1)

    @property
    def resid_ss(self) -> float:
        return self._parts()[1]

    @property
    def seed_share(self) -> float:
        """The seed's share of the variance that is not between rows (the intra-seed
        correlation: ``s / (s + MS_resid)``, ``s = max(0, (MS_seed - MS_resid) / rows)``)."""
        rows, seeds = self.values.shape
        ms_seed, ms_resid = self._parts()[0] / (seeds - 1), self.resid_ss / self.resid_dof
        if ms_resid == 0:
            return 1.0 if ms_seed > 0 else 0.0
        between = max(0.0, (ms_seed - ms_resid) / rows)
        return between / (between + ms_resid)


def seed_blocks(results: Sequence[RunResult]) -> list[SeedBlock]:
    """Per table, its rows of ``MIN_RUNS`` or more runs on the seeds all of them ran, where
    that makes 2 rows and ``MIN_RUNS`` seeds or more."""
    free, fixed = _groups(results)
    blocks = []
    for table, rows in (("Table 1", free.values()), ("Table 2", fixed.values())):
        rows = [runs for runs in rows if len(runs) >= MIN_RUNS]
        if len(rows) < 2:
            continue
        seeds = sorted(set.intersection(*({r.seed for r in runs} for runs in rows)))
        if len(seeds) < MIN_RUNS:
            continue
        values = np.array([[np.mean([r.test["overall"] for r in runs if r.seed == s])
                            for s in seeds] for runs in rows])
        blocks.append(SeedBlock(table, values, tuple(seeds)))
    return blocks


@dataclass(frozen=True)
class Resolution:
    """How far apart two methods must be for a given number of seeds to tell them apart.

    Attributes:
        spread: the pooled standard deviation over seeds of the runs' novel success (each
            row's sample variance, weighted by its runs - 1).
        rows: rows with 2 or more runs that it pools.
        runs: their runs.
        blocks: the tables' ``seed_blocks``, for the paired figures (none: NaN).
    """

    spread: float
    rows: int
    runs: int
    blocks: tuple[SeedBlock, ...] = ()

    @property
    def dof(self) -> int:
        """The pooled spread's degrees of freedom: ``runs - rows``."""
        return self.runs - self.rows

    @property
    def paired_spread(self) -> float:
        """The standard deviation of one seed's difference between two rows,
        ``sqrt(2 MS_resid)``, the residual mean square pooled over ``blocks``."""
        dof = sum(b.resid_dof for b in self.blocks)
        return math.sqrt(2 * sum(b.resid_ss for b in self.blocks) / dof) if dof else np.nan

    def paired_half_width(self, seeds: int) -> float:
        """The half-width of the ``LEVEL`` paired interval over ``seeds`` seeds:
        ``t paired_spread / sqrt(seeds)``, Student's ``t`` at ``seeds - 1``."""
        return float(scipy_stats.t.ppf((1 + LEVEL) / 2, seeds - 1)) * self.paired_spread / \
            math.sqrt(seeds)

    def paired_seeds_for(self, gap: float) -> int | None:
        """The fewest seeds (at least ``MIN_RUNS``) for a ``POWER`` chance that the paired
        interval excludes 0 when the true difference is ``gap`` (> 0): ``n >= ((t_level
        + t_power) paired_spread / gap)^2``, ``t`` at ``n - 1``; None without blocks."""
        if np.isnan(self.paired_spread):
            return None

        def enough(n: int) -> bool:
            t = scipy_stats.t.ppf((1 + LEVEL) / 2, n - 1) + scipy_stats.t.ppf(POWER, n - 1)
            return n >= (t * self.paired_spread / gap) ** 2

        return next((n for n in range(MIN_RUNS, _MOST_SEEDS) if enough(n)), _MOST_SEEDS)

    def half_width(self, seeds: int) -> float:
        """The half-width of the ``LEVEL`` interval of a difference of two means of
        ``seeds`` runs each: ``t sqrt(2 / seeds) spread``, Student's ``t`` with
        ``2 (seeds - 1)`` degrees of freedom (the spread on both sides)."""
        return _t((1 + LEVEL) / 2, seeds) * self.spread * math.sqrt(2 / seeds)

    def seeds_for(self, gap: float) -> int:
        """The fewest seeds a side (at least ``MIN_RUNS``) for a ``POWER`` chance that the
        interval excludes 0 when the true difference is ``gap`` (> 0):
        ``n >= 2 (t_level + t_power)^2 spread^2 / gap^2``, ``t`` at ``2 (n - 1)`` degrees
        of freedom."""
        def enough(n: int) -> bool:
            return n >= 2 * ((_t((1 + LEVEL) / 2, n) + _t(POWER, n)) * self.spread / gap) ** 2

        return next((n for n in range(MIN_RUNS, _MOST_SEEDS) if enough(n)), _MOST_SEEDS)


def _t(p: float, seeds: int) -> float:
    """Student's ``t`` quantile ``p`` for two sides of ``seeds`` runs (``2 (seeds - 1)``
    degrees of freedom)."""
    return float(scipy_stats.t.ppf(p, 2 * (seeds - 1)))


def resolution(results: Sequence[RunResult]) -> Resolution | None:
    """The seeds' resolution of one setup's runs; None when no row has 2 runs."""
    free, fixed = _groups(results)
    rows = [[r.test["overall"] for r in runs] for runs in (*free.values(), *fixed.values())
            if len(runs) >= MIN_RUNS]
    if not rows:
        return None
    runs = sum(len(row) for row in rows)
    squares = sum((len(row) - 1) * float(np.var(row, ddof=1)) for row in rows)
    return Resolution(math.sqrt(squares / (runs - len(rows))), len(rows), runs,
                      tuple(seed_blocks(results)))


def paper_gaps(results: Sequence[RunResult]) -> list[tuple[str, float]]:
    """``(claim, the paper's own difference in overall novel success)`` for each success
    claim that has a table among ``results`` (Table 1: free finger counts; Table 2: LABO's
    fixed ones)."""
    free, fixed = _groups(results)
    chain = ORDERS[1]  # the paper's methods, by the names of its Table 1
    gaps = []
    if free:
        gaps += [(f"{METHODS[a]} > {METHODS[b]}",
                  PAPER_TABLE1[a]["overall"][0] - PAPER_TABLE1[b]["overall"][0])
                 for a, b in zip(chain, chain[1:], strict=False)]
    if fixed:
        gaps += [(f"LABO {a} fingers > {b} fingers",
                  PAPER_TABLE2[a]["overall"][0] - PAPER_TABLE2[b]["overall"][0])
                 for a in BEST_FINGERS for b in OTHER_FINGERS]
    return gaps


def resolution_markdown(res: Resolution, gaps: Sequence[tuple[str, float]]) -> str:
    """The resolution as a paragraph and a table of the seeds each paper gap needs."""
    widths = ", ".join(f"±{res.half_width(n):.2f} with {n}" for n in SHOWN_SEEDS)
    rough = (f" That is a rough guess: a spread from under {FIRM_DOF} degrees of freedom can be "
             f"several times too small or too large, and so can every figure below."
             if res.dof < FIRM_DOF else "")
    rows = f"{res.rows} row{'s' * (res.rows != 1)}"
    text = (f"Seeds and resolution: the best designs' novel success spreads over seeds by "
            f"σ = {res.spread:.2f} (pooled over the {rows} with {MIN_RUNS} or more "
            f"runs, {res.runs} runs, {res.dof} degree{'s' * (res.dof != 1)} of freedom).{rough} "
            f"At that spread a {LEVEL:.0%} interval of a difference "
            f"of two rows' means is about tσ√(2/n) wide either side, n seeds a side "
            f"(Student's t at 2(n - 1) degrees of freedom): {widths}.")
    if res.blocks:
        shares = ", ".join(f"{b.seed_share:.0%} in {b.table} ({b.values.shape[0]} rows x "
                           f"seeds {', '.join(map(str, b.seeds))})" for b in res.blocks)
        paired = ", ".join(f"±{res.paired_half_width(n):.2f} with {n}" for n in SHOWN_SEEDS)
        text += (f" Paired by seed (the primary test from budget 200 on): the seed "
                     f"carries {shares} of the variance of novel success that is not between "
                     f"rows (a two-way ANOVA without interaction); a per-seed difference of "
                     f"two rows spreads by σd = {res.paired_spread:.2f} (the residual mean "
                     f"square, pooled, times 2, square-rooted), so a paired {LEVEL:.0%} "
                     f"interval over n seeds is about tσd/√n wide either side (t at n - 1): "
                     f"{paired}.")
    text += (f" The seeds (a side, and paired) that give a chance of {POWER:.0%} to resolve "
             f"the gap the paper itself reports:")
    lines = [text, "", "| Claim (paper) | Paper's gap | Seeds a side | Seeds, paired |",
             "| --- | --- | --- | --- |"]
    for claim, gap in gaps:
        if gap > 0:
            paired_need = res.paired_seeds_for(gap)
            need = f"{res.seeds_for(gap)} | {'-' if paired_need is None else paired_need}"
        else:
            need = "- (the paper's means do not order them) | -"
        lines.append(f"| {claim} | {gap:+.2f} | {need} |")
    return "\n".join(lines)


@dataclass(frozen=True)
class Selection:
    """One row's runs with both choices of best design tried on the novel objects.

    Attributes:
        label: the row (a method, a finger count, or ``All``).
        runs: runs that chose by score (``best_by=score``) with a ``success`` retest;
            same: of them, where both rules chose the same.
        by_score, by_success: mean novel success of the design of highest training score
            (the run's own) and of highest training success.
        low, high: the ``LEVEL`` t interval of the mean paired difference
            (success - score) over the runs (NaN with fewer than ``MIN_RUNS``).
    """

    label: str
    runs: int
    same: int
    by_score: float
    by_success: float
    low: float
    high: float


def selections(results: Sequence[RunResult]) -> list[Selection]:
    """Per row with retested runs, then ``All``: what choosing by training success instead
    of by score gives on novel objects, paired run by run over the runs that chose by
    score ([] when none of them is retested)."""
    rows = [(label, [r for r in runs if r.best_by == PAPER_SELECTION and "success" in r.retested])
            for label, runs in labelled_rows(results)]
    rows = [(label, runs) for label, runs in rows if runs]
    if not rows:
        return []
    out = []
    for label, group in [*rows, ("All", [r for _, runs in rows for r in runs])]:
        score = np.array([r.test["overall"] for r in group])
        success = np.array([r.retested["success"]["test_success"]["overall"] for r in group])
        low = high = np.nan
        if len(group) >= MIN_RUNS:  # paired: the mean of the runs' differences
            _, low, high = mean_interval(success - score)
        same = sum(bool(r.retested["success"]["same_as_final"]) for r in group)
        out.append(Selection(label, len(group), same, float(score.mean()),
                             float(success.mean()), low, high))
    return out


def _interval(low: float, high: float) -> str:
    """``[-0.11, +0.17]``, or ``-`` where there is none (NaN)."""
    return "-" if np.isnan(low) else f"[{low:+.2f}, {high:+.2f}]"


def selection_markdown(rows: Sequence[Selection]) -> str:
    """The rows as a markdown table."""
    lines = ["| Row | Runs | Same design | Novel success, by score | by training success | "
             f"Difference | {LEVEL:.0%} CI |", "|" + " --- |" * 7]
    for r in rows:
        lines.append(f"| {r.label} | {r.runs} | {r.same} | {r.by_score:.2f} | "
                     f"{r.by_success:.2f} | {r.by_success - r.by_score:+.2f} | "
                     f"{_interval(r.low, r.high)} |")
    return "\n".join(lines)


def _compare(claim: str, measure: str, better: Sequence[RunResult],
             worse: Sequence[RunResult]) -> Comparison:
    def value(r: RunResult) -> float:
        return -r.cost if measure == COST else r.test["overall"]

    a, b = [value(r) for r in better], [value(r) for r in worse]
    if min(len(a), len(b)) < MIN_RUNS:
        difference, low, high = float(np.mean(a) - np.mean(b)), np.nan, np.nan
    else:
        difference, low, high = welch_difference(a, b)
    seeds, paired, p = _paired(better, worse, value)
    return Comparison(claim, measure, len(a), len(b), difference, low, high, seeds, *paired,
                      paired_p=p)


def _paired(a: Sequence[RunResult], b: Sequence[RunResult], value: Callable[[RunResult], float]
            ) -> tuple[int, tuple[float, float, float], float]:
    """``a - b`` paired by seed (a side's runs of one seed averaged): the seeds both ran,
    the mean difference with its ``LEVEL`` t interval, and the paired t test's two-sided p
    (interval and p NaN with fewer than ``MIN_RUNS`` seeds; the mean NaN with none)."""

    def by_seed(results: Sequence[RunResult]) -> dict[int, float]:
        seeds: dict[int, list[float]] = {}
        for r in results:
            seeds.setdefault(r.seed, []).append(value(r))
        return {seed: float(np.mean(v)) for seed, v in seeds.items()}

    seeds_a, seeds_b = by_seed(a), by_seed(b)
    diffs = [seeds_a[s] - seeds_b[s] for s in sorted(set(seeds_a) & set(seeds_b))]
    if len(diffs) >= MIN_RUNS:
        return len(diffs), mean_interval(diffs), t_test_p(diffs)
    return len(diffs), (float(np.mean(diffs)) if diffs else np.nan, np.nan, np.nan), np.nan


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
    free, fixed = _groups(results)
    pairs = [(SUCCESS, METHODS[a], METHODS[b], free.get(a), free.get(b))
             for order in ORDERS for a, b in zip(order, order[1:], strict=False)]
    pairs += [(COST, METHODS[a], METHODS[b], free.get(a), free.get(b))
              for a, others in CHEAPEST for b in others]
    pairs += [(SUCCESS, f"LABO {a} fingers", f"{b} fingers", fixed.get(a), fixed.get(b))
              for a in BEST_FINGERS for b in OTHER_FINGERS]
    claims = [_compare(f"{name_a} > {name_b}" if measure == SUCCESS
                       else f"{name_a} cheaper than {name_b}", measure, a, b)
              for measure, name_a, name_b, a, b in pairs if a and b]
    tested = [i for i, c in enumerate(claims) if not np.isnan(c.paired_p)]
    for i, p in zip(tested, holm([claims[i].paired_p for i in tested]), strict=True):
        claims[i] = replace(claims[i], holm_p=p, family=len(tested))
    return claims


@dataclass(frozen=True)
class Rival:
    """One Table 1 row against the reference: the best row of the project's own methods.

    Attributes:
        label, reference: the row and the reference (``TuRBO``).
        seeds: the seeds both ran.
        novel, novel_low, novel_high: the mean over those seeds of the row's novel success
            minus the reference's, and its ``LEVEL`` t interval (NaN with fewer than
            ``MIN_RUNS`` seeds).
        score, score_low, score_high: the same of the training score.
    """

    label: str
    reference: str
    seeds: int
    novel: float
    novel_low: float
    novel_high: float
    score: float
    score_low: float
    score_high: float

    @property
    def verdict(self) -> str:
        """On novel success: ``ahead`` (the interval above 0), ``behind`` (below), ``not
        resolved``."""
        held = _verdict(self.novel_low, self.novel_high,
                        f"too few seeds (needs {MIN_RUNS} on both sides)")
        return {"holds": "ahead", "reversed": "behind"}.get(held, held)


def against_best(results: Sequence[RunResult]) -> list[Rival]:
    """Each Table 1 row (free finger count) of one setup against the row of the project's
    methods (not ``PEERS``) with the highest mean novel success over ``MIN_RUNS`` or more
    runs, paired by seed; [] without such a row."""
    free, _ = _groups(results)
    own = [m for m in sorted(free, key=method_order)
           if m not in PEERS and len(free[m]) >= MIN_RUNS]
    if not own:
        return []
    best = max(own, key=lambda m: float(np.mean([r.test["overall"] for r in free[m]])))
    rivals = []
    for method in sorted(free, key=method_order):
        if method == best:
            continue
        seeds, novel, _ = _paired(free[method], free[best], lambda r: r.test["overall"])
        _, score, _ = _paired(free[method], free[best], lambda r: r.score)
        rivals.append(Rival(METHODS.get(method, method), METHODS.get(best, best), seeds,
                            *novel, *score))
    return rivals


def rivals_markdown(rivals: Sequence[Rival]) -> str:
    """The rows against the reference as a markdown table."""
    level = f"{LEVEL:.0%}"
    lines = [f"| Row | Against | Seeds paired | Novel success, difference | {level} CI | "
             f"Verdict | Training score, difference | {level} CI |", "|" + " --- |" * 8]
    for r in rivals:
        lines.append(f"| {r.label} | {r.reference} | {r.seeds} | {_signed(r.novel)} | "
                     f"{_interval(r.novel_low, r.novel_high)} | {r.verdict} | "
                     f"{_signed(r.score)} | {_interval(r.score_low, r.score_high)} |")
    return "\n".join(lines)


def to_markdown(comparisons: Sequence[Comparison], title: str) -> str:
    """The comparisons as a markdown table under a level-3 heading."""
    level = f"{LEVEL:.0%}"
    lines = [f"### {title}", "",
             f"| Claim (paper) | Measure | Runs (claimed better) | Runs (other) | Difference | "
             f"{level} CI, Welch | Verdict | Seeds paired | Paired difference | "
             f"{level} CI, paired | Verdict, paired | p, paired | p, Holm | "
             f"Verdict, Holm |", "|" + " --- |" * 14]
    for c in comparisons:
        lines.append(f"| {c.claim} | {c.measure} | {c.n_better} | {c.n_worse} | "
                     f"{c.difference:+.2f} | {_interval(c.low, c.high)} | {c.verdict} | "
                     f"{c.seeds} | {_signed(c.paired)} | "
                     f"{_interval(c.paired_low, c.paired_high)} | {c.paired_verdict} | "
                     f"{_p(c.paired_p)} | {_p(c.holm_p)} | {c.holm_verdict} |")
    return "\n".join(lines)


def _p(p: float) -> str:
    """Three significant digits (``0.0499``, so that one near 0.05 reads which side it is),
    ``<0.001``, or ``-`` where there is none (NaN)."""
    if np.isnan(p):
        return "-"
    return "<0.001" if p < 0.001 else f"{p:.3g}"


def _signed(x: float) -> str:
    return "-" if np.isnan(x) else f"{x:+.2f}"


def to_text(comparisons: Sequence[Comparison], title: str) -> str:
    """The comparisons in fixed-width columns, for the terminal."""
    rows = [(c.claim, c.measure, f"{c.n_better} v {c.n_worse}", f"{c.difference:+.2f}",
             _interval(c.low, c.high), c.verdict, str(c.seeds), _signed(c.paired),
             _interval(c.paired_low, c.paired_high), c.paired_verdict, _p(c.holm_p),
             c.holm_verdict)
            for c in comparisons]
    header = ("Claim (paper)", "Measure", "Runs", "Difference", f"{LEVEL:.0%} CI", "Verdict",
              "Seeds", "Paired", f"{LEVEL:.0%} CI", "Verdict", "p, Holm", "Verdict")
    widths = [max(len(r[i]) for r in (header, *rows)) for i in range(len(header))]
    fmt = "  ".join(f"{{:<{w}}}" for w in widths)
    return "\n".join([title, fmt.format(*header), *(fmt.format(*r) for r in rows)])
