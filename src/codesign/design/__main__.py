"""Export a hand: ``python -m codesign.design SOURCE --format mjcf -o hand.xml``.

SOURCE is a run record folder (``results/<experiment>/<id>``), its ``record.json``, a
run id (looked up under ``--results``), or a design JSON (a run's ``best/theta.json``);
the hand is the one that run evaluated. A bare JSON list of 185 numbers needs
``--fingers K`` (the finger count its run fixed) or ``--fingers free``. Without SOURCE,
theta is drawn uniformly with ``--seed``.

Formats: ``urdf`` (with colours), ``mjcf`` (MuJoCo, velocity actuators), and the
fabrication meshes ``stl``, ``obj``, ``3mf``, ``glb`` (the assembled hand in ``-o``, each
link in ``<stem>_links/``, coordinates in m times ``--scale``). The format is ``-o``'s
suffix (``.xml`` for MJCF) unless ``--format`` names it.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from codesign.design import DIM, LAYOUT
from codesign.design.mjcf import design_to_mjcf
from codesign.design.source import (
    FREE,
    DesignSource,
    SourceError,
    default_results_dir,
    parse_fingers,
    read_source,
)

MESH_FORMATS = ("stl", "obj", "3mf", "glb")  # codesign.design.meshes.FORMATS
FORMATS = ("urdf", "mjcf", *MESH_FORMATS)
SUFFIXES = {".urdf": "urdf", ".xml": "mjcf", ".mjcf": "mjcf",
            **{f".{f}": f for f in MESH_FORMATS}}


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m codesign.design", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("source", nargs="?", help="record folder, record.json, run id or "
                                                  "design JSON")
    parser.add_argument("--theta", dest="theta", help="the same as SOURCE")
    parser.add_argument("--seed", type=int, default=0, help="without SOURCE: draw theta "
                                                            "uniformly with this seed")
    parser.add_argument("--fingers", help=f"the finger count (2..6) or {FREE}: needed for a "
                                          f"bare theta list, or to fix a drawn one")
    parser.add_argument("--results", type=Path, default=None,
                        help="where run ids are looked up (default: $CODESIGN_RESULTS or the "
                             "repository's results/)")
    parser.add_argument("--format", choices=FORMATS, help="default: from -o's suffix")
    parser.add_argument("--scale", type=float, default=None,
                        help="mesh formats: coordinates are the hand's metres times this")
    parser.add_argument("-o", "--output", type=Path, help="write the hand here")
    parser.add_argument("--layout", action="store_true", help="print the theta layout and exit")
    return parser


def _source(args: argparse.Namespace) -> DesignSource:
    """The design the arguments name."""
    if args.source and args.theta:
        raise SourceError(f"give the design once: SOURCE {args.source} or --theta {args.theta}")
    text = args.source or args.theta
    fingers = parse_fingers(args.fingers)
    if text:
        return read_source(text, fingers, args.results or default_results_dir())
    fixed = None if fingers in (None, FREE) else int(fingers)
    theta = np.random.default_rng(args.seed).random(DIM)
    return DesignSource(theta, fixed, f"uniform, seed {args.seed}", fixed)


def _format(args: argparse.Namespace) -> str | None:
    """The output format, None without ``-o``."""
    if args.output is None:
        if args.format or args.scale is not None:
            raise SourceError("--format and --scale need -o PATH")
        return None
    kind = args.format or SUFFIXES.get(args.output.suffix.lower())
    if kind is None:
        raise SourceError(f"{args.output}: cannot tell the format from the suffix; add --format "
                          f"({', '.join(FORMATS)}) or use one of {', '.join(SUFFIXES)}")
    if args.scale is not None and kind not in MESH_FORMATS:
        raise SourceError(f"--scale applies to the mesh formats ({', '.join(MESH_FORMATS)}), "
                          f"not {kind}")
    return kind


def write(source: DesignSource, kind: str, path: Path, scale: float | None) -> list[Path]:
    """Write ``source``'s hand to ``path`` in format ``kind``; the files written."""
    design = source.design
    if kind == "urdf":
        path.write_text(design.to_urdf(materials=True))
    elif kind == "mjcf":
        path.write_text(design_to_mjcf(design))
    else:
        from codesign.design.meshes import export_meshes  # trimesh, only for meshes

        return export_meshes(design, path, kind, 1.0 if scale is None else scale)
    return [path]


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    if args.layout:
        print(LAYOUT.markdown_table())
        return 0
    try:
        source, kind = _source(args), _format(args)
        design = source.design
    except ValueError as err:
        print(f"codesign.design: error: {err}", file=sys.stderr)
        return 2
    print(f"theta     from {source.origin}")
    print(design.summary())
    if kind is None:
        return 0
    try:
        written = write(source, kind, args.output, args.scale)
    except OSError as err:
        print(f"codesign.design: error: {args.output}: cannot write it "
              f"({err.strerror or err})", file=sys.stderr)
        return 2
    except ValueError as err:
        print(f"codesign.design: error: {err}", file=sys.stderr)
        return 2
    more = f" (and {len(written) - 1} link files in {written[1].parent})" if len(written) > 1 \
        else ""
    print(f"{kind:<9} {written[0]}{more}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
