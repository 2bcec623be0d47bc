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

from codesign.app.trials import (
    InputError,
    add_trial_arguments,
    read_design,
    read_tasks,
    split_tasks,
)
from codesign.design import GRASP_TYPES
from codesign.design.source import DesignSource
from codesign.sim import Task, get_protocol
from codesign.view.page import write_view
from codesign.view.trial import ViewTrial, film_and_track


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m codesign.view", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    add_trial_arguments(parser)
    parser.add_argument("--hand-only", action="store_true", help="the hand, no trials")
    parser.add_argument("--out", type=Path, default=Path("hand.html"),
                        help="the HTML file to write (default: hand.html)")
    parser.add_argument("--open", action="store_true", help="open it in the browser")
    return parser


def _check_out(out: Path) -> None:
    if out.suffix.lower() not in (".html", ".htm"):
        raise InputError(f"--out {out}: give a file name ending in .html")
    if not out.parent.expanduser().is_dir():
        raise InputError(f"--out {out}: no such folder {out.parent}; create it first")
    if out.expanduser().is_dir():
        raise InputError(f"--out {out}: is a folder; give a file name ending in .html")


def load_inputs(args: argparse.Namespace) -> tuple[DesignSource, list[Task]]:
    """The design and the tasks to film: the first of each grasp type in the split (none
    with ``--hand-only``).

    Raises:
        InputError: one line naming the bad argument and what is allowed.
    """
    _check_out(args.out)
    source = read_design(args)
    if args.hand_only:
        return source, []
    if source.design.rejection:
        raise InputError(f"{source.origin}: the design is rejected ({source.design.rejection}); "
                         f"it is never simulated: add --hand-only to see its hand")
    tasks = split_tasks(read_tasks(args, source), args.split)
    first = {t.grasp_type: t for t in reversed(tasks)}
    return source, [first[g] for g in GRASP_TYPES if g in first]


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
    except InputError as err:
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
