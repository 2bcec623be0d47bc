"""Calibration report: do good hands exist, and do random ones mostly fail, per grasp type?

    python -m codesign.sim.calibrate --taskset quick --protocol paper --designs 100 \
        --workers 2 --out benchmarks/results/calibration/quick-paper.md

Evaluates the reference design and ``--designs`` uniform random feasible
designs (rejection-sampled from a fixed seed) on the task set's training
tasks, and reports per grasp type the reference's success and the random
designs' mean success, spread, best and share with any success. The targets
(per grasp type): the reference succeeds on at least half of
the tasks; random designs' mean success lies in [0.02, 0.15]; at least 5% of
them succeed at least once; the best of them stays below the reference. It
also counts how the random designs' trials ended (held, out of the vicinity
when the perturbations began, shaken out, ...), to say why a type is too hard.

Designs run in batches of ``--batch`` on kept workers; the report (``--out``)
is rewritten after every batch, marked partial until the last, so a run cut
short still leaves its numbers. ``--world`` overrides world fields for tuning
rounds (JSON, e.g. ``'{"object_mass": {"pinch": 2.0}}'``: a grasp task's field, per
grasp type or one number for all; ``Task.retuned``), ``--types`` keeps only some
grasp types' tasks; ``--records`` keeps every trial's outcome (CSV) and, beside it
(``<records>.json``), the settings that made them and the seconds spent. ``--resume``
continues such a run: the designs already in the records are read back (checked against
the settings, the seed's designs and the task list) and only the rest are simulated, so
a calibration longer than one sitting is done in pieces.
"""

from __future__ import annotations

import argparse
import csv
import json
import time
from collections import Counter
from dataclasses import asdict
from pathlib import Path

import numpy as np

from codesign.design import GRASP_TYPES, decode, random_feasible, reference_theta
from codesign.sim.evaluator import Evaluation, Evaluator
from codesign.sim.grasps import DEFAULT_WORLD, WORLDS
from codesign.sim.protocol import get_protocol
from codesign.sim.rollout import OUT_WHEN_PERTURBED, SHAKEN_OUT
from codesign.sim.tasksets import check_world, load_taskset, retune
from codesign.sim.termination import FELL_IN_GRASP_PHASE
from codesign.sim.trial import TrialRecord

REFERENCE_MIN = 0.5  # the reference's success on each grasp type, at least
RANDOM_MEAN_RANGE = (0.02, 0.15)  # random designs' mean success per grasp type
RANDOM_ANY_MIN = 0.05  # share of random designs with at least one success per type


def _row(label: str, values: dict[str, str], columns: tuple[str, ...]) -> str:
    return f"| {label} | " + " | ".join(values[g] for g in columns) + " |"


def report(reference: Evaluation, randoms: list[Evaluation]) -> tuple[str, bool]:
    """The markdown table, the per-type target checks and whether every check holds."""
    ref = reference.success_by_type()
    types = tuple(g for g in GRASP_TYPES if g in ref)
    columns = (*types, "overall")
    rates = {g: np.array([e.success_rate(None if g == "overall" else g) for e in randoms])
             for g in columns}
    lines = [
        "| design | " + " | ".join(columns) + " |",
        "| --- |" + " --- |" * len(columns),
        _row("reference", {g: f"{ref[g]:.2f}" for g in columns}, columns),
        _row(f"random, mean of {len(randoms)}",
             {g: f"{r.mean():.3f} (sd {r.std():.3f})" for g, r in rates.items()}, columns),
        _row("random, best", {g: f"{r.max():.2f}" for g, r in rates.items()}, columns),
        _row("random, share with any success",
             {g: f"{(r > 0).mean():.2f}" for g, r in rates.items()}, columns),
        "",
        "| check | " + " | ".join(types) + " |",
        "| --- |" + " --- |" * len(types),
    ]
    lo, hi = RANDOM_MEAN_RANGE
    checks = {
        f"reference >= {REFERENCE_MIN}": {g: ref[g] >= REFERENCE_MIN for g in types},
        f"random mean in [{lo}, {hi}]": {g: lo <= rates[g].mean() <= hi for g in types},
        f"share with any success >= {RANDOM_ANY_MIN}":
            {g: (rates[g] > 0).mean() >= RANDOM_ANY_MIN for g in types},
        "best random < reference": {g: rates[g].max() < ref[g] for g in types},
    }
    for name, by_type in checks.items():
        lines.append(_row(name, {g: "yes" if ok else "NO" for g, ok in by_type.items()}, types))
    ok = all(v for by_type in checks.values() for v in by_type.values())
    lines += ["", f"All targets met: {'yes' if ok else 'NO'}", "",
              "How the random designs' trials ended, per grasp type:", "",
              "| grasp | " + " | ".join(OUTCOMES) + " |", "| --- |" + " --- |" * len(OUTCOMES)]
    for g in types:
        counts = Counter(_outcome(t.failure) for e in randoms for t in e.trials
                         if t.grasp_type == g)
        lines.append(f"| {g} | " + " | ".join(str(counts[o]) for o in OUTCOMES) + " |")
    return "\n".join(lines), ok


OUTCOMES = ("held", "out when perturbed", "shaken out", "fell in grasp phase", "other")


def _outcome(failure: str | None) -> str:
    """The kind of a trial's ending (one of ``OUTCOMES``) from its failure reason."""
    if failure is None:
        return "held"
    for phrase, kind in ((OUT_WHEN_PERTURBED, "out when perturbed"), (SHAKEN_OUT, "shaken out"),
                         (FELL_IN_GRASP_PHASE, "fell in grasp phase")):
        if failure.startswith(phrase):
            return kind
    return "other"


def best_by_success(randoms: list[Evaluation], k: int) -> list[int]:
    """Indices of the ``k`` random designs of highest training success, ties by score: the
    design the paper's uniform sampling reports is the first."""
    def key(i: int) -> tuple[float, float]:
        score = randoms[i].score
        return randoms[i].success_rate(None), score if score == score else -np.inf

    return sorted(range(len(randoms)), key=key, reverse=True)[:k]


def novel_report(designs: list[tuple[str, Evaluation, Evaluation]]) -> str:
    """Markdown: per design (label, its training evaluation, its novel one), the success per
    grasp type on the training tasks and on the novel tasks."""
    types = [g for g in GRASP_TYPES if any(t.grasp_type == g for t in designs[0][2].trials)]
    columns = (*types, "overall")
    lines = ["| design | training: " + " | ".join(columns) + " | novel: " + " | ".join(columns)
             + " |", "| --- |" + " --- |" * (2 * len(columns))]
    for label, train, novel in designs:
        cells = [f"{e.success_rate(None if g == 'overall' else g):.2f}"
                 for e in (train, novel) for g in columns]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def write_records(evals: list[Evaluation], path: str) -> None:
    """One CSV row per (design, task): design index, its hand height (m), finger count,
    the task, success and failure reason; design 0 is the reference."""
    with open(path, "w", newline="") as f:
        out = csv.writer(f)
        out.writerow(["design", "hand_height", "fingers", "task", "grasp_type", "success",
                      "failure"])
        for i, e in enumerate(evals):
            height = decode(e.theta).hand_height
            for t in e.trials:
                out.writerow([i, f"{height:.3f}", e.n_fingers, t.task, t.grasp_type,
                              int(t.success), t.failure or ""])


def settings_path(records: str) -> Path:
    """The JSON beside a records CSV: the settings that made it and the seconds spent."""
    return Path(records + ".json")


def read_records(path: str, settings: dict, thetas: np.ndarray,
                 tasks: list) -> tuple[list[Evaluation], float]:
    """The evaluations kept in a records CSV by an earlier run with the same ``settings``,
    and the seconds it spent.

    Args:
        path: the CSV (``write_records``).
        settings: this run's settings; the saved ones must equal them.
        thetas: this run's designs, shape (n + 1, 185), the reference first.
        tasks: this run's training tasks, in order.

    Raises:
        ValueError: one line saying what does not match or what is malformed.
    """
    meta = settings_path(path)
    if not meta.exists():
        raise ValueError(f"{meta} is missing: nothing says which settings made {path}")
    saved = json.loads(meta.read_text())
    if saved.get("settings") != settings:
        differ = sorted(k for k in settings if saved.get("settings", {}).get(k) != settings[k])
        raise ValueError(f"{path} was made with other settings ({', '.join(differ)} differ)")
    rows: dict[int, list[dict[str, str]]] = {}
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            rows.setdefault(int(row["design"]), []).append(row)
    names = [t.name for t in tasks]
    evals = []
    for i in range(len(rows)):
        got = rows.get(i)
        if got is None or i >= len(thetas) or [r["task"] for r in got] != names:
            raise ValueError(f"{path}: design {i} is missing or has other tasks than {names}")
        design = decode(thetas[i])
        if abs(float(got[0]["hand_height"]) - design.hand_height) > 1e-3:
            raise ValueError(f"{path}: design {i} is not seed {settings['seed']}'s")
        trials = tuple(TrialRecord(r["task"], r["grasp_type"], r["task"].split("/", 1)[1],
                                   float("nan"), r["success"] == "1", r["failure"] or None)
                       for r in got)
        evals.append(Evaluation(thetas[i], None, float("nan"), design.n_fingers,
                                tuple(design.segments), None, trials))
    return evals, float(saved.get("seconds", 0.0))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m codesign.sim.calibrate",
                                     description=__doc__.split("\n")[0])
    parser.add_argument("--taskset", default="quick")
    parser.add_argument("--protocol", default="paper")
    parser.add_argument("--designs", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0, help="seed of the random designs")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--batch", type=int, default=10, help="designs per batch")
    parser.add_argument("--types", nargs="+", choices=GRASP_TYPES, default=list(GRASP_TYPES),
                        help="grasp types whose tasks are run")
    parser.add_argument("--world", default="{}",
                        help="JSON overrides of the grasp tasks' world fields, e.g. "
                             "'{\"object_mass\": {\"pinch\": 2.0}}'")
    parser.add_argument("--world-version", default=DEFAULT_WORLD, choices=list(WORLDS),
                        help="the world whose grasp tasks run")
    parser.add_argument("--out", help="write the report (markdown) here, after every batch")
    parser.add_argument("--records", help="write one CSV row per design and task here (design "
                                          "0 is the reference), after every batch")
    parser.add_argument("--novel-top", type=int, default=0, metavar="K",
                        help="when every design is done, try the reference and the K random "
                             "designs of highest training success (ties by score) on the novel "
                             "tasks: the first is the paper's uniform-sampling figure")
    parser.add_argument("--resume", action="store_true",
                        help="continue the run whose --records are given: simulate only the "
                             "designs they lack")
    args = parser.parse_args(argv)
    if args.resume and not args.records:
        parser.error("--resume needs --records (the CSV of the run to continue)")
    if args.designs < 1 or args.batch < 1:
        parser.error(f"--designs and --batch must be >= 1, got {args.designs}, {args.batch}")
    try:
        world = json.loads(args.world)
    except json.JSONDecodeError as err:
        parser.error(f"--world must be a JSON object, got {args.world!r} ({err})")
    try:
        check_world(world)
    except ValueError as err:
        parser.error(f"--world: {err}")

    try:
        taskset = load_taskset(args.taskset, world=args.world_version)
    except ValueError as err:
        parser.error(str(err))
    try:
        tasks = [retune(t, world) for t in taskset.train if t.grasp_type in args.types]
    except (TypeError, ValueError) as err:
        parser.error(f"--world: {err}")
    protocol = get_protocol(args.protocol)
    executor = "process" if args.workers > 1 else "serial"
    thetas = np.vstack([reference_theta()[None], random_feasible(args.designs, args.seed)])
    command = (f"python -m codesign.sim.calibrate --taskset {args.taskset} --protocol "
               f"{args.protocol} --designs {args.designs} --seed {args.seed} "
               f"--workers {args.workers}")
    if args.world_version != DEFAULT_WORLD:
        command += f" --world-version {args.world_version}"
    if args.novel_top:
        command += f" --novel-top {args.novel_top}"
    if args.types != list(GRASP_TYPES):
        command += " --types " + " ".join(args.types)
    if world:
        command += f" --world '{json.dumps(world)}'"
    counts = ", ".join(f"{sum(t.grasp_type == g for t in tasks)} {g}" for g in args.types)
    constants = {t.grasp_type: asdict(t.grasp) for t in tasks}
    settings = {"world_version": args.world_version, "taskset": args.taskset,
                "protocol": args.protocol, "seed": args.seed, "types": args.types, "world": world}
    evals: list[Evaluation] = []
    earlier = 0.0
    if args.resume and Path(args.records).exists():
        try:
            evals, earlier = read_records(args.records, settings, thetas, tasks)
        except (ValueError, KeyError) as err:
            parser.error(f"--resume: {err}")
        print(f"resuming: {len(evals)} designs read from {args.records}", flush=True)
    start = time.perf_counter()
    ok = False
    with Evaluator(tasks, protocol, executor, args.workers) as evaluator:
        for first in range(len(evals), len(thetas), args.batch):
            evals += evaluator(thetas[first:first + args.batch])
            done = len(evals) - 1
            seconds = earlier + time.perf_counter() - start
            if args.records:
                write_records(evals, args.records)
                settings_path(args.records).write_text(
                    json.dumps({"settings": settings, "seconds": round(seconds, 1)}))
            if done < 1:
                continue
            table, ok = report(evals[0], evals[1:])
            partial = "" if done == args.designs else (
                f" **Partial: {done} of {args.designs} random designs so far.**")
            text = (
                f"# Calibration: task set `{args.taskset}`, protocol `{args.protocol}`\n\n"
                f"Command: `{command}`\n\n"
                f"Training tasks: {len(tasks)} ({counts}); {len(evals) * len(tasks)} trials in "
                f"{seconds:.0f} s on {args.workers} worker(s).{partial}\n\n"
                f"World: `{constants}`\n\n{table}\n"
            )
            if done == args.designs and args.novel_top > 0:
                text += "\n" + _novel_section(evaluator, evals, taskset, args, world) + "\n"
            print(text, flush=True)
            if args.out:
                with open(args.out, "w") as f:
                    f.write(text)
    return 0 if ok else 1


def _novel_section(evaluator: Evaluator, evals: list[Evaluation], taskset: object,
                   args: argparse.Namespace, world: dict) -> str:
    """The reference and the best random designs by training success on the novel tasks."""
    novel = [retune(t, world) for t in taskset.test if t.grasp_type in args.types]
    tops = [i + 1 for i in best_by_success(evals[1:], args.novel_top)]
    tried = evaluator([evals[i].theta for i in [0, *tops]], novel)
    labels = ["reference"] + [f"random #{i} (rank {r + 1} by training success)"
                              for r, i in enumerate(tops)]
    rows = [(label, evals[i], e) for label, i, e in zip(labels, [0, *tops], tried, strict=True)]
    return (f"On the {len(novel)} novel tasks, the reference and the {len(tops)} random "
            "designs of highest training success (rank 1 is what uniform sampling over these "
            f"designs reports):\n\n{novel_report(rows)}")


if __name__ == "__main__":
    raise SystemExit(main())
