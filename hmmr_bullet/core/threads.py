"""One BLAS thread inside the small-matrix work of fits and rollouts.

On matrices this small a multithreaded BLAS spends more time waking and synchronising its
threads than computing, and with two worker processes on two cores the threads of one
compete with the other (docs/performance.md has the figures). A fresh
``threadpool_limits(...)`` inspects every loaded library on each call; one
:class:`threadpoolctl.ThreadpoolController`, inspected once per process, is cached, so
entering its ``limit`` context costs little. The controller is made after scikit-learn,
hmmlearn and scipy are loaded (elsewhere they are imported lazily, so that commands which
do not fit do not pay for them), so it sees every pool.
"""

from __future__ import annotations

import contextlib
from functools import lru_cache

from threadpoolctl import ThreadpoolController


@lru_cache(maxsize=1)
def _controller() -> ThreadpoolController:
    # the controller sees the libraries loaded when it is made: load the fit's first
    # (scikit-learn brings OpenMP, scipy its own OpenBLAS), then inspect once
    import hmmlearn.hmm  # noqa: F401
    import scipy.linalg  # noqa: F401
    import sklearn.cluster  # noqa: F401

    return ThreadpoolController()


@contextlib.contextmanager
def one_blas_thread(user_api: str | None = "blas"):
    """Limit the BLAS thread pools (``user_api=None``: OpenMP too) to one thread inside
    the ``with`` block."""
    with _controller().limit(limits=1, user_api=user_api):
        yield


def load_fit_libraries() -> None:
    """Load the fit's libraries and inspect their thread pools now (once per process): a
    process that forks workers calls it first, so that they start with both."""
    _controller()


def pin_process() -> None:
    """One BLAS and OpenMP thread for the rest of this process (a worker of a pool: two
    workers on two cores), for the libraries the fit loads too, which are loaded first."""
    _controller().limit(limits=1)  # applied now, and kept: never restored
