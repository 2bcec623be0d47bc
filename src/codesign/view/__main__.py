"""A 3-D view of a hand in the browser: ``python -m codesign.view DESIGN --out hand.html``.

DESIGN is what ``python -m codesign.design`` reads (a run record folder, its
``record.json``, a run id, or a design JSON; a bare theta list needs ``--fingers``); the
hand shown is the one its run evaluated. The page (one HTML file that fetches nothing)
shows the hand straight, to turn and zoom, and one trial per grasp type as an animation:
the first task of that type in ``--split`` of ``--taskset``.
"""

from __future__ import annotations

import argparse
import sys
import time
import webbrowser
from pathlib import Path

from codesign.design import GRASP_TYPES
from codesign.design.source import DesignSource, SourceError, parse_fingers, read_source
from codesign.sim import PROTOCOLS, Task, get_protocol, load_taskset
from codesign.sim.grasps import DEFAULT_WORLD, LEGACY_WORLD, WORLDS
from codesign.view.page import write_view
from codesign.view.trial import ViewTrial, film_and_track

SPLITS = ("test", "train", "all")
NAMED_TASKSETS = ("smoke", "quick", "paper")


class ViewError(ValueError):
    """Input the view cannot be made from; one line."""


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m codesign.view", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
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
    parser.add_argument("--hand-only", action="store_true", help="the hand, no trials")
    parser.add_argument("--out", type=Path, default=Path("hand.html"),
                        help="the HTML file to write (default: hand.html)")
    parser.add_argument("--open", action="store_true", help="open it in the browser")
    return parser


def _check_out(out: Path) -> None:
    if out.suffix.lower() not in (".html", ".htm"):
        raise ViewError(f"--out {out}: give a file name ending in .html")
    if not out.parent.expanduser().is_dir():
        raise ViewError(f"--out {out}: no such folder {out.parent}; create it first")
    if out.expanduser().is_dir():
        raise ViewError(f"--out {out}: is a folder; give a file name ending in .html")


def _tasks(args: argparse.Namespace, source: DesignSource) -> list[Task]:
    """The first task of each grasp type in the split the arguments name."""
    params = (source.record or {}).get("params", {})
    if args.taskset_seed is None:
        args.taskset_seed = int(params.get("taskset", {}).get("seed", 0))
    if args.world is None:  # a record made before worlds had names is world v2's
        args.world = params.get("world", LEGACY_WORLD) if source.record else DEFAULT_WORLD
    named = args.taskset in NAMED_TASKSETS
    if not named and not Path(args.taskset).expanduser().is_dir():
        raise ViewError(f"--taskset {args.taskset}: no such task set or folder; use smoke, "
                        f"quick, paper or a folder of meshes")
    try:
        taskset = load_taskset(args.taskset if named else str(Path(args.taskset).resolve()),
                               seed=args.taskset_seed, world=args.world)
    except (OSError, ValueError) as err:
        raise ViewError(f"--taskset {args.taskset}: {str(err).splitlines()[0]}") from err
    tasks = {"test": taskset.test, "train": taskset.train,
             "all": taskset.train + taskset.test}[args.split]
    first = {t.grasp_type: t for t in reversed(tasks)}
    return [first[g] for g in GRASP_TYPES if g in first]


def load_inputs(args: argparse.Namespace) -> tuple[DesignSource, list[Task]]:
    """The design and the tasks to film (none with ``--hand-only``).

    Raises:
        ViewError: one line naming the bad argument and what is allowed.
    """
    _check_out(args.out)
    try:
        source = read_source(args.design, parse_fingers(args.fingers), args.results)
    except SourceError as err:
        raise ViewError(str(err)) from err
    if args.seed is None:
        args.seed = int((source.record or {}).get("params", {}).get("seed", 0))
    if args.hand_only:
        return source, []
    if source.design.rejection:
        raise ViewError(f"{source.origin}: the design is rejected ({source.design.rejection}); "
                        f"it is never simulated: add --hand-only to see its hand")
    return source, _tasks(args, source)


def describe(source: DesignSource, args: argparse.Namespace, trials: list[ViewTrial]) -> list[str]:
    """The page's lines about the design and its trials."""
    lines = [f"from {source.origin}", *source.design.summary().splitlines()]
    if trials:
        lines.append(f"trials: world {args.world}, task set {args.taskset} ({args.split}), "
                     f"protocol {args.protocol}, seed {args.seed}")
    return lines


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        source, tasks = load_inputs(args)
    except ViewError as err:
        print(f"codesign.view: error: {err}", file=sys.stderr)
        return 2
    start = time.perf_counter()
    protocol = get_protocol(args.protocol)
    trials = [film_and_track(source.design, task, protocol, args.seed, pictures=False)[1]
              for task in tasks]
    design = source.design
    title = (f"{Path(source.origin).name}: {design.n_fingers} fingers, segments "
             f"{'-'.join(map(str, design.segments))}")
    path = write_view(design, trials, args.out, title, describe(source, args, trials))
    outcomes = ", ".join(f"{t.grasp_type} {'held' if t.record.success else 'failed'}"
                         for t in trials) or "no trials"
    print(f"codesign.view: wrote {path} ({path.stat().st_size / 1000:.0f} kB, "
          f"{time.perf_counter() - start:.1f} s): the hand and {outcomes}")
    print(f"  open it  {path.resolve().as_uri()}")
    if args.open and not webbrowser.open(path.resolve().as_uri()):
        print("  no browser found here to open it: open the file above in one")
    return 0


if __name__ == "__main__":
    sys.exit(main())
