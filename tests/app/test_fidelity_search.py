"""benchmarks/fidelity_search.py and benchmarks/run_cost.py on real smoke runs: a search
under ``rapid`` against one under ``fast``, paired by seed, and a run's CPU estimate."""

from __future__ import annotations

import numpy as np
import pytest

from benchmarks import fidelity_search, run_cost
from codesign.app.ledger import select
from codesign.results.record import find
from codesign.sim import evaluate, load_taskset

from .conftest import Store

PLAIN = ("taskset=smoke", "executor=serial", "method=uniform", "budget=2", "seed=0",
         "tracking.experiment=fidelity-search")


@pytest.mark.slow
def test_a_cheap_search_is_paired_with_the_reference_one_by_seed(
        store: Store, capsys: pytest.CaptureFixture) -> None:
    assert store.app(*PLAIN, "protocol=fast", out="fs-fast") == 0
    assert store.app(*PLAIN, "protocol=rapid", "protocol.test=fast", out="fs-rapid") == 0
    records = {r.meta["tags"]["protocol"]: r for r in find(store.results / "fidelity-search")}
    assert set(records) == {"fast", "rapid, tested fast"}
    capsys.readouterr()
    assert fidelity_search.main([str(store.results / "fidelity-search"), "--method", "uniform",
                                 "--budget", "2"]) == 0
    lines = capsys.readouterr().out.splitlines()
    rapid, fast = records["rapid, tested fast"], records["fast"]
    chosen = select(rapid.records, "score")
    (again,) = evaluate([np.array(chosen.theta)], load_taskset("smoke").train, "fast", seed=0)
    hours = sum(r.total_cpu_seconds for r in rapid.records) / 3600
    novel = rapid.meta["final"]["test_success"]["overall"]
    assert (f"| rapid, tested fast | 0 | {novel:.2f} | {np.mean(again.successes):.2f} | "
            f"{hours:.2f} (CPU) |") in lines
    assert f"| fast | 0 | {fast.meta['final']['test_success']['overall']:.2f} | " \
           f"{fast.meta['final']['train_success']:.2f} |" in "\n".join(lines)
    paired = lines[-1]  # the paired table's one row
    assert paired.startswith("| rapid, tested fast | 0 | ")
    difference = novel - fast.meta["final"]["test_success"]["overall"]
    assert f"| {difference:+.2f} [one seed] |" in paired
    fast_hours = sum(r.total_cpu_seconds for r in fast.records) / 3600
    assert paired.endswith(f" | {hours:.2f} | {hours / fast_hours:.2f} |")  # both CPU


@pytest.mark.slow
def test_the_cpu_estimate_scales_the_recorded_wall_time_by_the_sample(store: Store) -> None:
    assert store.app(*PLAIN, "protocol=rapid", "seed=1", out="rc-rapid") == 0
    (record,) = [r for r in find(store.results / "fidelity-search")
                 if r.meta["params"]["seed"] == 1]
    cost = run_cost.sample_cost(record.folder, designs=1, also="fast", seed=0)
    wall = sum(r.seconds for r in record.records if r.seconds is not None)
    assert cost["sampled"] == 1 and cost["wall_core_hours"] == pytest.approx(wall / 3600)
    assert cost["estimated_core_hours"] == pytest.approx(wall * cost["ratio"] / 3600)
    assert cost["cpu_per_design"] > 0 and cost["also_cpu_per_design"] > 0
