"""Smoke test of benchmarks/labo_diagnosis.py on small records written the app's way."""

from __future__ import annotations

import numpy as np

from benchmarks import labo_diagnosis
from codesign.app import state as state_file
from codesign.app.ledger import Record
from codesign.optim import make_optimizer
from codesign.optim.synthetic import make_problem
from codesign.results.record import RunRecord

PROBLEM = make_problem("hartmann6")
TINY = {"n_init": 4, "num_restarts": 2, "raw_samples": 32, "pretrain_samples": 256,
        "pretrain_steps": 40, "train_steps": 20}


def _record(folder, name: str, thetas: np.ndarray, scores: np.ndarray, labels: np.ndarray,
            state: dict | None) -> None:
    run = RunRecord.new(folder, name, name=name, experiment="diag", config={})
    rows = [Record(evaluation=i + 1, theta=tuple(t), score=float(s), cost=0.0, rejection=None,
                   successes=tuple(int(v) for v in lab), success={"overall": float(lab.mean())})
            for i, (t, s, lab) in enumerate(zip(thetas, scores, labels, strict=True))]
    batches = [tuple(rows[i : i + 2]) for i in range(0, len(rows), 2)]
    run.checkpoint(batches, None if state is None else state_file.dumps(name, len(rows), state))


def test_the_page_measures_a_labo_run_and_a_run_that_never_moves(tmp_path) -> None:
    opt = make_optimizer("labo", 185, 0, cache_dir=str(tmp_path / "cache"), **TINY)
    for _ in range(5):
        X = opt.ask(2)
        opt.tell(X, PROBLEM(X), PROBLEM.labels(X))
    h = opt.history
    _record(tmp_path / "runs" / "a", "labo-x-s0", h.X, h.scores, h.labels, opt.state_dict())
    # a run whose every design after the first two is the best of those two: step 0
    still = np.repeat(h.X[:1], 10, axis=0)
    still[1] = h.X[1]
    _record(tmp_path / "runs" / "b", "still-x-s0", still, np.r_[1.0, 0.0, np.ones(8)],
            np.zeros((10, h.labels.shape[1])), None)
    out = tmp_path / "page.md"
    assert labo_diagnosis.main(["--records", str(tmp_path / "runs"), "--names", "labo-x",
                                "still-x", "--budget", "10", "--init", "2",
                                "--drift", "labo-x-s0", "--out", str(out)]) == 0
    text = out.read_text()
    proposals = text.split("## 2. Networks")[0]
    rows = {line.split(" | ")[0].strip("| "): line.split(" | ") for line in proposals.splitlines()
            if line.startswith("| labo-x-s0") or line.startswith("| still-x-s0")}
    assert rows["still-x-s0"][6] == "0.000" and rows["still-x-s0"][4] == "1.00"
    assert rows["still-x-s0"][8] == "- |" and rows["labo-x-s0"][8] == "0 |"
    assert "## 2. Networks" in text and "## 4. Drift (replayed)" in text
    drift = [line for line in text.splitlines()[text.splitlines().index("## 4. Drift (replayed)"):]
             if line.startswith("| labo-x-s0")]
    assert drift and drift[0].split(" | ")[1] == "2"  # phases after 4, 6 and 8 designs


def test_region_collapses_replayed_from_a_record_match_the_live_restarts(tmp_path) -> None:
    opt = make_optimizer("turbo", 185, 0, n_init=4, num_restarts=2, raw_samples=32,
                         length_init=0.8, length_min=0.3, failure_tolerance=1)
    score = 0.0
    for _ in range(6):  # 2 initial batches, then 4 batches that never improve
        X = opt.ask(2)
        score -= 1.0
        opt.tell(X, [score, score], PROBLEM.labels(X))
    h = opt.history
    assert opt.restarts == 1
    _record(tmp_path / "runs" / "t", "turbo-x-s0", h.X, h.scores, h.labels, opt.state_dict())
    (run,) = labo_diagnosis.load(tmp_path / "runs", ["turbo-x"], 12)
    # told 4, then 0.8 -> 0.4 -> 0.2 < 0.3 after the second failing batch: 8 designs
    theta, scores, _ = labo_diagnosis.arrays(run, 12)
    assert labo_diagnosis.collapses(run, theta, scores, 2) == [8]
