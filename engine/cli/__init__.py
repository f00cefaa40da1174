"""The ``vdr-tca`` command line (being cut into one module per command: engine.cli.options first)."""

from engine.cli.options import *  # noqa: F403 (for one commit: the next one makes this the command table)
from engine.cli.options import _model_fields, _PATH_DEFAULT, main  # noqa: F401
