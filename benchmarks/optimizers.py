"""Benchmark of the optimizers on standard high-dimensional test problems, run as the app
runs them: d = 185, batches of 2 (ask 2, score, tell 2), 200 evaluations.

One run is (problem, method, seed) and writes one small JSON file under
``benchmarks/results/optimizers/``: the scores in told order, the best value after every
tell (budgets 50, 100 and 200 are read off this one trajectory), the seconds of every ask
and tell with the phase times the optimizer reports (``last_timings``: training, GP fit,
acquisition), what the GP learned (its lengthscales, when the optimizer exposes ``gp``),
the method's resolved config, a fingerprint of the code it ran and the git commit. A file
that exists is skipped, so runs can be split over several calls and resumed.

Initial designs: every method of a seed starts from the same designs. They are the first
rows of ``numpy.random.default_rng(seed).random((n, 185))``, which is what ``uniform``
proposes for that seed; a method whose config has ``n_init`` is *told* its first
``n_init`` of them before its first ask (so it skips its own random phase). CMA-ES has no
initial design: its first population is sampled around its ``x0``.

The problem instance is seeded by the run's seed too (random axes, rotation, mirrored
coordinates), so seeds average over instances, and methods of a seed meet the same one.

A method is a name of ``codesign.optim.make_optimizer``, or a named configuration of
``codesign.optim.presets`` (``bo_paper``, ``labo_paper``, ...), optionally followed by
``:key=value,...`` options.

Examples::

    python benchmarks/optimizers.py run --method uniform cmaes --seeds 0-9
    python benchmarks/optimizers.py run --problem hartmann6 --method bo labo_paper --seeds 0
    python benchmarks/optimizers.py run --method "bo:num_restarts=4" --seeds 0-2
    python benchmarks/optimizers.py aggregate --out docs/optimizers_benchmark.md
"""

from __future__ import annotations

import argparse
import ast
import datetime
import hashlib
import importlib.util
import json
import os
import platform
import re
import shlex
import subprocess
import sys
import time
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch

from codesign.optim import make_optimizer, optimizer_class
from codesign.optim.base import Optimizer
from codesign.optim.synthetic import make_problem, tell_rewards

REPO = Path(__file__).resolve().parents[1]
RESULTS = REPO / "benchmarks" / "results" / "optimizers"
DIM = 185
BATCH = 2
BUDGET = 200
BUDGETS = (50, 100, 200)
#: The benchmark's problems (names of ``codesign.optim.synthetic``), in report order.
BENCH_PROBLEMS = ("hartmann6", "hartmann6_rotated", "branin", "ackley", "conditional")
#: Optimizer names (named configurations resolved) that are not model-based: the baselines.
BASELINES = ("uniform", "cmaes")
#: Optimizer names of the peers from other libraries (Optuna, Nevergrad), listed last.
PEERS = ("tpe", "ngopt")
#: Bumped whenever the run protocol of this script changes (it is part of every run's tag).
HARNESS_VERSION = 1
#: Phase names of ``last_timings`` in report order, with their column titles.
PHASES = {"prepare": "training (prepare)", "fit": "fit", "acquisition": "acquisition"}
#: The report keeps whatever follows this line in the file it replaces (hand-written notes).
NOTES_MARKER = "<!-- notes: kept by the aggregate command -->"
#: Seeds a target needs per problem before it can be decided.
TARGET_SEEDS = 10


# ---------------------------------------------------------------------------- arguments


def parse_method(spec: str) -> tuple[str, dict[str, Any]]:
    """Split a method spec ``name`` or ``name:key=value,key=value`` into name and options.

    Values are read as JSON where they parse (numbers, true/false, null), else as strings.

    Raises:
        ValueError: For an option without ``=``.
    """
    name, _, rest = spec.partition(":")
    options: dict[str, Any] = {}
    for item in filter(None, rest.split(",")):
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ValueError(f"method option {item!r} in {spec!r} must be key=value")
        try:
            options[key] = json.loads(value)
        except json.JSONDecodeError:
            options[key] = value
    return name, options


def resolve_method(spec: str) -> tuple[str, dict[str, Any]]:
    """The optimizer name and options of a method spec: a named configuration of
    ``codesign.optim.presets`` (e.g. ``bo_paper``) is expanded, explicit options win.
    """
    name, options = parse_method(spec)
    try:
        from codesign.optim.presets import PRESETS
    except ImportError:  # a checkout from before the named configurations
        return name, options
    if name in PRESETS:
        method, preset_options = PRESETS[name]
        return method, {**preset_options, **options}
    return name, options


def method_name(spec: str) -> str:
    """The optimizer a method spec runs (``cmaes_paper`` -> ``cmaes``)."""
    return resolve_method(spec)[0]


def parse_seeds(items: Sequence[str]) -> list[int]:
    """Seeds from items such as ``0``, ``3`` or ``0-9`` (inclusive ranges).

    Raises:
        ValueError: For anything other than non-negative integers and ranges of them.
    """
    seeds: list[int] = []
    for item in items:
        match = re.fullmatch(r"(\d+)(?:-(\d+))?", item)
        if not match:
            raise ValueError(f"seed {item!r} must be an integer >= 0 or a range like 0-9")
        low, high = int(match[1]), int(match[2] or match[1])
        if high < low:
            raise ValueError(f"seed range {item!r} is empty")
        seeds.extend(range(low, high + 1))
    return sorted(set(seeds))


# ------------------------------------------------------------------ provenance of a run


def _module_file(module: str) -> Path | None:
    try:
        spec = importlib.util.find_spec(module)
    except (ImportError, ValueError):  # a name imported from a module, not a module
        return None
    return Path(spec.origin) if spec and spec.origin and spec.origin.endswith(".py") else None


def code_files(modules: Sequence[str]) -> list[Path]:
    """The source files of ``modules`` and of every ``codesign`` module they import,
    transitively (read from the import statements), sorted.
    """
    seen: dict[str, Path] = {}
    todo = list(modules)
    while todo:
        module = todo.pop()
        if module in seen:
            continue
        path = _module_file(module)
        if path is None:
            continue
        seen[module] = path
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
            elif isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            else:
                continue
            todo.extend(n for n in names if n.split(".")[0] == "codesign")
    return sorted(set(seen.values()))


def code_fingerprint(optimizer: Optimizer) -> dict[str, Any]:
    """A digest of the code a run depends on: the optimizer's module and its transitive
    ``codesign`` imports, the problems' module, and ``HARNESS_VERSION``."""
    files = code_files([type(optimizer).__module__, "codesign.optim.synthetic"])
    digest = hashlib.sha256(f"harness {HARNESS_VERSION}\n".encode())
    for path in files:
        digest.update(path.name.encode() + b"\n" + path.read_bytes())
    root = REPO / "src"
    names = [str(p.relative_to(root)) if p.is_relative_to(root) else str(p) for p in files]
    return {"digest": digest.hexdigest()[:16], "files": names, "harness": HARNESS_VERSION}


def git_state() -> dict[str, Any]:
    """The checkout's commit and whether ``src/`` or this script differ from it."""

    def git(*args: str) -> str:
        out = subprocess.run(["git", "-C", str(REPO), *args], capture_output=True, text=True)
        return out.stdout.strip() if out.returncode == 0 else ""

    commit = git("rev-parse", "HEAD") or None
    dirty = bool(git("status", "--porcelain", "--", "src", "benchmarks/optimizers.py"))
    return {"commit": commit, "dirty": dirty}


def run_tag(config: dict[str, Any], code: dict[str, Any], budget: int, batch: int) -> str:
    """Short digest of what makes two runs of a (problem, method, seed) comparable."""
    key = json.dumps({"config": config, "code": code["digest"], "b": budget, "q": batch})
    return hashlib.sha256(key.encode()).hexdigest()[:10]


def result_path(root: Path, problem: str, method: str, seed: int, tag: str) -> Path:
    """``root/<problem>/<method>/seed<NN>-<tag>.json`` (the method spec made file-safe)."""
    slug = re.sub(r"[^A-Za-z0-9_.=-]+", "_", method)
    return root / problem / slug / f"seed{seed:02d}-{tag}.json"


# ------------------------------------------------------------------------------ one run


def initial_designs(seed: int, n: int, dim: int) -> np.ndarray:
    """The seed's shared initial designs, shape (n, dim): uniform's draws for that seed."""
    return np.random.default_rng(seed).random((n, dim))


def initial_design_size(optimizer: Optimizer) -> int:
    """Designs to tell before the first ask: the config's ``n_init`` if it has one, else 0."""
    n_init = getattr(optimizer.config, "n_init", None)
    return n_init if isinstance(n_init, int) and not isinstance(n_init, bool) else 0


def gp_lengthscales(optimizer: Optimizer) -> dict[str, Any] | None:
    """The ARD lengthscales of the optimizer's current GP (attribute ``gp``), or None.

    Returns:
        ``{"input_dim": k, "values": [k floats]}`` from the first kernel of the GP whose
        lengthscale has one entry per input.
    """
    gp = getattr(optimizer, "gp", None)
    if not isinstance(gp, torch.nn.Module) or not getattr(gp, "train_inputs", None):
        return None
    k = gp.train_inputs[0].shape[-1]
    for module in gp.modules():
        lengthscale = getattr(module, "lengthscale", None)
        if isinstance(lengthscale, torch.Tensor) and lengthscale.shape[-1] == k:
            values = lengthscale.detach().reshape(-1, k)[0].double().tolist()
            return {"input_dim": int(k), "values": values}
    return None


def run_one(
    problem_name: str,
    method: str,
    seed: int,
    budget: int = BUDGET,
    batch: int = BATCH,
    dim: int = DIM,
    optimizer: Optimizer | None = None,
) -> dict[str, Any]:
    """Run one method on one problem instance and return its record (see the module doc).

    Args:
        problem_name: A name of ``codesign.optim.synthetic``.
        method: A method spec (``resolve_method``).
        seed: Seed of the optimizer, the problem instance and the initial designs.
        budget: Evaluations.
        batch: Designs per ask.
        dim: Dimension of the cube.
        optimizer: The optimizer, if already made from ``method`` (else it is made here).

    Returns:
        The record: plain data, ready for JSON.
    """
    name, options = resolve_method(method)
    problem = make_problem(problem_name, dim, seed=seed)
    if optimizer is None:
        known = {"structure": problem.structure} if hasattr(problem, "structure") and \
            optimizer_class(name).uses_structure else {}
        optimizer = make_optimizer(name, dim, seed, **options, **known)
    code = code_fingerprint(optimizer)
    config = optimizer.config.to_dict()
    n_given = min(initial_design_size(optimizer), budget)
    designs = initial_designs(seed, budget, dim)
    started, load_start = time.time(), os.getloadavg()[0]
    clock, cpu_clock = time.perf_counter(), time.process_time()

    scores: list[float] = []
    best: list[float] = []
    n_evals: list[int] = []
    iterations: list[dict[str, Any]] = []
    lengthscales: dict[str, Any] = {}
    first_asks: list[np.ndarray] = []

    def tell(X: np.ndarray) -> float:
        y = problem(X)
        start = time.perf_counter()
        tell_rewards(optimizer, problem, X, y)
        seconds = time.perf_counter() - start
        scores.extend(float(v) for v in y)
        best.append(max(scores))
        n_evals.append(len(scores))
        return seconds

    init_tell_s = sum(tell(designs[i : i + batch]) for i in range(0, n_given, batch))
    while len(scores) < budget:
        n_told = len(scores)
        timings_before = getattr(optimizer, "last_timings", None)
        start, cpu_start = time.perf_counter(), time.process_time()
        X = optimizer.ask(min(batch, budget - n_told))
        ask_s, ask_cpu_s = time.perf_counter() - start, time.process_time() - cpu_start
        timings = getattr(optimizer, "last_timings", None)
        phases = dict(timings) if timings is not timings_before and timings else {}
        if len(first_asks) < 5:
            first_asks.append(X)
        if n_told + len(X) in (*BUDGETS, budget):
            snapshot = gp_lengthscales(optimizer)
            if snapshot is not None:
                lengthscales[str(n_told + len(X))] = {"n_told": n_told, **snapshot}
        tell_s = tell(X)
        iterations.append(
            {
                "n_told": n_told,
                "ask_s": ask_s,
                "ask_cpu_s": ask_cpu_s,
                "tell_s": tell_s,
                "phases": phases,
            }
        )

    asked = np.concatenate(first_asks)
    own_draws_match = bool(np.array_equal(asked, designs[n_given : n_given + len(asked)]))
    extra = {
        key: getattr(optimizer, key)
        for key in ("pretrained_from_cache", "restarts")
        if isinstance(getattr(optimizer, key, None), bool | int)
    }
    return {
        "problem": problem_name,
        "dim": dim,
        "optimum": problem.optimum,
        "method": method,
        "method_name": name,
        "options": options,
        "config": config,
        "seed": seed,
        "budget": budget,
        "batch": batch,
        "initial_design": {
            "given": n_given,
            "first_asks_are_the_shared_designs": own_draws_match,
        },
        "scores": scores,
        "best": best,
        "n_evals": n_evals,
        "init_tell_s": init_tell_s,
        "iterations": iterations,
        "lengthscales": lengthscales,
        "extra": extra,
        "seconds": time.perf_counter() - clock,
        "cpu_seconds": time.process_time() - cpu_clock,
        "started": datetime.datetime.fromtimestamp(started, datetime.UTC).isoformat(),
        "loadavg": [load_start, os.getloadavg()[0]],
        "host": {"name": platform.node(), "cpus": os.cpu_count(), "cpu": platform.processor()},
        "code": code,
        "tag": run_tag(config, code, budget, batch),
        "git": git_state(),
        "versions": _versions(),
        "argv": sys.argv[1:],
    }


def _versions() -> dict[str, str]:
    from importlib.metadata import PackageNotFoundError, version

    out = {"python": sys.version.split()[0]}
    packages = ("numpy", "torch", "botorch", "gpytorch", "cma", "pytorch-lightning", "optuna",
                "nevergrad")
    for package in packages:
        try:
            out[package] = version(package)
        except PackageNotFoundError:
            continue
    return out


def run_slice(
    problems: Sequence[str],
    methods: Sequence[str],
    seeds: Sequence[int],
    root: Path = RESULTS,
    budget: int = BUDGET,
    batch: int = BATCH,
    dim: int = DIM,
) -> list[Path]:
    """Run every (seed, problem, method) of the slice, seed-major, skipping existing files.

    Returns:
        The files written.
    """
    written = []
    for seed in seeds:
        for problem_name in problems:
            for method in methods:
                name, options = resolve_method(method)
                optimizer = make_optimizer(name, dim, seed, **options)
                tag = run_tag(
                    optimizer.config.to_dict(), code_fingerprint(optimizer), budget, batch
                )
                path = result_path(root, problem_name, method, seed, tag)
                if path.exists():
                    print(f"skip {path.relative_to(root)} (exists)", flush=True)
                    continue
                record = run_one(problem_name, method, seed, budget, batch, dim, optimizer)
                path.parent.mkdir(parents=True, exist_ok=True)
                tmp = path.with_suffix(".tmp")
                tmp.write_text(json.dumps(record, separators=(",", ":")) + "\n")
                tmp.replace(path)
                written.append(path)
                best = {b: round(best_at(record, b), 4) for b in BUDGETS if b <= budget}
                print(
                    f"{problem_name} {method} seed {seed}: best {best}, "
                    f"{record['seconds']:.0f} s -> {path.relative_to(root)}",
                    flush=True,
                )
    return written


# ---------------------------------------------------------------------------- aggregate


def best_at(record: dict[str, Any], budget: int) -> float:
    """Best score within the first ``budget`` evaluations."""
    return float(max(record["scores"][:budget]))


def load_records(root: Path) -> list[dict[str, Any]]:
    """Every result file under ``root``, with its path under ``"file"``."""
    records = []
    for path in sorted(root.rglob("*.json")):
        record = json.loads(path.read_text())
        record["file"] = str(path.relative_to(root))
        records.append(record)
    return records


def select_cells(
    records: list[dict[str, Any]],
) -> tuple[dict[tuple[str, str], list[dict[str, Any]]], list[str]]:
    """Per (problem, method) the runs combined in the report, and notes on the others.

    A cell combines only runs of one tag (same resolved config, code fingerprint, budget
    and batch): per method its newest tag (the latest start), so the tables show each
    method's current code and config. Runs of other tags are never combined: the notes
    list them with their median best value.
    """
    by_cell: dict[tuple[str, str], dict[str, list[dict[str, Any]]]] = defaultdict(
        lambda: defaultdict(list)
    )
    newest: dict[str, tuple[str, str]] = {}
    for r in records:
        by_cell[(r["problem"], r["method"])][r["tag"]].append(r)
        if r["method"] not in newest or r["started"] > newest[r["method"]][0]:
            newest[r["method"]] = (r["started"], r["tag"])
    cells, notes = {}, []
    for (problem, method), tags in sorted(by_cell.items()):
        tag = newest[method][1]
        if tag in tags:
            cells[(problem, method)] = sorted(tags[tag], key=lambda r: r["seed"])
        for other, runs in tags.items():
            if other != tag:
                seeds = ", ".join(str(r["seed"]) for r in sorted(runs, key=lambda r: r["seed"]))
                median = np.median([best_at(r, BUDGETS[-1]) for r in runs])
                notes.append(
                    f"{problem} / {method}: {len(runs)} run(s) of an older tag {other} not "
                    f"combined (seeds {seeds}; commit {_commits(runs)}; config "
                    f"`{json.dumps(runs[0]['config'], separators=(',', ':'))}`; median best @ "
                    f"{BUDGETS[-1]}: {median:.3f})"
                )
    return cells, notes


def _commits(runs: list[dict[str, Any]]) -> str:
    names = sorted(
        {f"{(r['git']['commit'] or '?')[:7]}{'+dirty' if r['git']['dirty'] else ''}" for r in runs}
    )
    return ", ".join(names)


def _median_iqr(values: Sequence[float]) -> str:
    v = np.asarray(values)
    q1, q2, q3 = np.quantile(v, [0.25, 0.5, 0.75])
    return f"{q2:.3f} [{q1:.3f}, {q3:.3f}]"


def _ordered(methods: set[str]) -> list[str]:
    def key(m: str) -> tuple[int, str]:
        name = method_name(m)
        if name in BASELINES:
            return (BASELINES.index(name), m)
        return (len(BASELINES) + (name in PEERS), m)

    return sorted(methods, key=key)


def _problems(cells: dict[tuple[str, str], Any]) -> list[str]:
    present = {p for p, _ in cells}
    return [p for p in BENCH_PROBLEMS if p in present] + sorted(present - set(BENCH_PROBLEMS))


def paired(
    a: list[dict[str, Any]], b: list[dict[str, Any]], budget: int
) -> list[tuple[float, float]]:
    """Best values at ``budget`` of the seeds both cells ran, as (a, b) pairs."""
    bs = {r["seed"]: best_at(r, budget) for r in b}
    return [(best_at(r, budget), bs[r["seed"]]) for r in a if r["seed"] in bs]


def wins(pairs: list[tuple[float, float]]) -> float:
    """Seeds on which the first beats the second; a tie counts one half."""
    return sum(1.0 if x > y else 0.5 if x == y else 0.0 for x, y in pairs)


def check_targets(cells: dict[tuple[str, str], list[dict[str, Any]]]) -> list[str]:
    """Lines saying, per model-based method, whether it meets the benchmark's targets.

    At 200 evaluations the method's median best must exceed uniform's and CMA-ES's (the
    better of the ``cmaes`` variants) on every problem, and it must beat uniform on at
    least 8 of 10 paired seeds; at 100 evaluations the same on at least 3 of 4 problems.
    A problem with fewer than ``TARGET_SEEDS`` paired seeds is undecided either way.
    """
    problems = _problems(cells)
    methods = _ordered({m for _, m in cells})
    model_based = [m for m in methods if method_name(m) not in (*BASELINES, *PEERS)]
    lines = []
    for method in model_based:
        verdicts = {}
        for budget in (200, 100):
            per_problem = []
            for problem in problems:
                runs = cells.get((problem, method), [])
                uniform = cells.get((problem, "uniform"), [])
                cmaes = [
                    cells[(problem, m)]
                    for m in methods
                    if method_name(m) == "cmaes" and (problem, m) in cells
                ]
                if not runs or not uniform or not cmaes:
                    per_problem.append((problem, None, "missing runs"))
                    continue
                median = float(np.median([best_at(r, budget) for r in runs]))
                u_median = float(np.median([best_at(r, budget) for r in uniform]))
                c_median = max(float(np.median([best_at(r, budget) for r in c])) for c in cmaes)
                pairs = paired(runs, uniform, budget)
                won = wins(pairs)
                text = (
                    f"median {median:.3f} vs uniform {u_median:.3f}, CMA-ES {c_median:.3f}; "
                    f"beats uniform on {won:g}/{len(pairs)} seeds"
                )
                ok_median = median > u_median and median > c_median
                if len(pairs) < TARGET_SEEDS:
                    lean = "ahead" if ok_median else "behind"
                    per_problem.append((problem, None, f"{text} (so far {lean} in median)"))
                else:
                    share = won / len(pairs)
                    per_problem.append((problem, ok_median and share >= 0.8, text))
            needed = len(problems) if budget == 200 else min(3, len(problems))
            passed = sum(ok is True for _, ok, _ in per_problem)
            failed = sum(ok is False for _, ok, _ in per_problem)
            if passed >= needed:
                verdict = "MET"
            elif len(problems) - failed < needed:
                verdict = "NOT MET"
            else:
                verdict = "UNDECIDED (too few seeds)"
            verdicts[budget] = verdict
            lines.append(
                f"- **{method} at {budget} evaluations** (needs {needed} of "
                f"{len(problems)} problems): **{verdict}**"
            )
            for problem, ok, text in per_problem:
                mark = {True: "pass", False: "fail", None: "undecided"}[ok]
                lines.append(f"  - {problem}: {mark}: {text}")
        outcomes = set(verdicts.values())
        both = ("MET" if outcomes == {"MET"} else "NOT MET" if "NOT MET" in outcomes
                else "not met (yet)")
        lines.append(f"  - overall for {method}: {both}")
    if len(problems) < len(BENCH_PROBLEMS):
        lines.append(f"- Only {len(problems)} of the {len(BENCH_PROBLEMS)} problems have runs.")
    return lines


def peer_lines(cells: dict[tuple[str, str], list[dict[str, Any]]], budget: int = 200) -> list[str]:
    """Per problem, the project's leading method at ``budget`` against each peer (median
    difference, paired wins), then whether one project method is ahead of every peer on
    every problem."""
    methods = _ordered({m for _, m in cells})
    peers = [m for m in methods if method_name(m) in PEERS]
    own = [m for m in methods if method_name(m) not in (*BASELINES, *PEERS)]
    if not peers or not own:
        return ["- No peer or no project method has runs."]

    def median(problem: str, method: str) -> float | None:
        runs = cells.get((problem, method))
        return float(np.median([best_at(r, budget) for r in runs])) if runs else None

    lines, ahead_everywhere = [], set(own)
    for problem in _problems(cells):
        mine = {m: v for m in own if (v := median(problem, m)) is not None}
        if not mine:
            continue
        lead = max(mine, key=mine.__getitem__)
        parts = []
        for peer in peers:
            theirs = median(problem, peer)
            if theirs is None:
                parts.append(f"{peer}: no runs")
                continue
            pairs = paired(cells[(problem, lead)], cells[(problem, peer)], budget)
            gap = mine[lead] - theirs
            parts.append(f"{peer} {theirs:.3f} ({'ahead' if gap > 0 else 'BEHIND'} by "
                         f"{abs(gap):.3f}; {lead} wins {wins(pairs):g}/{len(pairs)} seeds)")
            ahead_everywhere -= {m for m, v in mine.items() if v <= theirs}
        lines.append(f"- {problem}: {lead} {mine[lead]:.3f} vs " + "; ".join(parts))
    ahead_everywhere -= {m for m in own for p in _problems(cells) if median(p, m) is None}
    names = ", ".join(m for m in own if m in ahead_everywhere) or "none"
    lines.append(f"- Ahead of every peer in median on every problem at {budget}: {names}.")
    return lines


def bo_lines(cells: dict[tuple[str, str], list[dict[str, Any]]], budget: int = 200) -> list[str]:
    """Per project method other than ``bo``: on how many problems its median at ``budget``
    is at least ``bo``'s (over the seeds it ran), and on how many it beats uniform on at
    least 8 of 10 paired seeds (LABO's targets, docs/labo.md); a problem short of
    ``TARGET_SEEDS`` seeds says so."""
    methods = _ordered({m for _, m in cells})
    own = [m for m in methods if method_name(m) not in (*BASELINES, *PEERS) and m != "bo"]
    problems = _problems(cells)
    lines = []
    for method in own:
        at_least_bo = beats_uniform = 0
        parts = []
        for problem in problems:
            runs, bo, uniform = (cells.get((problem, m)) for m in (method, "bo", "uniform"))
            if not runs or not bo or not uniform:
                parts.append(f"{problem}: missing runs")
                continue
            median = float(np.median([best_at(r, budget) for r in runs]))
            seeds = {r["seed"] for r in runs}
            bo_seeds = [best_at(r, budget) for r in bo if r["seed"] in seeds]
            if not bo_seeds:
                parts.append(f"{problem}: no `bo` run of its seeds")
                continue
            bo_median = float(np.median(bo_seeds))
            pairs = paired(runs, uniform, budget)
            won = wins(pairs)
            at_least_bo += median >= bo_median
            beats_uniform += len(pairs) >= TARGET_SEEDS and won / len(pairs) >= 0.8
            short = "" if len(pairs) >= TARGET_SEEDS else f", {len(pairs)} of {TARGET_SEEDS} seeds"
            parts.append(f"{problem}: {median:.3f} vs bo {bo_median:.3f}, beats uniform on "
                         f"{won:g}/{len(pairs)}{short}")
        lines.append(f"- **{method}**: median at least `bo`'s on {at_least_bo} of "
                     f"{len(problems)} problems, ahead of uniform on 8 of 10 seeds or more on "
                     f"{beats_uniform} of {len(problems)} ({'; '.join(parts)})")
    return lines or ["- No project method other than `bo` has runs."]


def quality_table(cells: dict[tuple[str, str], list[dict[str, Any]]]) -> list[str]:
    lines = [
        "| problem (optimum) | method | seeds | "
        + " | ".join(f"best @ {b}" for b in BUDGETS)
        + " |",
        "|---|---|---|" + "---|" * len(BUDGETS),
    ]
    for problem in _problems(cells):
        for method in _ordered({m for p, m in cells if p == problem}):
            runs = cells[(problem, method)]
            cols = [_median_iqr([best_at(r, b) for r in runs]) for b in BUDGETS]
            optimum = runs[0]["optimum"]
            lines.append(
                f"| {problem} ({optimum:.3f}) | {method} | {len(runs)} | " + " | ".join(cols) + " |"
            )
    return lines


def win_tables(cells: dict[tuple[str, str], list[dict[str, Any]]]) -> list[str]:
    """Per problem, the seeds on which each row method beats each column method."""
    lines = [
        "Cell: seeds on which the row beats the column at 200 evaluations, then at 100 "
        "(a tie counts 1/2), over the seeds both ran.",
        "",
    ]
    for problem in _problems(cells):
        methods = _ordered({m for p, m in cells if p == problem})
        lines += [
            f"**{problem}**",
            "",
            "| row beats column | " + " | ".join(methods) + " |",
            "|---|" + "---|" * len(methods),
        ]
        for a in methods:
            row = []
            for b in methods:
                counts = []
                for budget in (200, 100):
                    pairs = paired(cells[(problem, a)], cells[(problem, b)], budget)
                    counts.append(f"{wins(pairs):g}/{len(pairs)}")
                row.append("" if a == b else " · ".join(counts))
            lines.append(f"| {a} | " + " | ".join(row) + " |")
        lines.append("")
    return lines


def timing_table(cells: dict[tuple[str, str], list[dict[str, Any]]]) -> list[str]:
    """Mean seconds per iteration (one ask of 2 and its tell) over the runs' iterations."""
    found = {
        k for runs in cells.values() for r in runs for it in r["iterations"] for k in it["phases"]
    }
    known = [k for k in PHASES if k in found]
    phases = known + sorted(found - set(known))
    header = ["ask", "tell", *(PHASES.get(k, k) for k in phases)]
    lines = [
        "| method | problem | runs | "
        + " | ".join(f"{h} s" for h in header)
        + " | ask CPU s | ask s at the last iteration | minutes per run (CPU) |",
        "|---|---|---|" + "---|" * (len(header) + 3),
    ]
    for method in _ordered({m for _, m in cells}):
        for problem in _problems(cells):
            runs = cells.get((problem, method))
            if not runs:
                continue
            its = [it for r in runs for it in r["iterations"]]
            cols = [np.mean([it["ask_s"] for it in its]), np.mean([it["tell_s"] for it in its])]
            modelled = [it for it in its if it["phases"]]
            for phase in phases:
                values = [it["phases"].get(phase, 0.0) for it in modelled]
                cols.append(np.mean(values) if values else np.nan)
            cpu = [it["ask_cpu_s"] for it in its if "ask_cpu_s" in it]
            cols.append(np.mean(cpu) if cpu else np.nan)
            last = np.mean([r["iterations"][-1]["ask_s"] for r in runs])
            minutes = np.mean([r["seconds"] for r in runs]) / 60
            cpu_minutes = np.mean([_cpu_seconds(r) for r in runs]) / 60
            lines.append(
                f"| {method} | {problem} | {len(runs)} | "
                + " | ".join("" if np.isnan(c) else f"{c:.3f}" for c in cols)
                + f" | {last:.2f} | {minutes:.1f} ({cpu_minutes:.1f}) |"
            )
    return lines


def lengthscale_table(cells: dict[tuple[str, str], list[dict[str, Any]]]) -> list[str]:
    """Median GP lengthscale on active and inactive coordinates, per cell and budget."""
    lines = [
        "| problem | method | evaluations | GP inputs | median lengthscale: active | "
        "inactive | active among the k shortest |",
        "|---|---|---|---|---|---|---|",
    ]
    for problem in _problems(cells):
        for method in _ordered({m for p, m in cells if p == problem}):
            runs = cells[(problem, method)]
            for budget in BUDGETS:
                snaps = [(r, r["lengthscales"].get(str(budget))) for r in runs]
                snaps = [(r, s) for r, s in snaps if s]
                if not snaps:
                    continue
                k_in = snaps[0][1]["input_dim"]
                if k_in != snaps[0][0]["dim"]:
                    values = np.concatenate([s["values"] for _, s in snaps])
                    lines.append(
                        f"| {problem} | {method} | {budget} | {k_in} (latent) | "
                        f"all: {np.median(values):.3g} | | |"
                    )
                    continue
                act, inact, hits, k_act = [], [], [], 0
                for r, s in snaps:
                    inst = make_problem(problem, r["dim"], seed=r["seed"])
                    values = np.asarray(s["values"])
                    active = list(inst.active)
                    k_act = len(active)
                    act.extend(values[active])
                    inact.extend(values[list(inst.inactive)])
                    if inst.inactive:
                        shortest = set(np.argsort(values)[:k_act].tolist())
                        hits.append(len(shortest & set(active)))
                inactive = f"{np.median(inact):.3g}" if inact else "(none: all active)"
                found = f"{np.median(hits):g} of {k_act} (median)" if hits else ""
                lines.append(
                    f"| {problem} | {method} | {budget} | {k_in} | {np.median(act):.3g} | "
                    f"{inactive} | {found} |"
                )
    return lines


def _cpu_seconds(record: dict[str, Any]) -> float:
    """CPU seconds of a run (wall seconds for records from before CPU time was kept)."""
    return float(record.get("cpu_seconds", record["seconds"]))


def cost_table(cells: dict[tuple[str, str], list[dict[str, Any]]]) -> tuple[list[str], float]:
    """Core-hours (CPU hours of the single-threaded runs) spent, and left to reach
    ``TARGET_SEEDS`` seeds per cell, per method."""
    lines = [
        "| method | runs | mean CPU minutes per run | core-hours spent | core-hours left |",
        "|---|---|---|---|---|",
    ]
    total_left = 0.0
    problems = BENCH_PROBLEMS
    for method in _ordered({m for _, m in cells}):
        runs = [r for p in problems for r in cells.get((p, method), [])]
        if not runs:
            continue
        per_run = np.mean([_cpu_seconds(r) for r in runs])
        missing = sum(max(0, TARGET_SEEDS - len(cells.get((p, method), []))) for p in problems)
        spent = sum(_cpu_seconds(r) for r in runs) / 3600
        left = missing * per_run / 3600
        total_left += left
        lines.append(f"| {method} | {len(runs)} | {per_run / 60:.1f} | {spent:.2f} | {left:.2f} |")
    return lines, total_left


def winners(cells: dict[tuple[str, str], list[dict[str, Any]]]) -> list[str]:
    """Per problem and budget, the method with the highest median best value."""
    lines = []
    for problem in _problems(cells):
        parts = []
        for budget in BUDGETS:
            medians = {
                m: float(np.median([best_at(r, budget) for r in runs]))
                for (p, m), runs in cells.items()
                if p == problem
            }
            top = max(medians, key=medians.__getitem__)
            parts.append(f"{budget}: {top} ({medians[top]:.3f})")
        lines.append(f"- {problem}: " + "; ".join(parts))
    return lines


def continue_commands(cells: dict[tuple[str, str], list[dict[str, Any]]]) -> list[str]:
    """Commands that run the seeds each cell still lacks (of 0 .. TARGET_SEEDS - 1)."""
    lines = []
    for method in _ordered({m for _, m in cells}):
        for problem in BENCH_PROBLEMS:
            have = {r["seed"] for r in cells.get((problem, method), [])}
            missing = [s for s in range(TARGET_SEEDS) if s not in have]
            if missing:
                lines.append(
                    f"    python benchmarks/optimizers.py run --problem {problem} "
                    f"--method {shlex.quote(method)} --seeds {' '.join(map(str, missing))}"
                )
    return lines


def provenance_table(cells: dict[tuple[str, str], list[dict[str, Any]]]) -> list[str]:
    lines = ["| method | problem | seeds | tag | commit(s) | config |", "|---|---|---|---|---|---|"]
    for method in _ordered({m for _, m in cells}):
        for problem in _problems(cells):
            runs = cells.get((problem, method))
            if not runs:
                continue
            seeds = ",".join(str(r["seed"]) for r in runs)
            config = json.dumps(runs[0]["config"], separators=(",", ":"))
            lines.append(
                f"| {method} | {problem} | {seeds} | {runs[0]['tag']} | {_commits(runs)} | "
                f"`{config}` |"
            )
    return lines


def _command(argv: list[str]) -> str:
    """A run's arguments, less ``--results`` where it named the default folder's path."""
    default = str(RESULTS.relative_to(REPO))
    out: list[str] = []
    for arg in argv:
        if out and out[-1] == "--results" and arg.rstrip("/").endswith(default):
            out.pop()
            continue
        out.append(arg)
    return shlex.join(out)


def aggregate(
    records: list[dict[str, Any]],
    command: str,
    sources: Sequence[str] = ("benchmarks/results/optimizers",),
) -> tuple[str, list[str]]:
    """The markdown report of all runs, and the target lines (also in the report)."""
    cells, notes = select_cells(records)
    targets = check_targets(cells)
    cost, left = cost_table(cells)
    commands = sorted({"python benchmarks/optimizers.py " + _command(r["argv"]) for r in records})
    loads = [x for r in records for x in r["loadavg"]]
    out = [
        "# Optimizer benchmark",
        "",
        "Written by `" + command + "` from the result files in "
        + ", ".join(f"`{source}/`" for source in sources)
        + " (one JSON per problem, method and seed).",
        "",
        "## Protocol",
        "",
        f"- d = {DIM}, batches of {BATCH} (ask 2, score, tell 2, as the app runs), "
        f"{BUDGET} evaluations; the best value within {', '.join(map(str, BUDGETS))} "
        "evaluations is read off one trajectory. Scores are maximized.",
        "- Problems (`codesign.optim.synthetic`, instance seeded by the run's seed): "
        "`hartmann6`: Hartmann-6 on 6 random axes (optimum 3.32237); "
        "`hartmann6_rotated`: Hartmann-6 of `0.5 + Q^T (x - 0.5)`, Q a random 185x6 "
        "orthonormal basis (optimum 3.32237); `branin`: Branin on 2 random axes "
        "(optimum -0.397887); `ackley`: Ackley on [-5, 10]^185 with a random half of the "
        "coordinates mirrored, optimum 0 at u_i = 1/3 or 2/3 (off the cube's centre).",
        "- Initial designs: the same for every method of a seed: uniform's draws for that "
        "seed; a method with `n_init` in its config is told the first `n_init` of them "
        "before its first ask (TPE's `n_init` is its `n_startup_trials`). CMA-ES and NGOpt "
        "have none: their first population is sampled around the cube's centre (`x0`; "
        "NGOpt's is Nevergrad's CMA-ES, which takes no initial design).",
        "- Seconds per iteration: wall seconds of `ask(2)` and `tell`, and the phases the "
        "optimizer reports in `last_timings` (`prepare` = LABO's network training, `fit` "
        "= encoding + GP fit, `acquisition`), averaged over the iterations that report "
        "them. Every run is single-threaded (`OMP_NUM_THREADS=1`, torch 1 thread) and "
        "niced on a 2-core machine shared with other jobs: load average "
        f"{min(loads, default=0):.1f} to {max(loads, default=0):.1f} during these runs, so "
        "times are inflated and noisy.",
        "- Cells combine only runs of one tag: same resolved config, same code "
        "fingerprint (the optimizer's module and its `codesign` imports, the problems, "
        "the harness version), same budget and batch.",
        "",
        "## Targets",
        "",
        "At 200 evaluations the best model-based method beats uniform and CMA-ES in median "
        "on every problem and beats uniform on at least 8 of 10 seeds; at 100 evaluations "
        "on at least three of the four problems.",
        "",
        *targets,
        "",
        "## Against the peers",
        "",
        "The peers are what a user would pick instead: Optuna's TPE (`tpe`) and Nevergrad's "
        "NGOpt (`ngopt`). Per problem at 200 evaluations: the project's leading method (the "
        "highest median among the methods that are neither baselines nor peers) against "
        "each peer, and which project method leads every problem.",
        "",
        *peer_lines(cells),
        "",
        "## Against `bo`",
        "",
        f"Per project method at {BUDGETS[-1]} evaluations: its median best against `bo`'s "
        "over the same seeds (`bo` is the paper's baseline with this project's settings) "
        "and its paired wins over uniform sampling.",
        "",
        *bo_lines(cells),
        "",
        "## Which method leads (highest median best value)",
        "",
        *winners(cells),
        "",
        "## Best value found: median [IQR] over seeds",
        "",
        *quality_table(cells),
        "",
        "## Win rates",
        "",
        *win_tables(cells),
        "## Seconds per iteration",
        "",
        *timing_table(cells),
        "",
        "## What the GP learned",
        "",
        "ARD lengthscales of the GP fitted for the proposal that reaches each budget "
        "(inputs in [0, 1]). 'Active among the k shortest': how many of the k active "
        "coordinates are among the k coordinates with the shortest lengthscales.",
        "",
        *lengthscale_table(cells),
        "",
        f"## Cost: core-hours to {TARGET_SEEDS} seeds on every problem",
        "",
        *cost,
        "",
        f"In all {left:.1f} core-hours left at the measured CPU time per run (one core per "
        "run; CPU time, unlike wall time, hardly depends on the machine's load).",
        "",
        "## Provenance",
        "",
        *provenance_table(cells),
        "",
        "Runs not combined (other tags):" if notes else "Every run is combined in a cell.",
        "",
        *[f"- {n}" for n in notes],
        "",
        "## Commands",
        "",
        "Each run (from the repository root, `PYTHONPATH=src`, `OMP_NUM_THREADS=1`):",
        "",
        *[f"    {c}" for c in commands],
        "",
        f"To reach {TARGET_SEEDS} seeds per cell (files that exist are skipped; the "
        "methods' code must be the one these cells ran, or new cells start):",
        "",
        *(continue_commands(cells) or ["    (nothing left)"]),
        "",
    ]
    return "\n".join(out), targets


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run a slice of (problem, method, seed)")
    run.add_argument("--problem", nargs="+", default=list(BENCH_PROBLEMS))
    run.add_argument("--method", nargs="+", required=True, help="name or name:key=value,...")
    run.add_argument("--seeds", nargs="+", default=["0-9"], help="e.g. 0-9 or 0 3 5")
    run.add_argument("--budget", type=int, default=BUDGET)
    run.add_argument("--batch", type=int, default=BATCH)
    run.add_argument("--results", type=Path, default=RESULTS)
    agg = sub.add_parser("aggregate", help="write the report from all result files")
    agg.add_argument("--results", type=Path, nargs="+", default=[RESULTS],
                     help="folders of result files, read together (e.g. the committed runs "
                          "and an ablation's)")
    agg.add_argument("--out", type=Path, help="markdown file (default: print only)")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    if args.command == "run":
        for problem in args.problem:
            make_problem(problem)  # fails early, naming the known problems
        if args.budget < 1 or args.batch < 1:
            parser.error(f"--budget and --batch must be >= 1, got {args.budget}, {args.batch}")
        seeds = parse_seeds(args.seeds)
        run_slice(args.problem, args.method, seeds, args.results, args.budget, args.batch)
        return
    records = [r for root in args.results for r in load_records(root)]
    if not records:
        parser.error(f"no result files under {' or '.join(map(str, args.results))}")
    given = sys.argv[1:] if argv is None else list(argv)
    roots = [root.resolve() for root in args.results]
    sources = [str(r.relative_to(REPO)) if r.is_relative_to(REPO) else str(r) for r in roots]
    command = "python benchmarks/optimizers.py " + shlex.join(given)
    report, targets = aggregate(records, command, sources)
    print("\n".join(targets) if args.out else report)
    if args.out:
        old = args.out.read_text() if args.out.exists() else ""
        notes = old.split(NOTES_MARKER, 1)[1] if NOTES_MARKER in old else "\n"
        args.out.write_text(report + "\n" + NOTES_MARKER + notes)


if __name__ == "__main__":
    main()
