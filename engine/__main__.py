"""``python -m engine``: the ``vdr-tca`` command, the same as ``python -m engine.cli``."""

import sys

from engine.cli import main

if __name__ == "__main__":
    sys.exit(main())
