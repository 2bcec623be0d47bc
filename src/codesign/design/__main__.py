"""Export a hand: ``python -m codesign.design --seed 0 --fingers 3 -o hand.urdf``.

``--theta theta.json`` reads a given design (a JSON list of 185 numbers, or an
object with a ``theta`` key) instead of drawing one uniformly at random.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from codesign.design import DIM, LAYOUT, decode

THETA_FORMAT = f"a JSON list of {DIM} numbers in [0, 1], or an object with such a 'theta' key"


def _read_theta(path: Path) -> np.ndarray:
    """The design vector in ``path``.

    Raises:
        ValueError: one line naming the file, what is wrong and what is allowed.
    """
    try:
        data = json.loads(path.read_bytes())
    except OSError as err:
        raise ValueError(f"{path}: cannot read it ({err.strerror or err})") from err
    except (ValueError, RecursionError) as err:
        reason = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise ValueError(f"{path}: not JSON ({reason}); use {THETA_FORMAT}") from err
    if isinstance(data, dict):
        if "theta" not in data:
            raise ValueError(f"{path}: the JSON object has no 'theta' key; use {THETA_FORMAT}")
        data = data["theta"]
    if not isinstance(data, list):
        kind = {str: "string", dict: "object", type(None): "null", bool: "boolean"}.get(
            type(data), "number")
        raise ValueError(f"{path}: theta is a JSON {kind}; use {THETA_FORMAT}")
    if len(data) != DIM:
        raise ValueError(f"{path}: theta has {len(data)} values; use {THETA_FORMAT}")
    for i, v in enumerate(data):
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise ValueError(f"{path}: theta[{i}] is {json.dumps(v)[:40]}, not a number; "
                             f"use {THETA_FORMAT}")
    return np.asarray(data, dtype=float)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m codesign.design", description=__doc__)
    source = parser.add_mutually_exclusive_group()
    source.add_argument("--seed", type=int, default=0, help="draw theta uniformly with this seed")
    source.add_argument("--theta", type=Path, help="JSON file holding theta")
    parser.add_argument("--fingers", type=int, default=None, help="fix the finger count (2..6)")
    parser.add_argument("-o", "--output", type=Path, help="write the URDF here")
    parser.add_argument("--layout", action="store_true", help="print the theta layout and exit")
    args = parser.parse_args(argv)
    if args.layout:
        print(LAYOUT.markdown_table())
        return 0
    try:
        theta = (
            _read_theta(args.theta) if args.theta else np.random.default_rng(args.seed).random(DIM)
        )
        design = decode(theta, fingers=args.fingers)
    except ValueError as err:
        where = f"{args.theta}: " if args.theta and not str(err).startswith(str(args.theta)) \
            else ""
        print(f"codesign.design: error: {where}{err}", file=sys.stderr)
        return 2
    print(f"theta     {'from ' + str(args.theta) if args.theta else f'uniform, seed {args.seed}'}")
    print(design.summary())
    if args.output:
        try:
            args.output.write_text(design.to_urdf())
        except OSError as err:
            print(f"codesign.design: error: {args.output}: cannot write it "
                  f"({err.strerror or err})", file=sys.stderr)
            return 2
        print(f"urdf      {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
