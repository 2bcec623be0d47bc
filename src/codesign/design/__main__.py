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


def _read_theta(path: Path) -> np.ndarray:
    data = json.loads(path.read_text())
    if isinstance(data, dict):
        if "theta" not in data:
            raise ValueError(f"{path}: a JSON object needs a 'theta' key")
        data = data["theta"]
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
    except (ValueError, OSError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    print(f"theta     {'from ' + str(args.theta) if args.theta else f'uniform, seed {args.seed}'}")
    print(design.summary())
    if args.output:
        args.output.write_text(design.to_urdf())
        print(f"urdf      {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
