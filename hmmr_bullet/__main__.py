"""``python -m hmmr_bullet``: the same as the ``hmmr-bullet`` command."""

from .cli import run

run()
