"""``python -m codesign [overrides]``: one optimization run, or a sweep with ``-m``."""

import sys

from codesign.run.main import cli

if __name__ == "__main__":
    sys.exit(cli())
