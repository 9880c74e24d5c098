"""One BLAS thread inside the small-matrix work of fits and rollouts.

Multithreaded OpenBLAS made EM on these small matrices ~12x slower on a 2-core machine,
and a fresh ``threadpool_limits(...)`` costs 2-3 ms per call once the libraries are loaded
(it inspects every loaded library). One :class:`threadpoolctl.ThreadpoolController`,
inspected once per process, is cached; its ``limit`` context then costs tens of microseconds.
:mod:`hmmr_bullet.core.model` imports scikit-learn and hmmlearn at module level so that
their thread pools are loaded before the controller looks.
"""

from __future__ import annotations

import contextlib
from functools import lru_cache

from threadpoolctl import ThreadpoolController


@lru_cache(maxsize=1)
def _controller() -> ThreadpoolController:
    return ThreadpoolController()


@contextlib.contextmanager
def one_blas_thread(user_api: str | None = "blas"):
    """Limit the BLAS thread pools (``user_api=None``: OpenMP too) to one thread inside
    the ``with`` block."""
    with _controller().limit(limits=1, user_api=user_api):
        yield
