"""``python -m milpgrasp``: the same as the ``milpgrasp`` command."""

import sys

from .cli import main

if __name__ == "__main__":
    sys.exit(main())
