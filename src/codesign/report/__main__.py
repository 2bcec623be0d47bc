"""``python -m codesign.report``: see ``codesign.report.cli``."""

import sys

from codesign.report.cli import main

if __name__ == "__main__":
    sys.exit(main())
