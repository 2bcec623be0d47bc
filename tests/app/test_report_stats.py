"""The report's statistics, per-class tables and gallery, on synthetic run records whose
answers are known: Welch t intervals of the paper's orderings, success per complexity
class, each row's best hand re-rendered from the theta in its record; and the one-screen
description of a run in MLflow (made by the app, or loaded from a record)."""

from __future__ import annotations

import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from omegaconf import OmegaConf
from PIL import Image
from scipy import stats

from codesign.app.config import with_world
from codesign.app.ledger import Record
from codesign.design import reference_theta
from codesign.report import summary
from codesign.report.cli import main as report
from codesign.report.collect import LeftOut, RunResult, best_theta, from_records
from codesign.report.gallery import best_run, write_gallery
from codesign.report.pace import (
    PLANNED_BUDGET,
    PLANNED_SEEDS,
    pace_markdown,
    paces,
    spend_markdown,
    spends,
    write_spend,
)
from codesign.report.standing import standing_markdown
from codesign.report.stats import (
    Resolution,
    against_best,
    holm,
    mean_interval,
    paper_claims,
    paper_gaps,
    resolution,
    resolution_markdown,
    rivals_markdown,
    t_test_p,
    welch_difference,
)
from codesign.report.stats import to_markdown as claims_markdown
from codesign.report.tables import by_class, by_training, table1, to_markdown
from codesign.results.cli import main as results_cli
from codesign.results.describe import NOTE_TAG, of_record
from codesign.results.record import RunRecord, read
from codesign.results.store import find_run
from codesign.sim import film_grasp, load_taskset, picture_tasks
from codesign.sim.render import PICTURE_SIZE, render_hand

from .conftest import Store

BY_CLASS = {"low": 1.0, "medium": 0.5, "high": 0.0}


def write_record(root: Path, method: str, seed: int, overall: float, cost: float,
                 fingers: int | None = None, by_class: dict[str, float] | None = None) -> None:
    """A FINISHED record of budget 2 as the app leaves it, with the final evaluation given."""
    theta = tuple(map(float, reference_theta()))
    tags = {"method": method, "fingers": "free" if fingers is None else str(fingers),
            "seed": str(seed), "taskset": "smoke", "protocol": "fast", "budget": "2"}
    record_id = f"{method}-{tags['fingers']}-s{seed}"
    params = {"method": {"label": method, "name": method}, "fingers": fingers, "seed": seed,
              "taskset": {"name": "smoke", "path": None, "seed": 0, "world": {}},
              "protocol": {"name": "fast", "overrides": {}}, "budget": 2}
    tasks = {"train": [{"name": "power/a", "grasp_type": "power", "complexity": "low"},
                       {"name": "pinch/b", "grasp_type": "pinch", "complexity": "high"}],
             "test": [{"name": "power/c", "grasp_type": "power", "complexity": "low"}]}
    record = RunRecord.new(root / "synthetic" / record_id, record_id, name=record_id,
                           experiment="synthetic", params=params, tags=tags, config="",
                           inputs={}, tasks=tasks)
    batch = tuple(Record(evaluation=i, theta=theta, score=-float(i), cost=cost, rejection=None,
                         successes=(1, 0), success={"power": 0.5, "overall": 0.5})
                  for i in (1, 2))
    record.checkpoint([batch], None)
    record.save(status="FINISHED", final={
        "evaluation": 1, "score": -1.0 - seed, "train_success": 0.5, "cost": cost,
        "fingers": fingers or 3, "segments": [2, 2, 2], "n_segments": 6, "theta": list(theta),
        "test_success": {"power": overall, "pinch": overall, "lateral": overall,
                         "overall": overall},
        "test_by_class": by_class or BY_CLASS, "test_tasks": None})


@pytest.fixture(scope="module")
def records(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """LABO well above BO; CMA-ES equal to BO; uniform above CMA-ES; LABO cheapest;
    LABO with 3 fingers (2 runs) against 2 fingers (1 run)."""
    root = tmp_path_factory.mktemp("records")
    success = {"labo": [0.6, 0.7, 0.65, 0.55, 0.6], "bo": [0.1, 0.2, 0.15, 0.1, 0.2],
               "cmaes": [0.1, 0.2, 0.15, 0.1, 0.2], "uniform": [0.5, 0.6, 0.55, 0.5, 0.6]}
    for method, values in success.items():
        for seed, overall in enumerate(values):
            write_record(root, method, seed, overall, 1.0 if method == "labo" else 3.0,
                         by_class={"low": overall, "medium": overall / 2, "high": 0.0})
    for seed in (0, 1):
        write_record(root, "labo", seed, 0.5, 2.0, fingers=3)
    write_record(root, "labo", 0, 0.2, 1.0, fingers=2)
    return root


def test_welch_difference_has_the_known_answer() -> None:
    """a = 1, 2, 3 (variance 1) and b = 0, 2 (variance 2): se^2 = 1/3 + 2/2 = 4/3 and
    Welch-Satterthwaite dof = (4/3)^2 / ((1/3)^2 / 2 + 1^2 / 1) = 32/19; t(0.975, 32/19)
    = 5.1762 (scipy), so 1 +- 5.1762 x sqrt(4/3) = 1 +- 5.9770."""
    difference, low, high = welch_difference([1.0, 2.0, 3.0], [0.0, 2.0])
    assert difference == 1.0
    assert (low, high) == pytest.approx((1 - 5.9770, 1 + 5.9770), abs=1e-3)
    assert welch_difference([1.0, 1.0, 1.0], [0.0, 0.0]) == (1.0, 1.0, 1.0)
    mean, low, high = mean_interval([0.1, 0.3])  # t(0.975, 1) = 12.706, se = 0.1
    assert mean == pytest.approx(0.2) and (low, high) == pytest.approx((0.2 - 1.2706,
                                                                        0.2 + 1.2706), abs=1e-3)
    with pytest.raises(ValueError, match="a side needs at least 2 runs"):
        welch_difference([1.0], [1.0, 2.0])
    with pytest.raises(ValueError, match="level must be in"):
        mean_interval([1.0, 2.0], level=1.0)


def test_welch_difference_resolves_no_difference_about_as_often_as_it_should() -> None:
    """Of 1,000 pairs of 3-run sides drawn from one distribution, the 95% interval
    excludes 0 in about 5% (a percentile bootstrap: 20%, benchmarks/intervals.py at commit
    b243c86)."""
    rng = np.random.default_rng(0)
    resolved = 0
    for _ in range(1000):
        _, low, high = welch_difference(rng.normal(0.3, 0.1, 3), rng.normal(0.3, 0.1, 3))
        resolved += low > 0 or high < 0
    assert 15 <= resolved <= 70


def test_the_paper_claims_get_their_verdicts(records: Path) -> None:
    results = from_records(records).results
    got = {c.claim: c for c in paper_claims(results)}
    assert got["LABO > BO"].verdict == "holds" and got["LABO > BO"].low > 0
    assert got["LABO > BO"].difference == pytest.approx(0.47)
    assert (got["LABO > BO"].n_better, got["LABO > BO"].n_worse) == (5, 5)
    assert got["BO > CMA-ES"].verdict == "not resolved"
    assert got["BO > CMA-ES"].low < 0 < got["BO > CMA-ES"].high
    assert got["CMA-ES > Uniform"].verdict == "reversed" and got["CMA-ES > Uniform"].high < 0
    cheaper = got["LABO cheaper than BO"]
    assert (cheaper.difference, cheaper.low, cheaper.high, cheaper.verdict) == (2.0, 2.0, 2.0,
                                                                               "holds")
    assert got["LABO 3 fingers > 2 fingers"].verdict.startswith("too few runs")
    assert "LABO (paper) > BO (paper)" not in got, "no runs of the paper's settings"
    assert "LABO 4 fingers > 2 fingers" not in got
    with pytest.raises(ValueError, match="would compare runs of 2 setups"):
        paper_claims([*results, replace(results[0], budget=3)])
    assert got["LABO > BO"].seeds == 5 and got["LABO > BO"].paired_verdict == "holds"
    assert got["LABO > BO"].paired == pytest.approx(0.47)
    assert got["CMA-ES > Uniform"].paired_verdict == "reversed"  # -0.40 at every seed
    assert got["LABO 3 fingers > 2 fingers"].seeds == 1
    assert got["LABO 3 fingers > 2 fingers"].paired_verdict.startswith("too few seeds")


def test_pairing_by_seed_resolves_a_gap_that_the_seeds_hide() -> None:
    """LABO 0.05 above BO at each seed, the seeds 0.4 apart: Welch's interval holds 0; the
    paired one (differences 0.04, 0.05, 0.06: mean 0.05 ± 4.303 x 0.01 / sqrt 3) does not,
    and a seed on one side only is left out of it."""
    base = {0: 0.1, 1: 0.5, 2: 0.9}
    labo = [RunResult(run_id=f"l{s}", experiment_id="0", method="labo", fingers=None, seed=s,
                      taskset="smoke", protocol="fast", budget=2, cost=1.0,
                      test={"overall": v + 0.04 + 0.01 * s}, curve=np.zeros(2))
            for s, v in base.items()]
    bo = [replace(r, run_id=f"b{r.seed}", method="bo", test={"overall": base[r.seed]})
          for r in labo] + [replace(labo[0], run_id="b9", method="bo", seed=9)]
    (claim,) = [c for c in paper_claims([*labo, *bo]) if c.claim == "LABO > BO"]
    assert claim.verdict == "not resolved" and claim.seeds == 3
    assert claim.paired == pytest.approx(0.05)
    half = 4.302653 * 0.01 / np.sqrt(3)
    assert (claim.paired_low, claim.paired_high) == pytest.approx((0.05 - half, 0.05 + half))
    assert claim.paired_verdict == "holds"


def test_holm_adjusts_the_paired_p_over_the_claims_of_a_table(records: Path) -> None:
    """Holm's known answer (0.01, 0.04, 0.03 -> 0.03, 0.06, 0.06: 3 x 0.01, then 2 x 0.03,
    then 0.04 raised to the running 0.06); the paired p is scipy's one-sample t test; the
    family is the claims with 2 or more paired seeds, and a claim that holds alone can
    fall to not resolved at the family's level."""
    assert holm([0.01, 0.04, 0.03]) == pytest.approx([0.03, 0.06, 0.06])
    assert holm([0.02, 0.3]) == pytest.approx([0.04, 0.3]) and holm([0.5, 0.9]) == [1.0, 1.0]
    assert holm([]) == []
    diffs = [0.5, 0.5, 0.5, 0.45, 0.4]
    assert t_test_p(diffs) == pytest.approx(stats.ttest_1samp(diffs, 0.0).pvalue)
    assert (t_test_p([0.4, 0.4]), t_test_p([0.0, 0.0])) == (0.0, 1.0)
    with pytest.raises(ValueError, match="a t test needs at least 2 runs"):
        t_test_p([0.1])
    claims = paper_claims(from_records(records).results)
    got = {c.claim: c for c in claims}
    tested = [c for c in claims if c.seeds >= 2]
    assert {c.family for c in tested} == {6} and len(tested) == 6
    assert [c.holm_p for c in tested] == pytest.approx(holm([c.paired_p for c in tested]))
    assert got["LABO > BO"].holm_verdict == "holds"
    assert got["BO > CMA-ES"].holm_p == 1.0 and got["BO > CMA-ES"].holm_verdict == "not resolved"
    assert got["CMA-ES > Uniform"].holm_verdict == "reversed"
    assert got["LABO 3 fingers > 2 fingers"].holm_verdict.startswith("too few seeds")
    assert np.isnan(got["LABO 3 fingers > 2 fingers"].holm_p)
    # three seeds 0.04, 0.05, 0.06 (LABO > BO and the three cost claims): p = 0.013 alone
    # holds; in a family of 6 it does not
    labo = [RunResult(run_id=f"l{s}", experiment_id="0", method="labo", fingers=None, seed=s,
                      taskset="smoke", protocol="fast", budget=2, cost=1.0,
                      test={"overall": 0.54 + 0.01 * s}, curve=np.zeros(2))
            for s in range(3)]
    others = [replace(r, run_id=f"{m}{r.seed}", method=m, cost=1.0 + 0.04 + 0.01 * r.seed,
                      test={"overall": 0.5}) for m in ("bo", "cmaes", "uniform") for r in labo]
    small = {c.claim: c for c in paper_claims([*labo, *others])}
    claim = small["LABO > BO"]
    assert claim.paired_verdict == "holds" and claim.paired_p == pytest.approx(0.0131, abs=1e-4)
    assert claim.family == 6 and claim.holm_verdict == "not resolved"
    assert claim.holm_p == pytest.approx(6 * claim.paired_p)  # the smallest p, times 6
    table = claims_markdown(list(small.values()), "Orderings")
    assert "| p, paired | p, Holm | Verdict, Holm |" in table
    assert f"| {claim.paired_p:.3g} | {claim.holm_p:.3g} | not resolved |" in table
    assert "| 0.0131 | 0.0784 | not resolved |" in table


def test_the_pace_of_each_row_from_the_seconds_its_runs_measured(records: Path) -> None:
    """Medians over a row's timed designs (untimed ones left out; CPU seconds where a
    design measured them, else wall seconds), core-hours spent, and the planned step at the
    median; a row with no timed design is left out."""
    timed = {"labo": [10.0, 30.0], "bo": [np.nan, 20.0]}
    results = [replace(r, seconds=np.array(timed.get(r.method, [np.nan, np.nan])))
               for r in from_records(records).results if r.fingers is None]
    bo, labo, everything = paces(results)
    assert (labo.label, labo.runs, labo.timed, labo.median) == ("LABO", 5, 10, 20.0)
    assert labo.spent == pytest.approx(5 * 40.0 / 3600)
    assert labo.planned == pytest.approx(PLANNED_SEEDS * PLANNED_BUDGET * 20.0 / 3600)
    assert (bo.label, bo.timed, bo.median) == ("BO", 5, 20.0)
    assert (everything.runs, everything.timed, everything.median) == (20, 15, 20.0)
    assert everything.planned == pytest.approx(labo.planned + bo.planned)
    assert (labo.measure, bo.measure) == ("wall", "wall")
    assert "| LABO | 5 | 10 | 20.0 | wall | 0.1 | 5.6 |" in pace_markdown([labo])
    assert paces([replace(r, seconds=np.full(2, np.nan)) for r in results]) == []
    # CPU seconds where a design measured them: LABO's first designs, and the All row says so
    cpu = [replace(r, cpu_seconds=np.array([4.0, np.nan])) if r.method == "labo" else r
           for r in results]
    bo, labo, everything = paces(cpu)
    assert (labo.median, labo.measure) == (17.0, "CPU for 5, wall for 5")
    assert labo.spent == pytest.approx(5 * 34.0 / 3600) and bo.measure == "wall"
    assert everything.measure == "CPU for 5, wall for 10"


def test_cost_against_quality_sums_each_run_and_says_how_it_was_measured(
        records: Path, tmp_path: Path) -> None:
    """A run's core-hours are its CPU seconds where every design measured them, else its
    wall seconds (the row then says wall); a row with a run that has neither is left out,
    and so are the setups below the largest budget."""
    results = [r for r in from_records(records).results if r.fingers is None]
    cpu = {"labo": [30.0, 6.0], "bo": [np.nan, 3.0]}
    results = [replace(r, seconds=np.array([3600.0, 3600.0]) if r.method != "uniform" else
                       np.array([np.nan, 1.0]), cpu_seconds=np.array(cpu.get(r.method,
                                                                          [9.0, 9.0])))
               for r in results]
    results = [replace(r, budget=200) for r in results]
    smaller = [replace(r, budget=100, run_id=f"{r.run_id}-100") for r in results]
    groups = [("budget 100", smaller), ("budget 200", results)]
    rows = {r.row: r for r in spends(groups)}
    assert set(rows) == {"LABO", "BO", "Uniform", "CMA-ES"}
    assert rows["LABO"].core_hours == (pytest.approx(36.0 / 3600),) * 5
    assert rows["LABO"].measure == "CPU" and rows["LABO"].setup == "budget 200"
    assert rows["BO"].measure == "wall" and rows["BO"].core_hours == (2.0,) * 5
    assert rows["Uniform"].measure == "CPU"  # untimed wall, measured CPU
    assert rows["LABO"].novel == tuple(r.test["overall"] for r in results if r.method == "labo")
    unknown = [replace(r, cpu_seconds=np.full(2, np.nan)) if r.method == "uniform" else r
               for r in results]
    assert "Uniform" not in {r.row for r in spends([("budget 200", unknown)])}
    mixed = [replace(r, cpu_seconds=np.full(2, np.nan)) if r.seed < 2 else r for r in results]
    assert {r.row: r.measure for r in spends([("budget 200", mixed)])}["LABO"] == \
        "CPU for 3, wall for 2"
    table = spend_markdown([rows["BO"]])
    assert table.splitlines()[2].startswith("| BO | budget 200 | 5 | 2.00 ± 0.00 | wall | ")
    picture = write_spend(list(rows.values()), tmp_path / "spend.png")
    assert Image.open(picture).size[0] > 0


def test_where_the_runs_stand_puts_every_run_in_its_row_and_seed(records: Path) -> None:
    """Finished runs show their novel success (a retest of another design in brackets),
    unfinished ones how far they came; a setup gets its own table; `-` where no run is."""
    results = [r for r in from_records(records).results if r.method in ("labo", "bo")]
    bo = next(r for r in results if r.method == "bo" and r.seed == 1)
    retested = replace(bo, retested={"success": {"same_as_final": False,
                                                 "test_success": {"overall": 0.45}}})
    results = [retested if r is bo else r for r in results if r.seed < 2]
    stopped = LeftOut("r9", "bo-free-s2", "table1", 1, bo.budget, "KILLED", "bo", None, 2,
                      bo.taskset, bo.protocol, bo.best_by)
    failed = replace(stopped, run_id="r8", status="FAILED", method="labo", fingers=5, seed=0)
    other = replace(stopped, run_id="r7", budget=bo.budget + 1)
    text = standing_markdown(results, [stopped, failed, other])
    first, second = text.split("\n\n### ")
    assert first.splitlines()[2:] == [
        "| Row | seed 0 | seed 1 | seed 2 |", "| --- | --- | --- | --- |",
        "| BO | 0.10 | 0.20 (0.45) | 1/2 |", "| LABO | 0.60 | 0.70 | - |",
        "| LABO 2 fingers | 0.20 | - | - |", "| LABO 3 fingers | 0.50 | 0.50 | - |",
        "| LABO 5 fingers | 1/2 failed | - | - |"]
    assert second.startswith(f"task set {bo.taskset}, protocol {bo.protocol}, budget 3")
    assert second.splitlines()[-1] == "| BO | 1/3 |"


def test_the_seeds_resolution_pools_the_rows_spread(records: Path) -> None:
    """Pooled over the rows with 2+ runs (LABO's 2-finger row has 1); the widths and the
    seeds a side follow Student's t at 2 (n - 1) degrees of freedom."""
    results = from_records(records).results
    rows = [[0.6, 0.7, 0.65, 0.55, 0.6], *[[0.1, 0.2, 0.15, 0.1, 0.2]] * 2,
            [0.5, 0.6, 0.55, 0.5, 0.6], [0.5, 0.5]]
    pooled = sum((len(r) - 1) * np.var(r, ddof=1) for r in rows) / sum(len(r) - 1 for r in rows)
    got = resolution(results)
    assert (got.rows, got.runs) == (5, 22) and got.spread == pytest.approx(np.sqrt(pooled))
    res = Resolution(0.15, 3, 9)
    assert res.half_width(5) == pytest.approx(2.30600 * 0.15 * np.sqrt(2 / 5), rel=1e-4)
    # n = 21 asks for 2 ((t(0.975, 40) + t(0.8, 40)) 0.15 / 0.13)^2 = 21.96 > 21 seeds,
    # n = 22 for 21.91 <= 22
    assert res.seeds_for(0.13) == 22
    assert res.seeds_for(1.0) == 2, "never fewer than a side needs to have a spread"
    gaps = dict(paper_gaps(results))
    assert gaps["LABO > BO"] == pytest.approx(0.13) and gaps["CMA-ES > Uniform"] == \
        pytest.approx(0.19)
    assert gaps["LABO 4 fingers > 6 fingers"] == pytest.approx(-0.06), "the paper's own Table 2"
    assert resolution(results[:1]) is None


def test_a_spread_from_few_degrees_of_freedom_is_flagged_as_a_rough_guess() -> None:
    gaps = [("LABO > BO", 0.13)]
    thin = resolution_markdown(Resolution(0.07, 1, 2), gaps)
    assert "over the 1 row with 2 or more runs, 2 runs, 1 degree of freedom). That is a " \
        "rough guess" in thin
    firm = resolution_markdown(Resolution(0.15, 3, 9), gaps)
    assert "9 runs, 6 degrees of freedom). At that spread" in firm and "rough" not in firm


def test_the_seed_blocks_split_the_spread_by_least_squares(records: Path) -> None:
    """Table 1's four rows x seeds 0-4 (Table 2 has one row of 2 runs: no block): the
    residual and seed sums of squares of rows + seeds, fitted by least squares here, give
    the paired spread, the seed's share and the paired seeds for a gap."""
    got = resolution(from_records(records).results)
    (block,) = got.blocks
    assert block.table == "Table 1" and block.seeds == (0, 1, 2, 3, 4)
    y = block.values.ravel()  # rows bo, cmaes, labo, uniform (the records' order)
    rows, seeds = np.indices(block.values.shape).reshape(2, -1)
    ones = np.ones_like(y)[:, None]
    by_row = np.hstack([ones, np.eye(4)[rows][:, 1:]])
    full = np.hstack([by_row, np.eye(5)[seeds][:, 1:]])

    def rss(design: np.ndarray) -> float:
        fitted = design @ np.linalg.lstsq(design, y, rcond=None)[0]
        return float(np.sum((y - fitted) ** 2))

    ms_resid, ms_seed = rss(full) / 12, (rss(by_row) - rss(full)) / 4
    assert got.paired_spread == pytest.approx(np.sqrt(2 * ms_resid))
    between = (ms_seed - ms_resid) / 4
    assert block.seed_share == pytest.approx(between / (between + ms_resid))
    assert got.paired_half_width(5) == pytest.approx(2.776445 * got.paired_spread / np.sqrt(5))
    need = got.paired_seeds_for(0.05)

    def enough(n: int) -> bool:
        t = stats.t.ppf(0.975, n - 1) + stats.t.ppf(0.8, n - 1)
        return n >= (t * got.paired_spread / 0.05) ** 2

    assert enough(need) and not enough(need - 1)
    assert Resolution(0.15, 3, 9).paired_seeds_for(0.1) is None


def test_success_per_complexity_class(records: Path) -> None:
    table = by_class(table1(from_records(records).results))
    rows = {row.key: row.ours for row in table.rows}
    assert rows["labo"]["low"] == pytest.approx((0.62, np.std([0.6, 0.7, 0.65, 0.55, 0.6],
                                                              ddof=1)))
    assert rows["labo"]["medium"][0] == pytest.approx(0.31)
    assert rows["bo"]["high"] == (0.0, 0.0) and rows["bo"]["overall"][0] == pytest.approx(0.15)


def test_what_the_search_saw_of_the_best_designs(records: Path) -> None:
    """The training table: the score each run's best design was chosen by (-1 - seed
    here), its training success, and its novel success beside them."""
    table = by_training(table1(from_records(records).results))
    rows = {row.key: row.ours for row in table.rows}
    assert table.columns == ("score", "train_success", "novel")
    assert rows["labo"]["score"] == pytest.approx((-3.0, np.std([-1, -2, -3, -4, -5], ddof=1)))
    assert rows["bo"]["train_success"] == (0.5, 0.0)
    assert rows["uniform"]["novel"][0] == pytest.approx(0.55)
    assert "| Method |  | Training score | Training success | Novel success | Seeds |" in \
        to_markdown(table)


def test_the_report_writes_claims_and_classes(records: Path, tmp_path: Path,
                                             capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "results.md"
    assert report([str(records), "--out", str(out), "--no-gallery"]) == 0
    text = out.read_text()
    printed = capsys.readouterr().out
    assert "| LABO > BO | novel success | 5 | 5 | +0.47 |" in text
    assert "| BO > CMA-ES | novel success | 5 | 5 | +0.00 |" in text
    assert "| not resolved |" in text and "not resolved" in printed
    assert "| LABO cheaper than BO | cost (lower) | 5 | 5 | +2.00 | [+2.00, +2.00] | holds |" \
        in text
    assert "| LABO | ours | 0.62 ± 0.06 | 0.31 ± 0.03 | 0.00 ± 0.00 | 0.62 ± 0.06 | 5 |" in text
    assert "## What the search saw" in text
    assert "Seeds and resolution:" in text and "Seeds and resolution:" in printed
    need = resolution(from_records(records).results).seeds_for(0.13)
    assert f"| LABO > BO | +0.13 | {need} |" in text
    assert "| LABO 4 fingers > 6 fingers | -0.06 | - (the paper's means do not order them) |" \
        in text
    assert "| LABO | ours | -3.00 ± 1.58 | 0.50 ± 0.00 | 0.62 ± 0.06 | 5 |" in text
    assert "Training score" in printed
    assert "## Against the best method" in text and "Against the best method" in printed
    assert "| BO | LABO | 5 | -0.47 |" in text  # LABO, the best row, is the reference
    for png in ("results-table1-classes.png", "results-table2-classes.png"):
        assert (tmp_path / png).stat().st_size > 0 and f"]({png})" in text
    assert "## Best hands" not in text and not (tmp_path / "results-gallery").exists()


def test_the_report_of_some_seeds_leaves_the_others_out(records: Path, tmp_path: Path,
                                                         capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "results.md"
    assert report([str(records), "--seeds", "0,2,1", "--out", str(out), "--no-gallery"]) == 0
    text = out.read_text()
    assert "seeds 0, 1, 2;" in text and "seeds 0, 1, 2, 3, 4" not in text
    assert "| LABO > BO | novel success | 3 | 3 |" in text
    assert report([str(records), "--seeds", "9", "--no-gallery"]) == 1
    assert "no finished runs of seeds 9 to report" in capsys.readouterr().err
    with pytest.raises(SystemExit) as bad:
        report([str(records), "--seeds", "0,one"])
    assert bad.value.code == 2
    assert "'0,one' is not a list of seeds; give integers joined by commas" in \
        capsys.readouterr().err


def test_the_gallery_shows_each_rows_best_hand(records: Path, tmp_path: Path) -> None:
    """Each row's best run (highest novel success) re-rendered from its record's theta,
    640x480, alone and holding a novel object of each grasp type (the smoke set's)."""
    labo = next(row for row in table1(from_records(records).results).rows if row.key == "labo")
    assert best_run(labo).seed == 1
    one = tmp_path / "one"
    shutil.copytree(records / "synthetic" / "labo-3-s1", one / "labo-3-s1")
    out = tmp_path / "docs" / "results.md"
    gallery = tmp_path / "docs" / "results-gallery"
    stale, other = gallery / "table1-cmaes", gallery / "notes"  # an earlier report's row
    for folder, name in ((stale, "hand.png"), (stale, "held_power.png"), (other, "a.txt")):
        folder.mkdir(parents=True, exist_ok=True)
        (folder / name).write_text("x")
    assert report([str(one), "--out", str(out)]) == 0
    assert not stale.exists() and (other / "a.txt").exists()
    text = out.read_text()
    entry = gallery / "table2-3"
    assert sorted(p.name for p in entry.iterdir()) == [
        "hand.png", "held_lateral.png", "held_pinch.png", "held_power.png"]
    assert "### LABO 3 fingers" in text and "Run `labo-3-s1` (seed 1)" in text
    assert "![LABO 3 fingers: hand](results-gallery/table2-3/hand.png)" in text
    assert "![LABO 3 fingers: holding a pinch object](results-gallery/table2-3/held_pinch.png)" \
        in text
    pictures = {}
    for path in entry.iterdir():
        with Image.open(path) as image:
            assert image.size == (640, 480)
            pictures[path.stem] = np.asarray(image)
    assert all(p.std() > 5 for p in pictures.values()), "a hand, not a blank picture"
    assert not np.array_equal(pictures["held_power"], pictures["held_pinch"])
    # the same picture as the app's, taken within a whole (filmed, perturbed) trial, in the
    # record's world
    world = with_world(OmegaConf.create(best_run(labo).config)).world
    task = picture_tasks(load_taskset("smoke", world=world))["power"]
    film = film_grasp(reference_theta(), task, "fast", fingers=3, seed=1)
    assert np.array_equal(film.held, pictures["held_power"]) and len(film.frames) > 2


def test_a_loaded_record_gets_its_summary_as_description(store: Store, tmp_path: Path) -> None:
    """``python -m codesign.results load`` into a real store (the session's, experiment
    ``synthetic``): the run's description is the record's one-screen summary, its best
    hand is pictured alone and holding an object of each type; an unfinished record's
    description says how far it came."""
    write_record(tmp_path, "labo", 7, 0.4, 1.5, fingers=4,
                 by_class={"low": 0.5, "medium": 0.25, "high": 0.0})
    unfinished = tmp_path / "synthetic" / "labo-4-s7"
    record = read(unfinished)
    uri = store.uri
    assert results_cli(["load", str(tmp_path / "synthetic"), "--tracking-uri", uri]) == 0
    run = find_run(uri, "synthetic", record.id)
    note = run.tags[NOTE_TAG]
    assert note == of_record(record)
    pictures = {f.path for f in store.client.list_artifacts(run.run_id, "best")}
    assert {f"best/{n}.png" for n in ("hand", "held_power", "held_pinch", "held_lateral")} \
        <= pictures
    for line in ("### labo, fingers 4, seed 7",
                 "| task set | `smoke`: 2 training / 1 novel tasks |",
                 "| budget reached | 2 of 2 evaluations (FINISHED) |",
                 "| best training score | -8.0000 (evaluation 1, training success 0.50) |",
                 "| novel objects | **0.40** overall; power 0.40, pinch 0.40, lateral 0.40 |",
                 "| by complexity class | low 0.50, medium 0.25, high 0.00 |",
                 "| morphology cost | 1.50 |", "| fingers | 4 (segments 2-2-2) |",
                 f"| record | `{unfinished.resolve()}` |"):
        assert line in note.splitlines()
    record.save(status="KILLED", final=None)
    note = of_record(read(unfinished))
    assert "| budget reached | 2 of 2 evaluations (KILLED) |" in note
    assert "| best training score | -1.0000 so far (evaluation 1, training success 0.50); " \
        "not yet tested on novel objects |" in note and "| novel objects |" not in note


@pytest.mark.slow
def test_a_run_of_the_app_gets_its_summary_and_pictures(store: Store, labo_run: str,
                                                        tmp_path: Path) -> None:
    """The app's run: its description is its record's summary, and its best hand is
    pictured at 640x480, alone and holding a novel object of each grasp type."""
    run = store.client.get_run(labo_run)
    note = run.data.tags[NOTE_TAG]
    assert note == of_record(read(store.results / "paper" / run.data.tags["codesign.record"]))
    assert "| budget reached | 4 of 4 evaluations (FINISHED) |" in note
    assert f"**{run.data.metrics['test/success']:.2f}** overall" in note
    local = Path(store.client.download_artifacts(labo_run, "best", str(tmp_path)))
    for name in ("hand", "held_power", "held_pinch", "held_lateral"):
        with Image.open(local / f"{name}.png") as image:
            assert image.size == (640, 480), name


@pytest.mark.slow
def test_the_gallery_of_mlflow_runs_fetches_their_theta(store: Store, sweep: Path,
                                                       tmp_path: Path) -> None:
    """From an MLflow experiment the gallery's hands are drawn from each best run's
    ``best/theta.json``: the same picture as from its record's theta (no held pictures:
    MLflow runs keep no configuration for them here)."""
    out = tmp_path / "results.md"
    assert report(["paper", "--tracking-uri", store.uri, "--no-mlflow", "--out", str(out)]) == 0
    results = {r.run_id: r for r in from_records(store.results / "paper").results}
    uniform = next(row for row in table1(list(results.values())).rows if row.key == "uniform")
    best = best_run(uniform)
    entry = tmp_path / "results-gallery" / "table1-uniform"
    assert [p.name for p in entry.iterdir()] == ["hand.png"]
    assert f"Run `{best.run_id}`" in out.read_text()
    with Image.open(entry / "hand.png") as image:
        drawn = np.asarray(image)
    assert np.array_equal(drawn, render_hand(np.array(best.theta), fingers=best.fingers,
                                             size=PICTURE_SIZE))


def test_a_run_without_a_theta_is_left_out_of_the_gallery(store: Store, records: Path,
                                                          tmp_path: Path,
                                                          caplog: pytest.LogCaptureFixture
                                                          ) -> None:
    table = table1(from_records(records).results)
    ghost = replace(best_run(table.rows[0]), theta=None, run_id="no-such-run")
    with pytest.raises(LookupError, match="run no-such-run has no readable best/theta.json"):
        best_theta(ghost, store.uri)
    lonely = replace(table, rows=(replace(table.rows[0], results=(ghost,)),))
    assert write_gallery([lonely], store.uri, tmp_path) == []
    assert f"gallery: no hand for {table.rows[0].label}: run no-such-run" in caplog.text


def test_a_table_of_one_row_is_summed_up_as_that_row(records: Path) -> None:
    bo = [r for r in from_records(records).results if r.fingers is None and r.method == "bo"]
    text = summary.to_markdown([("one setup", bo)], [[]])
    assert text.splitlines()[-1] == "- **One setup.** Table 1 (5 seeds): BO at 0.15 ± 0.05 " \
                                    "(paper 0.37) on novel objects."


def _grasps(success: float) -> dict[str, float]:
    """A test result of ``success`` overall and on each grasp type."""
    return {"overall": success, "power": success, "pinch": success, "lateral": success}


def _turbo_and_uniform() -> tuple[list[RunResult], list[RunResult]]:
    """Three TuRBO runs of novel success 0.5, 0.6, 0.7 and three uniform ones 0.3 below."""
    turbo = [RunResult(run_id=f"t{s}", experiment_id="0", method="turbo", fingers=None, seed=s,
                       taskset="smoke", protocol="fast", budget=2, cost=1.0,
                       test=_grasps(0.5 + 0.1 * s), curve=np.zeros(2), score=-float(s))
             for s in range(3)]
    uniform = [replace(r, run_id=f"u{r.seed}", method="uniform",
                       test=_grasps(r.test["overall"] - 0.3)) for r in turbo]
    return turbo, uniform


def test_a_row_of_one_seed_is_named_apart_not_highest() -> None:
    """TPE's one seed is above every TuRBO seed, but the highest and lowest are picked
    from the rows of two seeds or more; TPE is named apart with its seed count."""
    turbo, uniform = _turbo_and_uniform()
    tpe = replace(turbo[0], run_id="p0", method="tpe", test=_grasps(0.9))
    text = summary.to_markdown([("one setup", [*turbo, *uniform, tpe])], [[]])
    assert text.splitlines()[-1] == (
        "- **One setup.** Table 1 (1-3 seeds a row): TuRBO is highest on novel objects at "
        "0.60 ± 0.10, Uniform lowest at 0.30 ± 0.10 (paper 0.07); TPE (Optuna) 0.90 "
        "(1 seed).")


def test_rows_of_unequal_seed_counts_are_compared_with_their_counts() -> None:
    """TPE's two seeds average above TuRBO's three: it is called highest, and where the
    compared rows' seed counts differ each figure names its count (a mean over fewer seeds
    is seen as such); with equal counts none is named."""
    turbo, uniform = _turbo_and_uniform()
    tpe = [replace(r, run_id=f"p{r.seed}", method="tpe", test=_grasps(0.9))
           for r in turbo[:2]]
    text = summary.to_markdown([("one setup", [*turbo, *uniform, *tpe])], [[]])
    assert text.splitlines()[-1] == (
        "- **One setup.** Table 1 (2-3 seeds a row): TPE (Optuna) is highest on novel "
        "objects at 0.90 ± 0.00 (2 seeds), Uniform lowest at 0.30 ± 0.10 (paper 0.07) "
        "(3 seeds).")
    text = summary.to_markdown([("one setup", [*turbo, *uniform, *tpe[:1]])], [[]])
    assert "TuRBO is highest on novel objects at 0.60 ± 0.10, Uniform" in text


def test_each_row_is_paired_against_the_best_of_the_projects_methods() -> None:
    """TuRBO tops the project's rows; TPE (a peer) is above it at every seed but is never
    the reference; uniform trails TuRBO by 0.2 at each seed (no spread: the interval is
    the point), BO by 0.03 on average with a spread that holds 0."""
    turbo = [RunResult(run_id=f"t{s}", experiment_id="0", method="turbo", fingers=None, seed=s,
                       taskset="smoke", protocol="fast", budget=2, cost=1.0,
                       test={"overall": 0.5 + 0.1 * s}, curve=np.zeros(2), score=-float(s))
             for s in range(3)]
    others = {"tpe": (0.1, 0.1, 0.1), "uniform": (-0.2, -0.2, -0.2), "bo": (-0.2, 0.1, 0.01)}
    runs = list(turbo)
    for method, gaps in others.items():
        runs += [replace(r, run_id=f"{method}{r.seed}", method=method,
                         test={"overall": r.test["overall"] + gap}, score=r.score - 1.0)
                 for r, gap in zip(turbo, gaps, strict=True)]
    runs.append(replace(turbo[0], run_id="b9", method="bo", seed=9))  # no TuRBO run of seed 9
    got = {r.label: r for r in against_best(runs)}
    assert set(got) == {"Uniform", "BO", "TPE (Optuna)"}
    assert {r.reference for r in got.values()} == {"TuRBO"}
    assert got["Uniform"].novel == pytest.approx(-0.2)
    assert (got["Uniform"].novel_low, got["Uniform"].novel_high) == pytest.approx((-0.2, -0.2))
    assert got["Uniform"].verdict == "behind" and got["TPE (Optuna)"].verdict == "ahead"
    assert got["BO"].seeds == 3 and got["BO"].novel == pytest.approx(-0.03)
    assert got["BO"].verdict == "not resolved"
    assert got["BO"].score == pytest.approx(-1.0)
    assert against_best([r for r in runs if r.method == "tpe"]) == []
    single = against_best([turbo[0], replace(turbo[0], run_id="u", method="uniform")])
    assert single == [], "a row of one run is not a reference"
    table = rivals_markdown(list(got.values()))
    assert "| Uniform | TuRBO | 3 | -0.20 | [-0.20, -0.20] | behind | -1.00 |" in table
