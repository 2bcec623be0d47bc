"""``python -m codesign.results``: see ``codesign.results.cli``."""

import sys

from codesign.results.cli import main

if __name__ == "__main__":
    sys.exit(main())
