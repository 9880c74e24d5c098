"""Worker processes of the experiments' pools (``table``'s jobs, ``sim``'s runs): set up for
their whole life, dying with their parent, and stopped at once on an interruption
(:mod:`hmmr_bullet.processes`)."""

from __future__ import annotations

import logging
import os

from ..core.threads import pin_process
from ..processes import die_with, stop_workers, watch_parent

__all__ = ["init_worker", "default_workers", "stop_workers", "watch_parent"]


def init_worker(level: int, parent: int) -> None:
    """A worker process (``initializer`` of the pools): logs hmmlearn as its parent does (the
    CLI hides its convergence chatter), pins BLAS to one thread for its whole life (two
    workers on two cores), and dies with its parent, or at once on SIGTERM."""
    die_with(parent)
    logging.getLogger("hmmlearn").setLevel(level)
    pin_process()


def default_workers() -> int:
    """One worker per core this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)
