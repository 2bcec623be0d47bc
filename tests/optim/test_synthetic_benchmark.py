"""The optimizer benchmark's harness (benchmarks/optimizers.py) on tiny runs."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from benchmarks import optimizers as bench

DIM, BUDGET = 12, 16
BO = "bo:n_init=6,num_restarts=2,raw_samples=32"


@pytest.fixture(scope="module")
def bo_run() -> dict:
    return bench.run_one("hartmann6", BO, 1, BUDGET, 2, DIM)


def test_run_records_trajectory_timings_lengthscales_and_provenance(bo_run: dict) -> None:
    r = bo_run
    assert len(r["scores"]) == BUDGET and r["n_evals"][-1] == BUDGET
    np.testing.assert_allclose(r["best"], np.maximum.accumulate(r["scores"])[1::2])
    assert r["initial_design"]["given"] == 6
    assert len(r["iterations"]) == (BUDGET - 6) // 2
    assert all(set(it["phases"]) >= {"fit", "acquisition"} for it in r["iterations"])
    assert all(it["ask_s"] >= it["phases"]["fit"] for it in r["iterations"])
    snapshot = r["lengthscales"][str(BUDGET)]
    assert snapshot["input_dim"] == DIM and len(snapshot["values"]) == DIM
    assert r["config"]["n_init"] == 6 and r["options"]["raw_samples"] == 32
    assert "bo.py" in " ".join(r["code"]["files"]) and len(r["tag"]) == 10
    json.dumps(r)  # plain data


def test_every_method_of_a_seed_starts_from_the_same_designs(bo_run: dict) -> None:
    uniform = bench.run_one("hartmann6", "uniform", 1, BUDGET, 2, DIM)
    assert uniform["initial_design"]["first_asks_are_the_shared_designs"]
    np.testing.assert_array_equal(bo_run["scores"][:6], uniform["scores"][:6])
    assert bo_run["scores"][6:8] != uniform["scores"][6:8]
    other_seed = bench.run_one("hartmann6", "uniform", 2, BUDGET, 2, DIM)
    assert other_seed["scores"][:6] != uniform["scores"][:6]


def test_slice_writes_one_file_per_run_and_skips_existing(tmp_path: Path) -> None:
    args = (["branin"], ["uniform", "cmaes"], [0, 1], tmp_path, BUDGET, 2, DIM)
    written = bench.run_slice(*args)
    assert len(written) == 4 and all(p.exists() for p in written)
    assert bench.run_slice(*args) == []
    records = bench.load_records(tmp_path)
    report, targets = bench.aggregate(records, "python benchmarks/optimizers.py aggregate")
    assert "| branin (-0.398) | cmaes | 2 |" in report
    assert "core-hours left" in report and targets == [
        f"- Only 1 of the {len(bench.BENCH_PROBLEMS)} problems have runs."]


def _record(method: str, seed: int, best: float, problem: str = "p") -> dict:
    return {"problem": problem, "method": method, "seed": seed, "scores": [best] * 200}


def _cells(method_best: dict[str, list[float]], problems: list[str]) -> dict:
    return {
        (p, m): [_record(m, s, v, p) for s, v in enumerate(values)]
        for p in problems
        for m, values in method_best.items()
    }


def test_targets_need_medians_and_eight_wins_of_ten_on_every_problem() -> None:
    problems = list(bench.BENCH_PROBLEMS)
    uniform = [0.5] * 10
    good = {"uniform": uniform, "cmaes": [0.6] * 10, "bo": [1.0] * 8 + [0.0] * 2}
    lines = bench.check_targets(_cells(good, problems))
    n = len(problems)
    assert f"- **bo at 200 evaluations** (needs {n} of {n} problems): **MET**" in lines
    assert "  - overall for bo: MET" in lines
    seven = {**good, "bo": [1.0] * 7 + [0.0] * 3}
    assert "  - overall for bo: NOT MET" in bench.check_targets(_cells(seven, problems))
    few = {m: v[:5] for m, v in good.items()}
    undecided = bench.check_targets(_cells(few, problems))
    assert any("UNDECIDED" in line for line in undecided)
    assert "  - overall for bo: not met (yet)" in undecided


def test_against_bo_counts_problems_at_its_median_and_eight_wins_over_uniform() -> None:
    """A LABO variant at bo's median on one problem, below on the other, and above uniform on
    9 of 10 seeds of both; a second one with 5 seeds is counted on neither."""
    runs = {"uniform": [0.5] * 10, "bo": [1.0] * 10, "labo:k=1": [1.0] * 9 + [0.0]}
    cells = _cells(runs, ["p"]) | _cells({**runs, "labo:k=1": [0.9] * 9 + [0.0]}, ["q"])
    cells |= _cells({"labo:k=5": [2.0] * 5}, ["p", "q"])
    lines = bench.bo_lines(cells)
    assert lines[0] == ("- **labo:k=1**: median at least `bo`'s on 1 of 2 problems, ahead of "
                        "uniform on 8 of 10 seeds or more on 2 of 2 (p: 1.000 vs bo 1.000, "
                        "beats uniform on 9/10; q: 0.900 vs bo 1.000, beats uniform on 9/10)")
    assert lines[1].startswith("- **labo:k=5**: median at least `bo`'s on 2 of 2 problems, "
                               "ahead of uniform on 8 of 10 seeds or more on 0 of 2")
    assert "5/5, 5 of 10 seeds" in lines[1]
    one_seed = _cells({"uniform": [0.5] * 2, "bo": [1.0, 0.0], "labo:k=1": [0.5, 0.9]}, ["p"])
    one_seed[("p", "labo:k=1")] = one_seed[("p", "labo:k=1")][1:]  # seed 1 only: bo's 0.0
    assert "p: 0.900 vs bo 0.000" in bench.bo_lines(one_seed)[0]
    assert bench.bo_lines(_cells({"bo": [1.0], "uniform": [0.0]}, ["p"])) == [
        "- No project method other than `bo` has runs."]


def test_cells_never_mix_configs_or_code() -> None:
    def rec(tag: str, seed: int, started: str, problem: str = "p") -> dict:
        return {
            **_record("bo", seed, 1.0, problem),
            "tag": tag,
            "started": started,
            "config": {"beta": 2.0},
            "git": {"commit": "abc1234", "dirty": False},
        }

    runs = [rec("old", 0, "1"), rec("old", 1, "2"), rec("new", 0, "3"), rec("old", 0, "2", "q")]
    cells, notes = bench.select_cells(runs)
    assert list(cells) == [("p", "bo")]
    assert [r["tag"] for r in cells[("p", "bo")]] == ["new"]
    assert notes == [
        "p / bo: 2 run(s) of an older tag old not combined (seeds 0, 1; commit abc1234; "
        'config `{"beta":2.0}`; median best @ 200: 1.000)',
        "q / bo: 1 run(s) of an older tag old not combined (seeds 0; commit abc1234; "
        'config `{"beta":2.0}`; median best @ 200: 1.000)',
    ]


def test_method_and_seed_arguments() -> None:
    assert bench.parse_method("bo:beta=0.5,kernel=default,n_init=8") == (
        "bo",
        {"beta": 0.5, "kernel": "default", "n_init": 8},
    )
    assert bench.resolve_method("cmaes_paper:sigma0=0.3") == (
        "cmaes",
        {"separable": False, "sigma0": 0.3},
    )
    assert bench.method_name("bo_paper") == "bo" and bench.method_name("turbo") == "turbo"
    assert bench.parse_seeds(["0-2", "5", "1"]) == [0, 1, 2, 5]
    with pytest.raises(ValueError, match="must be key=value"):
        bench.parse_method("bo:beta")
    with pytest.raises(ValueError, match="seed 'x' must be"):
        bench.parse_seeds(["x"])


def test_the_peers_section_compares_the_leading_project_method_with_each_peer() -> None:
    problems = ["hartmann6", "branin"]
    cells = _cells({"uniform": [0.5] * 3, "bo": [2.0] * 3, "labo": [1.5] * 3,
                    "tpe": [1.0] * 3, "ngopt": [0.2] * 3}, problems)
    cells[("branin", "tpe")] = [_record("tpe", s, 3.0, "branin") for s in range(3)]
    lines = bench.peer_lines(cells)
    assert lines[0] == ("- hartmann6: bo 2.000 vs ngopt 0.200 (ahead by 1.800; bo wins 3/3 "
                        "seeds); tpe 1.000 (ahead by 1.000; bo wins 3/3 seeds)")
    assert "tpe 3.000 (BEHIND by 1.000; bo wins 0/3 seeds)" in lines[1]
    assert lines[-1] == "- Ahead of every peer in median on every problem at 200: none."
    assert "tpe" not in " ".join(bench.check_targets(cells))  # the targets are the project's
