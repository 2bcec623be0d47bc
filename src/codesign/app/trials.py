"""The command-line inputs shared by the commands that try a saved design on tasks
(``python -m codesign.eval``, ``python -m codesign.view``): the design source, the task
set or mesh folder, the split, the protocol, the seeds and the world, with a record's own
values as their defaults."""

from __future__ import annotations

import argparse
from pathlib import Path

from codesign.design.source import DesignSource, SourceError, parse_fingers, read_source
from codesign.sim import PROTOCOLS, Task, TaskSet, load_taskset
from codesign.sim.grasps import DEFAULT_WORLD, LEGACY_WORLD, WORLDS

__all__ = ["NAMED_TASKSETS", "SPLITS", "InputError", "add_trial_arguments", "read_design",
           "read_tasks", "split_tasks"]

SPLITS = ("test", "train", "all")
NAMED_TASKSETS = ("smoke", "quick", "paper")


class InputError(ValueError):
    """A design or task input that cannot be read; one line naming the argument."""


def add_trial_arguments(parser: argparse.ArgumentParser) -> None:
    """The design and task options both commands take."""
    parser.add_argument("design", help="record folder, record.json, run id or design JSON")
    parser.add_argument("--taskset", default="quick",
                        help="smoke, quick, paper or a folder of .obj/.stl/.urdf meshes")
    parser.add_argument("--split", choices=SPLITS, default="test")
    parser.add_argument("--protocol", choices=sorted(PROTOCOLS), default="fast")
    parser.add_argument("--seed", type=int, default=None,
                        help="trial seed (default: the record's run seed, else 0)")
    parser.add_argument("--taskset-seed", type=int, default=None,
                        help="seed of the task set (default: the record's, else 0)")
    parser.add_argument("--world", choices=list(WORLDS), default=None,
                        help=f"the grasp world (default: the record's, else {DEFAULT_WORLD})")
    parser.add_argument("--fingers", help="finger count (2..6) or free, for a bare theta")
    parser.add_argument("--results", type=Path, default=None, help="where run ids are found")


def read_design(args: argparse.Namespace) -> DesignSource:
    """The design the arguments name; ``args.seed`` defaults to its record's run seed.

    Raises:
        InputError: a source that cannot be read or does not say its hand.
    """
    try:
        source = read_source(args.design, parse_fingers(args.fingers), args.results)
    except SourceError as err:
        raise InputError(str(err)) from err
    if args.seed is None:
        args.seed = int((source.record or {}).get("params", {}).get("seed", 0))
    return source


def read_tasks(args: argparse.Namespace, source: DesignSource) -> TaskSet:
    """The task set the arguments name, in the record's world and task set seed unless
    ``--world`` and ``--taskset-seed`` say otherwise (a record without a world is v2's).

    Raises:
        InputError: no such task set or folder, or one that does not load.
    """
    params = (source.record or {}).get("params", {})
    if args.taskset_seed is None:
        args.taskset_seed = int(params.get("taskset", {}).get("seed", 0))
    if args.world is None:
        args.world = params.get("world", LEGACY_WORLD) if source.record else DEFAULT_WORLD
    named = args.taskset in NAMED_TASKSETS
    if not named and not Path(args.taskset).expanduser().is_dir():
        raise InputError(f"--taskset {args.taskset}: no such task set or folder; use "
                         f"{', '.join(NAMED_TASKSETS)} or a folder of meshes")
    try:
        return load_taskset(args.taskset if named else str(Path(args.taskset).resolve()),
                            seed=args.taskset_seed, world=args.world)
    except (OSError, ValueError) as err:
        raise InputError(f"--taskset {args.taskset}: {str(err).splitlines()[0]}") from err


def split_tasks(taskset: TaskSet, split: str) -> tuple[Task, ...]:
    """The tasks of ``split`` (one of ``SPLITS``); ``all``: training then novel tasks."""
    if split == "all" and taskset.test != taskset.train:
        return taskset.train + taskset.test
    return taskset.train if split == "train" else taskset.test
