"""Test one design on a task set: ``python -m codesign.eval DESIGN --taskset quick``.

DESIGN is what ``python -m codesign.design`` reads (a run record folder, its
``record.json``, a run id, or a design JSON; a bare theta list needs ``--fingers``); the
hand tested is the one its run evaluated. ``--taskset`` is ``smoke``, ``quick``,
``paper`` or a folder of meshes; ``--split`` picks its novel tasks (``test``, the
default, as a run's final evaluation), its training tasks or both. It prints the success
per object, per grasp type and per complexity class; ``--out DIR`` also writes them as
``eval.json``, with ``--gifs`` a grasp GIF per grasp type, and ``--mlflow [URI]`` logs
them as an MLflow run tagged with the run it evaluates.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from codesign.app import artifacts
from codesign.app.ledger import class_summary, success_summary
from codesign.app.tracking import ROLE_TAG, Run, default_uri, git_commit
from codesign.app.trials import (
    InputError,
    add_trial_arguments,
    read_design,
    read_tasks,
    split_tasks,
)
from codesign.design import GRASP_TYPES
from codesign.design.source import DesignSource
from codesign.sim import (
    Evaluation,
    Evaluator,
    Task,
    film_grasp,
    get_protocol,
)

REPORT_FILE = "eval.json"
EXPERIMENT = "eval"
SOURCE_TAG = "evaluates"  # the record id or MLflow run id of the run whose design is tested


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m codesign.eval", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    add_trial_arguments(parser)
    parser.add_argument("--workers", type=int, default=1, help="parallel trial processes")
    parser.add_argument("--out", type=Path, help=f"write {REPORT_FILE} (and GIFs) here")
    parser.add_argument("--gifs", action="store_true", help="film one trial per grasp type")
    parser.add_argument("--mlflow", nargs="?", const="", default=None, metavar="URI",
                        help="log an MLflow run (default store without URI)")
    return parser


def load_inputs(args: argparse.Namespace) -> tuple[DesignSource, tuple[Task, ...]]:
    """The design and the tasks the arguments name.

    Raises:
        InputError: one line naming the bad argument and what is allowed.
    """
    if args.gifs and args.out is None and args.mlflow is None:
        raise InputError("--gifs needs --out DIR or --mlflow")
    if args.workers < 1:
        raise InputError(f"--workers must be at least 1, got {args.workers}")
    source = read_design(args)
    if source.design.rejection:
        raise InputError(f"{source.origin}: the design is rejected ({source.design.rejection}); "
                         f"it is never simulated")
    return source, split_tasks(read_tasks(args, source), args.split)


def report(evaluation: Evaluation, tasks: Sequence[Task]) -> dict[str, Any]:
    """Success per grasp type and ``overall``, per complexity class, and per task (its
    object, grasp type, class, success, reward and failure reason)."""
    successes, by_name = evaluation.successes, {t.name: t for t in tasks}
    rows = [{"task": trial.task, "object": trial.object_name, "grasp_type": trial.grasp_type,
             "complexity": by_name[trial.task].complexity, "success": int(trial.success),
             "reward": trial.reward, "failure": trial.failure} for trial in evaluation.trials]
    return {"success": success_summary(successes, [t.grasp_type for t in tasks]),
            "by_class": class_summary(successes, [t.complexity for t in tasks]),
            "tasks": rows, "score": evaluation.score, "cost": evaluation.cost}


def to_text(result: dict[str, Any], source: DesignSource, header: str) -> str:
    """The printed report: a header, a line per task, then the rates."""
    design = source.design
    lines = [header, f"  design         {source.origin} ({design.n_fingers} fingers, segments "
                     f"{'-'.join(map(str, design.segments))}, cost {design.cost:.2f})"]
    for row in result["tasks"]:
        why = "" if row["success"] else f"  ({row['failure'] or 'failed'})"
        lines.append(f"  {row['task']:<34} {row['complexity']:<7} "
                     f"{'success' if row['success'] else 'fail':<8}{why}")
    for label, key in (("by grasp type", "success"), ("by complexity", "by_class")):
        rates = result[key]
        lines.append(f"  {label}  " + "  ".join(f"{k} {v:.2f}" for k, v in rates.items()))
    return "\n".join(lines)


def write_gifs(source: DesignSource, tasks: Sequence[Task], args: argparse.Namespace,
               folder: Path) -> list[Path]:
    """``grasp_<type>.gif`` in ``folder``: a filmed trial on the first task of each grasp type."""
    first = {t.grasp_type: t for t in reversed(tasks)}
    return [artifacts.write_grasp_gif(
        {g: film_grasp(source.theta, first[g], args.protocol, source.fingers, args.seed).frames},
        folder / f"grasp_{g}.gif") for g in GRASP_TYPES if g in first]


def track(uri: str, source: DesignSource, args: argparse.Namespace, result: dict[str, Any],
          files: Sequence[Path]) -> Run:
    """An MLflow run of experiment ``eval`` with the rates as metrics, the files as
    artifacts, tagged with the record (or run) the design comes from."""
    record = source.record or {}
    evaluated = record.get("id") or record.get("mlflow", {}).get("run_id") or source.origin
    run = Run.start(uri, EXPERIMENT, f"eval-{Path(source.origin).name[:8]}-{args.protocol}",
                    {ROLE_TAG: "evaluation", SOURCE_TAG: str(evaluated),
                     "taskset": args.taskset, "protocol": args.protocol,
                     "split": args.split, "git_commit": git_commit()})
    run.log_params({"design": source.origin, "fingers": str(source.design.n_fingers),
                    "seed": str(args.seed), "taskset_seed": str(args.taskset_seed),
                    "world": args.world})
    run.log_metrics([(f"eval/success_{k}", v, 0) for k, v in result["success"].items()]
                    + [(f"eval/success_class_{k}", v, 0) for k, v in result["by_class"].items()])
    for path in files:
        run.log_artifact(path)
    run.end()
    return run


def write_files(source: DesignSource, tasks: Sequence[Task], args: argparse.Namespace,
                result: dict[str, Any], folder: Path) -> list[Path]:
    """``eval.json`` (what was tested and ``result``) and, with ``--gifs``, the GIFs in
    ``folder``; the files written."""
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / REPORT_FILE
    path.write_text(json.dumps({"design": source.origin, "taskset": args.taskset,
                                "taskset_seed": args.taskset_seed, "world": args.world,
                                "split": args.split,
                                "protocol": args.protocol, "seed": args.seed, **result},
                               indent=1))
    return [path, *(write_gifs(source, tasks, args, folder) if args.gifs else [])]


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        source, tasks = load_inputs(args)
    except InputError as err:
        print(f"codesign.eval: error: {err}", file=sys.stderr)
        return 2
    executor = "process" if args.workers > 1 else "serial"
    with Evaluator(tasks, get_protocol(args.protocol), executor=executor, workers=args.workers,
                   seed=args.seed, fingers=source.fingers) as evaluator:
        (evaluation,) = evaluator([source.theta])
    result = report(evaluation, tasks)
    header = (f"codesign.eval: world {args.world}, task set {args.taskset} ({args.split}, "
              f"{len(tasks)} tasks), "
              f"protocol {args.protocol}, seed {args.seed}")
    print(to_text(result, source, header))
    with tempfile.TemporaryDirectory() as staging:
        folder = args.out or Path(staging)
        files = write_files(source, tasks, args, result, folder) \
            if args.out is not None or args.mlflow is not None else []
        if args.mlflow is not None:
            run = track(args.mlflow or default_uri(), source, args, result, files)
            print(f"  MLflow run     {run.run_id} ({run.uri})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
