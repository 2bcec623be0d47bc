"""Diagnose LABO on recorded runs of the real world: where its proposals land, how well its
networks reproduce the designs, what its predictor learned, how the latents drift.

Reads run records (``codesign.results.record``: ``record.json``, ``ledger.jsonl.gz``,
``state.json.gz``) and writes one markdown page with four tables:

1. **Proposals** (every run given, any method): best score and where it was found, the
   finger count of the best design and the share of the proposals (after the first
   ``--init`` designs) with that count, the share rejected, the step of each proposal
   from the best design told before its batch (mean absolute change per coordinate of
   theta), the mean score of the proposals, and, for a method with a trust region (its
   state says which), the evaluations at which the region collapsed: the run's designs
   and scores told again to a fresh optimizer of its config (``tell`` alone: no network
   is trained and no proposal made), counting the region's resets. ``turbo`` restarts
   there (a new initial design); ``labo`` resets the box around the same best design
   unless its ``restart`` is set.
2. **Networks** (runs whose state holds LABO's networks, loaded with
   ``RunRecord.optimizer_state()``): round-trip error ``|theta - decoder(encoder(theta))|``
   (mean per coordinate) of the 10 best told designs, of all told designs and of 200
   uniform designs; the anchored step of the latent trust region, i.e. the mean
   ``|decoded - best|`` per coordinate over latents drawn uniformly in a box of side L
   around the best design's latent; the spread (standard deviation per coordinate) of
   designs decoded from uniform latents (uniform designs: 0.289).
3. **Predictor** (the same runs): on the told, simulated designs, its accuracy at 0.5
   against always predicting each task's majority, its Brier score against the base
   rates', and the correlation of its mean predicted success with the score.
4. **Drift** (``--drift NAME``: runs replayed): the told designs are told again batch by
   batch to a fresh ``LatentSpace`` of the run's config (pretraining from the run's
   seed; each training phase seeded by its batch number, not by the run's own draws),
   and after each phase: how far the latents of the designs told before it moved (mean
   absolute change in units of their standard deviation), and the predictor's accuracy
   on the *next* batch, before it trains on it.

Examples::

    python benchmarks/labo_diagnosis.py --records results/table1 \\
        --names labo-free bo-free turbo-free uniform-free --drift labo-free-s0 \\
        --out benchmarks/results/labo_diagnosis.md
    python benchmarks/labo_diagnosis.py --records results/fingers --names labo-3f
"""

from __future__ import annotations

import argparse
import shlex
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch

from codesign.design.layout import LAYOUT
from codesign.optim.base import History, Told
from codesign.optim.configs import LABOConfig
from codesign.optim.labo import LABOOptimizer, LatentSpace
from codesign.optim.registry import make_optimizer
from codesign.optim.space import TrustRegion
from codesign.results import record as records

#: Sides of the latent box whose anchored step table 2 reports.
BOX_SIDES = (0.05, 0.2, 0.8, 1.6)
#: Standard deviation per coordinate of uniform designs, sqrt(1/12).
UNIFORM_SPREAD = 12**-0.5


def load(root: Path, prefixes: Sequence[str], budget: int) -> list[records.RunRecord]:
    """The records under ``root`` whose name starts with one of ``prefixes`` followed by
    ``-s<seed>`` and that hold at least ``budget`` evaluations (the longest per name)."""
    chosen: dict[str, records.RunRecord] = {}
    for run in records.find(root):
        name = run.meta["name"]
        head, _, seed = name.rpartition("-s")
        if head not in prefixes or not seed.isdigit() or len(run.records) < budget:
            continue
        if name not in chosen or len(run.records) > len(chosen[name].records):
            chosen[name] = run
    return [chosen[k] for k in sorted(chosen)]


def arrays(run: records.RunRecord, budget: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The first ``budget`` designs (N, 185), scores (N,) with NaN for rejected ones and
    training successes (N, n_tasks) with NaN rows for rejected ones."""
    rows = run.records[:budget]
    theta = np.array([r.theta for r in rows])
    scores = np.array([np.nan if r.score is None else r.score for r in rows])
    width = max(len(r.successes) for r in rows)
    labels = np.array([r.successes if len(r.successes) == width else [np.nan] * width
                       for r in rows], dtype=np.float64)
    return theta, scores, labels


def fingers(theta: np.ndarray) -> np.ndarray:
    """The finger count each design (N, 185) reads from theta (a run with ``fingers``
    fixed overrides it), shape (N,)."""
    return np.array([int(LAYOUT.values(t, "n_fingers")[0]) for t in theta])


def proposal_row(run: records.RunRecord, budget: int, init: int, batch: int) -> dict[str, Any]:
    """Table 1's figures of one run."""
    theta, scores, _ = arrays(run, budget)
    best = int(np.nanargmax(scores))
    count = fingers(theta)
    steps = []
    for i in range(init, len(theta)):
        told = (i // batch) * batch
        if np.isfinite(scores[:told]).any():
            j = int(np.nanargmax(scores[:told]))
            steps.append(np.abs(theta[i] - theta[j]).mean())
    later = slice(init, len(theta))
    return {
        "run": run.meta["name"], "best": float(scores[best]), "at": best + 1,
        "fingers": int(count[best]), "same": float((count[later] == count[best]).mean()),
        "rejected": float(np.isnan(scores[later]).mean()), "step": float(np.median(steps)),
        "mean": float(np.nanmean(scores[later])),
        "collapses": collapses(run, theta, scores, batch),
    }


class _CountedRegion(TrustRegion):
    """A trust region that notes the number of designs told at each of its resets."""

    def __post_init__(self) -> None:
        super().__post_init__()
        self.told = 0
        self.resets: list[int] = []

    def reset(self) -> None:
        self.resets.append(self.told)
        super().reset()


def collapses(run: records.RunRecord, theta: np.ndarray, scores: np.ndarray,
              batch: int) -> list[int] | None:
    """Evaluations (counts of designs told) after which the run's trust region collapsed,
    replayed from its designs ``theta`` (N, 185) and ``scores`` (N,; NaN: rejected); None
    for a run whose state holds no region (see the module docstring)."""
    saved = run.optimizer_state()
    state = None if saved is None else saved[1]
    if state is None or "length_init" not in state.get("config", {}):
        return None
    config = {**state["config"], **({"cache": False} if state["method"] == "labo" else {})}
    opt = make_optimizer(state["method"], state["dim"], state["seed"], **config)
    if getattr(opt, "region", None) is None:
        return None
    counted = opt.region = _CountedRegion.from_config(opt.config)
    for start in range(0, len(theta), batch):
        rows = slice(start, start + batch)
        counted.told = min(start + batch, len(theta))
        opt.tell(theta[rows], [None if np.isnan(v) else float(v) for v in scores[rows]])
    return counted.resets


def labo_optimizer(run: records.RunRecord) -> LABOOptimizer | None:
    """A LABO optimizer loaded with the run's last state, or None for another method."""
    saved = run.optimizer_state()
    if saved is None or saved[1].get("method") != "labo":
        return None
    state = saved[1]
    opt = LABOOptimizer(state["dim"], state["seed"],
                        LABOConfig(**{**state["config"], "cache": False}))
    opt.load_state_dict(state)
    return opt


def network_row(run: records.RunRecord, opt: LABOOptimizer, seed: int = 0) -> dict[str, Any]:
    """Tables 2 and 3's figures of one LABO run at its last state."""
    space: LatentSpace = opt.space  # type: ignore[assignment]
    X, y, labels = opt.history.X, opt.history.scores, opt.history.labels
    rng = np.random.default_rng(seed)

    def round_trip(A: np.ndarray) -> float:
        return float(np.abs(space.decode(space.encode(A)) - A).mean())

    order = np.argsort(-np.where(np.isnan(y), -np.inf, y))
    best = X[order[0]]
    center = space.encode(best[None])[0]
    k = len(center)
    steps = {}
    for side in BOX_SIDES:
        Z = np.clip(center + (rng.random((500, k)) - 0.5) * side, 0.0, 1.0)
        steps[side] = float(np.abs(space.decode(Z, (center, best)) - best).mean())
    row: dict[str, Any] = {
        "run": run.meta["name"], "top": round_trip(X[order[:10]]),
        "told": round_trip(X), "uniform": round_trip(rng.random((200, X.shape[1]))),
        "steps": steps, "spread": float(space.decode(rng.random((500, k))).std(0).mean()),
        "region": None if opt.region is None else opt.region.length,
    }
    ok = ~np.isnan(y)
    if labels is not None and space.model.predictor is not None:
        ok &= ~np.isnan(labels).any(axis=1)
        with torch.no_grad():
            p = space.model.predict(torch.as_tensor(space.encode(X[ok]),
                                                    dtype=torch.float32)).double().numpy()
        L = labels[ok]
        rate = L.mean(0)
        row.update(accuracy=float(((p > 0.5) == (L > 0.5)).mean()),
                   majority=float(np.maximum(rate, 1 - rate).mean()),
                   brier=float(((p - L) ** 2).mean()), brier_base=float(((rate - L) ** 2).mean()),
                   corr=float(np.corrcoef(p.mean(1), y[ok])[0, 1]), positives=float(L.mean()))
    return row


def drift_row(run: records.RunRecord, budget: int, batch: int) -> dict[str, Any]:
    """Table 4's figures of one LABO run, replayed (see the module docstring)."""
    saved = run.optimizer_state()
    assert saved is not None
    state = saved[1]
    theta, scores, labels = arrays(run, budget)
    config = LABOConfig(**{**state["config"], "cache": False})
    space = LatentSpace(theta.shape[1], state["seed"], config)
    history = History(theta.shape[1])
    drifts, hits, majority = [], [], []
    before = None
    for start in range(0, len(theta), batch):
        rows = slice(start, start + batch)
        if space.model.predictor is not None:
            ok = ~np.isnan(scores[rows])
            if ok.any():
                with torch.no_grad():
                    p = space.model.predict(torch.as_tensor(space.encode(theta[rows][ok]),
                                                            dtype=torch.float32)).numpy()
                hits.append(float(((p > 0.5) == (labels[rows][ok] > 0.5)).mean()))
                rate = np.nanmean(labels[:start], axis=0)
                majority.append(float(((rate > 0.5) == (labels[rows][ok] > 0.5)).mean()))
        history.add(Told(theta[rows], scores[rows], labels[rows]))
        if not config.n_init <= len(history) < len(theta):
            continue  # the run fits before each of its proposals, none after the last
        space.fit(history, seed=start // batch)
        after = space.encode(history.X)
        if before is not None:
            moved = np.abs(after[: len(before)] - before).mean(0)
            drifts.append(float((moved / np.maximum(after.std(0), 1e-9)).mean()))
        before = after
    q = np.percentile(drifts, [25, 50, 75])
    return {"run": run.meta["name"], "drift": q, "phases": len(drifts),
            "next": float(np.mean(hits)), "majority": float(np.mean(majority))}


def page(props: list[dict[str, Any]], nets: list[dict[str, Any]],
         drifts: list[dict[str, Any]], command: str) -> str:
    """The markdown page of the tables."""
    lines = ["# LABO diagnosis on recorded runs", "",
             f"Written by `{command}` (`benchmarks/labo_diagnosis.py` says what each "
             "column measures).", "", "## 1. Proposals", "",
             "| run | best | at | fingers of best | proposals with that count | rejected | "
             "step to best so far (per coordinate) | mean score of proposals | "
             "region collapses (after evaluation) |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    lines += [f"| {r['run']} | {r['best']:.2f} | {r['at']} | {r['fingers']} | "
              f"{r['same']:.2f} | {r['rejected']:.2f} | {r['step']:.3f} | {r['mean']:.2f} | "
              f"{_collapses(r['collapses'])} |" for r in props]
    if nets:
        sides = " | ".join(f"step, box {s}" for s in BOX_SIDES)
        lines += ["", "## 2. Networks (last state)", "",
                  f"| run | round trip, 10 best | all told | uniform | {sides} | "
                  "decoded spread | region side |",
                  "| --- " * (6 + len(BOX_SIDES)) + "|"]
        for r in nets:
            steps = " | ".join(f"{r['steps'][s]:.3f}" for s in BOX_SIDES)
            region = "-" if r["region"] is None else f"{r['region']:.3f}"
            lines.append(f"| {r['run']} | {r['top']:.3f} | {r['told']:.3f} | "
                         f"{r['uniform']:.3f} | {steps} | {r['spread']:.3f} | {region} |")
        lines += ["", f"Uniform designs spread {UNIFORM_SPREAD:.3f} per coordinate.", "",
                  "## 3. Predictor (told, simulated designs)", "",
                  "| run | accuracy | majority | Brier | base-rate Brier | "
                  "corr(mean p, score) | positive labels |",
                  "| --- | --- | --- | --- | --- | --- | --- |"]
        lines += [f"| {r['run']} | {r['accuracy']:.3f} | {r['majority']:.3f} | "
                  f"{r['brier']:.3f} | {r['brier_base']:.3f} | {r['corr']:.2f} | "
                  f"{r['positives']:.3f} |" for r in nets if "accuracy" in r]
    if drifts:
        lines += ["", "## 4. Drift (replayed)", "",
                  "| run | phases | latent drift per phase, median [IQR] (in std) | "
                  "predictor accuracy on the next batch | majority on the next batch |",
                  "| --- | --- | --- | --- | --- |"]
        lines += [f"| {r['run']} | {r['phases']} | {r['drift'][1]:.3f} "
                  f"[{r['drift'][0]:.3f}, {r['drift'][2]:.3f}] | {r['next']:.3f} | "
                  f"{r['majority']:.3f} |" for r in drifts]
    return "\n".join(lines) + "\n"


def _collapses(at: list[int] | None) -> str:
    """A cell of table 1's last column: ``-`` without a region, else ``n (e1, e2, ...)``."""
    if at is None:
        return "-"
    return f"{len(at)} ({', '.join(map(str, at))})" if at else "0"


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--records", type=Path, default=Path("results/table1"),
                        help="a folder of run records")
    parser.add_argument("--names", nargs="+", default=["labo-free"],
                        help="run names without their -s<seed> suffix")
    parser.add_argument("--budget", type=int, default=200, help="evaluations read per run")
    parser.add_argument("--init", type=int, default=10, help="initial designs left out")
    parser.add_argument("--batch", type=int, default=2)
    parser.add_argument("--drift", nargs="*", default=[], help="run names to replay")
    parser.add_argument("--out", type=Path, help="markdown file (default: print only)")
    args = parser.parse_args(argv)
    if args.budget <= args.init or args.init < 0 or args.batch < 1:
        parser.error("need --budget > --init >= 0 and --batch >= 1")
    torch.set_num_threads(1)
    runs = load(args.records, args.names, args.budget)
    if not runs:
        parser.error(f"no run named {', '.join(args.names)}-s<seed> with {args.budget} "
                     f"evaluations under {args.records}")
    props = [proposal_row(r, args.budget, args.init, args.batch) for r in runs]
    nets = []
    for run in runs:
        opt = labo_optimizer(run)
        if opt is not None:
            nets.append(network_row(run, opt))
    replay = [r for r in runs if r.meta["name"] in args.drift]
    missing = sorted(set(args.drift) - {r.meta["name"] for r in replay})
    if missing:
        parser.error(f"--drift names no loaded run: {', '.join(missing)}")
    drifts = [drift_row(r, args.budget, args.batch) for r in replay]
    command = "python benchmarks/labo_diagnosis.py " + shlex.join(
        sys.argv[1:] if argv is None else list(argv))
    text = page(props, nets, drifts, command)
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text)
    print(text, end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
