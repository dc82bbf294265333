"""``python -m spdl``: the same as the ``spdl`` command."""

import sys

from spdl.cli import main

if __name__ == "__main__":
    sys.exit(main())
