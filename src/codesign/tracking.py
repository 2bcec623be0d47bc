"""``python -m codesign.tracking ui [--port N] [--host H]``: the MLflow UI on the embedded store."""

from __future__ import annotations

import argparse

from codesign.app.tracking import DEFAULT_PORT, serve_ui


def main(argv: list[str] | None = None) -> None:
    """Parse the command line and serve the UI (``make ui``)."""
    parser = argparse.ArgumentParser(prog="python -m codesign.tracking", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    ui = sub.add_parser("ui", help="serve the MLflow UI on the repository's mlflow.db and mlruns/")
    ui.add_argument("--port", type=int, default=DEFAULT_PORT)
    ui.add_argument("--host", default="127.0.0.1")
    args = parser.parse_args(argv)
    serve_ui(port=args.port, host=args.host)


if __name__ == "__main__":
    main()
