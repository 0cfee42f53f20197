"""``python -m pbrdf_fit``: the same command line as ``pbrdf-fit``."""

import sys

from .cli import main

if __name__ == "__main__":
    sys.exit(main())
