"""benchmarks/surrogates.py on a tiny synthetic record written the app's way."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from benchmarks import surrogates
from codesign.app.ledger import Record
from codesign.design import DIM, decode, random_feasible
from codesign.design.structure import ALWAYS_INERT, INERT_VALUE, MAYBE_LIVE, live_mask
from codesign.optim.configs import LABOConfig
from codesign.results.record import RunRecord, read
from codesign.sim.evaluator import COST_WEIGHT

GRASPS = ("power", "pinch", "lateral", "power")


def _record(folder, n: int, seed: int, shift: float = 0.0) -> None:
    """A record of ``n`` scored designs (rewards of the four tasks, the recorded score
    their mean less the cost term, plus ``shift``) and one rejected design."""
    rng = np.random.default_rng(seed)
    rows = []
    for i, theta in enumerate(random_feasible(n, rng)):
        cost = decode(theta).cost
        rewards = -50 + 40 * theta[[0, 122, 143, 164]] + rng.normal(0, 1, len(GRASPS))
        rows.append(Record(evaluation=i + 1, theta=tuple(theta),
                           score=float(rewards.mean() - COST_WEIGHT * cost + shift), cost=cost,
                           rejection=None, successes=(0,) * len(GRASPS), success={},
                           rewards=tuple(rewards)))
    rows.insert(3, Record(evaluation=0, theta=tuple(rng.random(DIM)), score=None, cost=0.0,
                          rejection="too close", successes=(), success={}))
    rows = [replace(r, evaluation=i + 1) for i, r in enumerate(rows)]
    tasks = {"train": [{"name": f"{g}/o{i}", "grasp_type": g} for i, g in enumerate(GRASPS)],
             "test": []}
    run = RunRecord.new(folder, f"id{seed:04d}", name=f"m-free-s{seed}", experiment="x",
                        params={"seed": seed, "fingers": None}, tasks=tasks, config="")
    run.checkpoint([tuple(rows[i : i + 2]) for i in range(0, len(rows), 2)], None)


def test_the_page_compares_every_model_on_a_tiny_ledger(tmp_path, monkeypatch) -> None:
    monkeypatch.setattr(surrogates, "LATENT", LABOConfig(
        pretrain_samples=64, pretrain_steps=20, train_steps=10, cache_dir=str(tmp_path / "c")))
    for seed in (0, 1):
        _record(tmp_path / "runs" / f"r{seed}", 20, seed)
    _record(tmp_path / "runs" / "short", 12, 2)  # fewer than min(KS) + HORIZON: left out
    monkeypatch.setattr(surrogates, "KS", (8,))
    runs = surrogates.load([tmp_path / "runs"], None)
    assert [r.name for r in runs] == ["m-free-s0 (id0000)", "m-free-s1 (id0001)"]
    assert all(len(r.scores) == 20 and not np.isnan(r.scores).any() for r in runs)
    rows = surrogates.measure(runs, [8, 15], surrogates.MODELS)
    assert len(rows) == 2 * len(surrogates.MODELS)  # k = 15 needs 25 designs: skipped
    assert all(-1 <= r["spearman"] <= 1 and np.isfinite(r["loglik"]) for r in rows)
    page = surrogates.page(rows, surrogates.MODELS, "python benchmarks/surrogates.py", "tiny")
    lines = page.splitlines()
    assert lines[0].startswith("Made by `python benchmarks/surrogates.py`")
    table = [line for line in lines if line.startswith("| 8 |")]
    assert [line.split(" | ")[1] for line in table] == [f"`{m}`" for m in surrogates.MODELS]
    assert all(line.split(" | ")[2] == "2" for line in table)
    assert "[" in table[1] and "[" not in table[0]  # the paired interval against raw


def test_a_stopped_measurement_goes_on_from_its_rows_file(tmp_path, monkeypatch) -> None:
    _record(tmp_path / "runs" / "r0", 20, 0)
    monkeypatch.setattr(surrogates, "KS", (8,))
    runs = surrogates.load([tmp_path / "runs"], None)
    path = tmp_path / "rows.csv"
    first = surrogates.measure(runs, [8], ["raw"], keep=lambda r: surrogates.append_row(path, r))
    done = surrogates.read_rows(path)
    assert len(first) == 1 and done == first  # what was stored reads back as measured
    measured: list[dict] = []
    rows = surrogates.measure(runs, [8], ["raw", "canonical"], done=done, keep=measured.append)
    assert rows[0] == first[0] and [r["model"] for r in measured] == ["canonical"]


def test_the_canonical_inputs_hold_no_inert_coordinate(tmp_path) -> None:
    _record(tmp_path / "r", 20, 0)
    run = surrogates.read_run(read(tmp_path / "r"))
    index = np.arange(len(run.scores))
    X = surrogates.canonical_inputs(run, index)
    assert X.shape == (20, MAYBE_LIVE.size) and not np.isin(ALWAYS_INERT, MAYBE_LIVE).any()
    inert = ~live_mask(run.theta)[:, MAYBE_LIVE]
    assert inert.any() and (X[inert] == INERT_VALUE).all()
    noisy = np.where(live_mask(run.theta), run.theta, np.random.default_rng(1).random(DIM))
    moved = surrogates.Run(**{**run.__dict__, "theta": noisy})
    np.testing.assert_array_equal(surrogates.canonical_inputs(moved, index), X)
    assert not np.array_equal(surrogates.raw(moved, index[:10], index[10:], 0)[0],
                              surrogates.raw(run, index[:10], index[10:], 0)[0])


def test_the_composite_recombines_the_score_exactly(tmp_path) -> None:
    _record(tmp_path / "r", 20, 0)
    run = surrogates.read_run(read(tmp_path / "r"))
    parts = surrogates.type_means(run)
    assert {g: s for g, (s, _) in parts.items()} == {"power": 0.5, "pinch": 0.25,
                                                      "lateral": 0.25}
    total = sum(s * y for s, y in parts.values()) - COST_WEIGHT * run.cost
    np.testing.assert_allclose(total, run.scores, rtol=0, atol=1e-9)


def test_a_score_that_is_not_its_rewards_is_refused(tmp_path) -> None:
    _record(tmp_path / "r", 20, 0, shift=0.5)
    with pytest.raises(ValueError, match="mean reward"):
        surrogates.read_run(read(tmp_path / "r"))
