"""Which surrogate models the hand problem best, from the committed run ledgers, without
simulating anything.

Per run record and per ``k``: the run's simulated designs in the order it told them
(rejected ones, and those without per-task rewards, skipped); each model is fitted on the
first ``k`` and predicts the score of the next ``HORIZON``. Per (run, k) and model: the
Spearman rank correlation of the predicted means with the scores, and the mean Gaussian
predictive log-likelihood of the scores (observation noise included). The page pairs every
model with ``raw`` over the same (run, k).

Models (``MODELS``):

* ``raw``: ``bo``'s GP (``codesign.optim.gp.fit_gp``, the default kernel, float64) on theta.
* ``canonical``: the same GP on ``structure.canonical(theta, fingers)`` without
  ``ALWAYS_INERT`` (152 inputs; a design's inert coordinates sit at 0.5).
* ``composite``: per grasp type, that GP on the canonical ``grasp_inputs(grasp)`` (116
  inputs) fitted on the type's mean training reward; the score is the task-count-weighted
  sum of the types' predictions less ``COST_WEIGHT`` times the design's exact cost
  (``decode``), and its variance the weighted sum of theirs. The loader checks that the
  recorded score is that sum.
* ``latent``: LABO's latent GP: a ``LatentSpace`` of the settings ``LATENT`` (pretrained
  from the run's seed, or the cache), one training phase of ``LATENT_STEPS`` steps on the
  first ``k`` designs and their successes, the GP on their latents.
* ``ensemble``: ``ENSEMBLE`` MLPs (152 -> 64 -> 64 -> tasks) on the canonical inputs,
  each fitted to the standardized per-task rewards of a bootstrap sample; the score's
  mean is the members' mean and its variance their spread plus the members' mean squared
  out-of-bag score error.

Example::

    python benchmarks/surrogates.py --experiments table1 --runs 4 --ks 50 100 \\
        --out docs/surrogates.md
"""

from __future__ import annotations

import argparse
import csv
import shlex
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from scipy import stats as scipy_stats

from codesign.design import DIM, GRASP_TYPES, decode
from codesign.design.structure import MAYBE_LIVE, canonical, grasp_inputs
from codesign.optim.base import History, Told
from codesign.optim.configs import LABOConfig
from codesign.optim.gp import fit_gp, seeded_torch
from codesign.optim.labo import LatentSpace
from codesign.report.stats import mean_interval
from codesign.results import record as records
from codesign.sim.evaluator import COST_WEIGHT

MODELS = ("raw", "canonical", "composite", "latent", "ensemble")
KS = (50, 100, 150)
HORIZON = 10  # designs predicted after the first k
KERNEL = "default"  # bo's
LATENT_STEPS = 1000  # one training phase of LABO's networks on the first k designs
LATENT = LABOConfig(train_steps=LATENT_STEPS)  # LABO's defaults otherwise
ENSEMBLE, HIDDEN, EPOCHS = 5, 64, 300  # members, width, full-batch Adam steps


@dataclass(frozen=True)
class Run:
    """The simulated designs of one run record, in the order told.

    Attributes:
        name: the record's name and the start of its id; seed: its seed.
        fingers: the run's fixed finger count, or None.
        theta: designs (N, 185); scores: (N,); cost: morphology cost (N,).
        rewards: per training task (N, n_tasks); successes: 0/1 (N, n_tasks).
        grasp: the grasp type of each training task, (n_tasks,).
    """

    name: str
    seed: int
    fingers: int | None
    theta: np.ndarray
    scores: np.ndarray
    cost: np.ndarray
    rewards: np.ndarray
    successes: np.ndarray
    grasp: tuple[str, ...]


def read_run(run: records.RunRecord) -> Run:
    """The usable designs of a record (scored, with rewards of every task).

    Raises:
        ValueError: a recorded score that is not its mean reward less the cost term, or a
            recorded cost that is not its design's.
    """
    params = run.meta["params"]
    grasp = tuple(t["grasp_type"] for t in run.meta["tasks"]["train"])
    rows = [r for r in run.records if r.score is not None and len(r.rewards) == len(grasp)]
    fingers = params.get("fingers")
    theta = np.array([r.theta for r in rows]).reshape(-1, DIM)
    rewards = np.array([r.rewards for r in rows]).reshape(len(rows), len(grasp))
    scores = np.array([r.score for r in rows])
    cost = np.array([decode(t, fingers).cost for t in theta])
    if not np.allclose(cost, [r.cost for r in rows], rtol=0, atol=1e-9):
        raise ValueError(f"{run.meta['name']}: a recorded cost is not its design's")
    if not np.allclose(rewards.mean(axis=1) - COST_WEIGHT * cost, scores, rtol=0, atol=1e-9):
        raise ValueError(f"{run.meta['name']}: a score is not mean reward - cost term")
    successes = np.array([r.successes for r in rows], dtype=float).reshape(rewards.shape)
    return Run(f"{run.meta['name']} ({run.meta['id'][:6]})", int(params["seed"]), fingers,
               theta, scores, cost, rewards, successes, grasp)


def load(folders: Sequence[Path], runs: int | None) -> list[Run]:
    """The runs of the records under ``folders`` with at least ``min(KS) + HORIZON`` usable
    designs, ordered by seed, then name (so the first ``runs`` span the methods)."""
    found = [read_run(r) for folder in folders for r in records.find(folder)]
    found = [r for r in found if len(r.scores) >= min(KS) + HORIZON]
    found.sort(key=lambda r: (r.seed, r.name))
    return found[:runs]


Prediction = tuple[np.ndarray, np.ndarray]  # mean (m,), variance (m,) of the scores
Model = Callable[[Run, np.ndarray, np.ndarray, int], Prediction]


def canonical_inputs(run: Run, index: np.ndarray) -> np.ndarray:
    """The canonical live inputs of designs ``index``: shape (m, 152)."""
    return canonical(run.theta[index], run.fingers)[:, MAYBE_LIVE]


def _gp(X: np.ndarray, y: np.ndarray, Xt: np.ndarray, seed: int) -> Prediction:
    """A fresh GP on (X (n, d), y (n,)): its predictive mean and variance at Xt (m, d)."""
    model = fit_gp(X, y, KERNEL, seed)
    with torch.no_grad():
        post = model.posterior(torch.as_tensor(Xt, dtype=torch.float64),
                               observation_noise=True)
    return post.mean.detach().squeeze(-1).numpy(), post.variance.detach().squeeze(-1).numpy()


def raw(run: Run, train: np.ndarray, test: np.ndarray, seed: int) -> Prediction:
    return _gp(run.theta[train], run.scores[train], run.theta[test], seed)


def canonical_gp(run: Run, train: np.ndarray, test: np.ndarray, seed: int) -> Prediction:
    return _gp(canonical_inputs(run, train), run.scores[train],
               canonical_inputs(run, test), seed)


def type_means(run: Run) -> dict[str, tuple[float, np.ndarray]]:
    """Per grasp type of the run's tasks: its share of the tasks and its mean reward (N,)."""
    grasp = np.array(run.grasp)
    return {g: (float((grasp == g).mean()), run.rewards[:, grasp == g].mean(axis=1))
            for g in GRASP_TYPES if (grasp == g).any()}


def composite(run: Run, train: np.ndarray, test: np.ndarray, seed: int) -> Prediction:
    mean, var = -COST_WEIGHT * run.cost[test], np.zeros(len(test))
    inputs = canonical(run.theta, run.fingers)
    for g, (share, y) in type_means(run).items():
        X = inputs[:, grasp_inputs(g)]
        m, v = _gp(X[train], y[train], X[test], seed)
        mean, var = mean + share * m, var + share**2 * v
    return mean, var


def latent(run: Run, train: np.ndarray, test: np.ndarray, seed: int) -> Prediction:
    space = LatentSpace(run.theta.shape[1], run.seed, LATENT)
    history = History(run.theta.shape[1])
    history.add(Told(run.theta[train], run.scores[train], run.successes[train]))
    space.fit(history, seed)
    return _gp(space.encode(run.theta[train]), run.scores[train],
               space.encode(run.theta[test]), seed)


def _member(X: torch.Tensor, Y: torch.Tensor, seed: int) -> torch.nn.Module:
    """One MLP fitted to (X (n, d), Y (n, tasks)) by full-batch Adam."""
    with seeded_torch(seed):
        net = torch.nn.Sequential(torch.nn.Linear(X.shape[1], HIDDEN), torch.nn.SiLU(),
                                  torch.nn.Linear(HIDDEN, HIDDEN), torch.nn.SiLU(),
                                  torch.nn.Linear(HIDDEN, Y.shape[1]))
        adam = torch.optim.Adam(net.parameters(), lr=3e-3, weight_decay=1e-3)
        for _ in range(EPOCHS):
            adam.zero_grad()
            torch.nn.functional.mse_loss(net(X), Y).backward()
            adam.step()
    return net


def ensemble(run: Run, train: np.ndarray, test: np.ndarray, seed: int) -> Prediction:
    X = torch.as_tensor(canonical_inputs(run, np.arange(len(run.scores))), dtype=torch.float32)
    centre, scale = run.rewards[train].mean(0), run.rewards[train].std(0) + 1e-6
    Y = torch.as_tensor((run.rewards - centre) / scale, dtype=torch.float32)
    rng = np.random.default_rng(seed)

    def score(net: torch.nn.Module, index: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            r = net(X[index]).double().numpy() * scale + centre
        return r.mean(axis=1) - COST_WEIGHT * run.cost[index]

    means, errors = [], []
    for i in range(ENSEMBLE):
        boot = rng.choice(train, len(train))
        net = _member(X[boot], Y[boot], seed + i)
        out = np.setdiff1d(train, boot)
        errors.append(np.mean((score(net, out) - run.scores[out]) ** 2))
        means.append(score(net, test))
    return np.mean(means, axis=0), np.var(means, axis=0) + float(np.mean(errors))


FITS: dict[str, Model] = {"raw": raw, "canonical": canonical_gp, "composite": composite,
                          "latent": latent, "ensemble": ensemble}


def metrics(y: np.ndarray, mean: np.ndarray, var: np.ndarray) -> tuple[float, float]:
    """Spearman's rho of ``mean`` with ``y`` (0 when either is constant) and the mean
    Gaussian log-likelihood of ``y`` (m,) under N(mean, var)."""
    rho = 0.0 if np.ptp(y) == 0 or np.ptp(mean) == 0 else scipy_stats.spearmanr(mean, y)[0]
    loglik = -0.5 * (np.log(2 * np.pi * var) + (y - mean) ** 2 / var)
    return float(rho), float(loglik.mean())


def measure(runs: Sequence[Run], ks: Sequence[int], models: Sequence[str], seed: int = 0,
            log: Callable[[str], None] = lambda _: None,
            done: Sequence[dict] = (), keep: Callable[[dict], None] = lambda _: None
            ) -> list[dict]:
    """One row per (run, k, model) where the run has ``k + HORIZON`` usable designs:
    ``run``, ``k``, ``model``, ``spearman``, ``loglik``, ``seconds``.

    Rows in ``done`` are reused, not measured again; ``keep`` gets each new row as it is
    measured (to store it, so that a stopped measurement goes on where it stopped)."""
    known = {(r["run"], int(r["k"]), r["model"]): r for r in done}
    rows = []
    for run in runs:
        for k in ks:
            if len(run.scores) < k + HORIZON:
                continue
            train, test = np.arange(k), np.arange(k, k + HORIZON)
            for name in models:
                if (run.name, k, name) in known:
                    rows.append(known[(run.name, k, name)])
                    continue
                start = time.process_time()
                mean, var = FITS[name](run, train, test, seed)
                rho, loglik = metrics(run.scores[test], mean, var)
                rows.append({"run": run.name, "k": k, "model": name, "spearman": rho,
                             "loglik": loglik, "seconds": time.process_time() - start})
                keep(rows[-1])
                log(f"{run.name} k={k} {name}: rho {rho:+.2f}, loglik {loglik:.2f}")
    return rows


ROW_FIELDS = ("run", "k", "model", "spearman", "loglik", "seconds")


def read_rows(path: Path) -> list[dict]:
    """The rows of a ``--rows`` CSV (none if it does not exist yet)."""
    if not path.exists():
        return []
    with path.open(newline="") as f:
        return [{"run": r["run"], "k": int(r["k"]), "model": r["model"],
                 **{key: float(r[key]) for key in ("spearman", "loglik", "seconds")}}
                for r in csv.DictReader(f)]


def append_row(path: Path, row: dict) -> None:
    """Append one measured row to a ``--rows`` CSV, with the header if it is new."""
    new = not path.exists()
    with path.open("a", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=ROW_FIELDS)
        if new:
            writer.writeheader()
        writer.writerow(row)


def _cell(values: np.ndarray, base: np.ndarray | None) -> str:
    """``mean`` of values, and for a model other than the base, its paired difference."""
    if base is None or len(values) < 2:
        return f"{values.mean():+.3f}"
    diff, low, high = mean_interval(values - base)
    return f"{values.mean():+.3f} ({diff:+.3f} [{low:+.3f}, {high:+.3f}])"


def summary_table(rows: Sequence[dict], models: Sequence[str]) -> list[str]:
    """The page's table: per k and model, runs, mean rho and log-likelihood with the
    paired difference from ``raw`` (mean, 95% t interval), CPU seconds per fit."""
    lines = ["| k | model | runs | Spearman (vs raw) | log-likelihood (vs raw) | CPU s |",
             "| --- | --- | --- | --- | --- | --- |"]
    for k in sorted({r["k"] for r in rows}):
        at = {m: sorted((r for r in rows if r["k"] == k and r["model"] == m),
                        key=lambda r: r["run"]) for m in models}
        values = {m: {key: np.array([r[key] for r in at[m]])
                      for key in ("spearman", "loglik", "seconds")} for m in models}
        for m in models:
            base = values["raw"] if m != "raw" and "raw" in values else None
            rho, loglik = (_cell(values[m][key], None if base is None else base[key])
                           for key in ("spearman", "loglik"))
            lines.append(f"| {k} | `{m}` | {len(at[m])} | {rho} | {loglik} | "
                         f"{values[m]['seconds'].mean():.1f} |")
    return lines


def page(rows: Sequence[dict], models: Sequence[str], command: str, subset: str) -> str:
    """The markdown page: the command on its first line, what was run, the table."""
    runs = sorted({r["run"] for r in rows})
    return "\n".join([
        f"Made by `{command}`; run it again rather than editing this page.", "",
        "# Surrogates of the hand problem", "",
        f"Subset: {subset}; {len(runs)} runs ({', '.join(runs)}). Per run and k, each model is "
        f"fitted on the run's first k simulated designs (in the order told; rejected ones "
        f"and those without per-task rewards skipped) and predicts the scores of the next "
        f"{HORIZON}. Each cell is the mean over runs; in brackets, the paired difference "
        f"from `raw` over the same runs, mean and 95% t interval. Log-likelihood: mean "
        f"Gaussian predictive log density of a score (noise included); higher is better "
        f"for both. `benchmarks/surrogates.py` describes the models.", "",
        *summary_table(rows, models), ""])


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--results", type=Path, default=Path("results"))
    parser.add_argument("--experiments", nargs="+", default=["table1", "fingers", "fidelity"])
    parser.add_argument("--runs", type=int, help="the first N eligible runs (by seed, name)")
    parser.add_argument("--ks", type=int, nargs="+", default=list(KS))
    parser.add_argument("--models", nargs="+", choices=MODELS, default=list(MODELS))
    parser.add_argument("--out", type=Path, help="markdown file (default: print only)")
    parser.add_argument("--rows", type=Path, help="CSV of measured rows: read to skip what "
                        "is in it, appended to as rows are measured (a stopped run goes on)")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    runs = load([args.results / e for e in args.experiments], args.runs)
    done = read_rows(args.rows) if args.rows else []
    keep = (lambda row: append_row(args.rows, row)) if args.rows else (lambda _: None)
    rows = measure(runs, args.ks, args.models, log=lambda s: print(s, file=sys.stderr),
                   done=done, keep=keep)
    subset = (f"results/{{{','.join(args.experiments)}}}"
              + (f", the first {args.runs} eligible runs by seed and name" if args.runs else ""))
    command = shlex.join(["python", "benchmarks/surrogates.py", *(argv or sys.argv[1:])])
    text = page(rows, args.models, command, subset)
    if args.out:
        args.out.write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
