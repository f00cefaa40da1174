"""``python -m engine.cli``: the ``vdr-tca`` command."""

import sys

from engine.cli import main

sys.exit(main())
