"""``python -m hmmr_bullet``: the same as the ``hmmr-bullet`` command."""

import sys

from .cli import run

sys.exit(run())
