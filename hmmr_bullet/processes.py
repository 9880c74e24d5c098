"""The package's one process pool (:class:`Pool`), used for ``table``'s jobs, ``sim``'s runs and
the figures: its workers die with their parent, are stopped at once on an error or an
interruption, and hand results back in submission order (or with their keys).

Shared by the layers that start processes (``experiments`` and ``output``), so that neither
imports the other for it. Why not joblib (loky) or joblib's multiprocessing backend: the
README's "Dependencies, and why" (``benchmarks/bench_pools.py`` measures them).
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import signal
import threading
import time
from contextlib import contextmanager
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from typing import Any, Callable, Hashable, Iterable, Iterator, Literal

from .core.threads import pin_process

__all__ = ["Pool", "START_METHODS", "default_workers", "setup_child", "die_with", "watch_parent",
           "stop_workers", "sigterm_blocked"]

#: how a pool starts its workers. A forkserver is not among them: its workers are the fork
#: server's children, so a worker could not tell from ``os.getppid()`` that the pool's owner died.
START_METHODS = ("fork", "spawn")

#: the logger whose level the workers take from their parent: the CLI hides hmmlearn's
#: convergence chatter, and a spawned worker would start with logging's defaults
QUIET_LOGGER = "hmmlearn"


def default_workers() -> int:
    """One worker per core this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def watch_parent(parent: int, period: float = 0.5) -> None:
    """Exit this process as soon as its parent is gone (killed, even by SIGKILL): the process
    is then re-parented, so ``os.getppid()`` changes."""
    while True:
        time.sleep(period)
        if os.getppid() != parent:
            os._exit(1)


@contextmanager
def sigterm_blocked():
    """SIGTERM held back in this thread while the block runs; one that arrives meanwhile is
    delivered at its end. A pool's workers are started inside it, so they start with SIGTERM
    blocked (the mask survives fork and exec) until :func:`die_with` has set it up.

    Why: a forked child inherits the CLI's handler, which turns SIGTERM into a
    KeyboardInterrupt. A SIGTERM that reached a child between ``fork`` and the start of its
    job (a pool stopped at once after an error) would raise in the copy of the parent's stack
    and run the parent's code on in the child.
    """
    old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGTERM})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def die_with(parent: int) -> None:
    """Set up a child process of ``parent``: SIGTERM ends it (a forked child inherits the CLI's
    handler, which turns SIGTERM into a KeyboardInterrupt that an import can outlast; and
    :func:`sigterm_blocked` started it with SIGTERM blocked: one that is pending ends it now),
    and it exits when ``parent`` is gone."""
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGTERM})
    threading.Thread(target=watch_parent, args=(parent,), daemon=True).start()


def setup_child(parent: int, log_level: int, pin_blas: bool = True, init: Callable | None = None,
                initargs: tuple = ()) -> None:
    """Set up a worker of a :class:`Pool` for its whole life (its ``initializer``).

    Parameters
    ----------
    parent : int
        The pool's owner: the worker dies with it (:func:`die_with`), first, so that nothing
        after can outlive a parent that is already gone.
    log_level : int
        The level of the ``hmmlearn`` logger in the worker.
    pin_blas : bool
        One BLAS and OpenMP thread for the worker's life (:func:`~hmmr_bullet.core.threads.pin_process`:
        two workers on two cores, small matrices).
    init : callable, optional
        Called last, with ``initargs``.
    initargs : tuple
    """
    die_with(parent)
    logging.getLogger(QUIET_LOGGER).setLevel(log_level)
    if pin_blas:
        pin_process()
    if init is not None:
        init(*initargs)


def stop_workers(pool: ProcessPoolExecutor) -> None:
    """Terminate the pool's worker processes now (an interruption: their jobs are lost
    anyway), then let the executor clean up without waiting for them."""
    procs = list((getattr(pool, "_processes", None) or {}).values())
    for proc in procs:
        if proc.is_alive():
            proc.terminate()
    for proc in procs:
        proc.join(timeout=2)
        if proc.is_alive():  # SIGTERM arrived before it could act on it (just forked): SIGKILL
            proc.kill()
            proc.join(timeout=5)
    pool.shutdown(wait=False, cancel_futures=True)


class Pool:
    """Worker processes that die with their parent, stop at once on an error or an
    interruption, and return results in submission order.

    Use as a context manager: on leaving the block normally it waits for the submitted jobs;
    on any exception (an error, Ctrl-C, the CLI's SIGTERM, a closed generator) it stops the
    workers at once and runs no queued job.

    Parameters
    ----------
    workers : int
        Worker processes (>= 1).
    start : {"fork", "spawn"}
        ``"fork"``: a worker shares the parent's imports and compiled code, so it is ready at
        once (close PyBullet clients before). ``"spawn"``: a fresh interpreter per worker,
        with no forked PyBullet or BLAS thread state.
    init : callable, optional
        Called in each worker, once, after its set-up (:func:`setup_child`), with ``initargs``;
        must be picklable (a module-level function) for ``"spawn"``.
    initargs : tuple
    pin_blas : bool
        One BLAS and OpenMP thread in each worker (loads the fit's libraries in it).
    log_level : int, optional
        The workers' ``hmmlearn`` logging level (default: this process's, now).
    """

    def __init__(self, workers: int, *, start: Literal["fork", "spawn"], init: Callable | None = None,
                 initargs: tuple = (), pin_blas: bool = True, log_level: int | None = None):
        if start not in START_METHODS:
            raise ValueError(f"start: expected one of {', '.join(START_METHODS)}, got {start!r}")
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise ValueError(f"workers: expected an integer >= 1, got {workers!r}")
        level = logging.getLogger(QUIET_LOGGER).getEffectiveLevel() if log_level is None else log_level
        self.workers = workers
        self.start = start
        self._stopped = False
        self._executor = ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context(start),
                                             initializer=setup_child,
                                             initargs=(os.getpid(), level, pin_blas, init, tuple(initargs)))

    @property
    def processes(self) -> list[multiprocessing.Process]:
        """The worker processes started so far (none once the pool is shut down or stopped)."""
        return list((self._executor._processes or {}).values())

    def submit(self, fn: Callable, /, *args) -> Future:
        """Run ``fn(*args)`` in a worker; its :class:`~concurrent.futures.Future`."""
        with sigterm_blocked():  # submit starts the workers it needs
            return self._executor.submit(fn, *args)

    def map(self, fn: Callable, items: Iterable, *, progress: Callable[[], Any] | None = None) -> list:
        """``[fn(item) for item in items]``, computed in the workers, in the order of ``items``.

        ``progress``: called once per result, as each job finishes (a progress bar's
        ``update``). The first error in a job, or an interruption, stops the workers (the
        other jobs are not waited for) and is raised here.
        """
        try:
            futures = {self.submit(fn, item): n for n, item in enumerate(items)}
            out: list = [None] * len(futures)
            for f in as_completed(futures):
                out[futures[f]] = f.result()
                if progress is not None:
                    progress()
            return out
        except BaseException:
            self.stop()
            raise

    def as_completed(self, fn: Callable, jobs: dict[Hashable, tuple]) -> Iterator[tuple[Hashable, Any]]:
        """``(key, fn(*args))`` for every ``key: args`` of ``jobs``, as the jobs finish (all are
        submitted at once, in the order of ``jobs``).

        An error in a job, an interruption, or the caller closing the generator stops the
        workers: no queued job runs.
        """
        try:
            futures = {self.submit(fn, *args): key for key, args in jobs.items()}
            for f in as_completed(futures):
                yield futures[f], f.result()
        except BaseException:
            self.stop()
            raise

    def shutdown(self, wait: bool = True) -> None:
        """No more jobs: the workers exit once the submitted ones are done (``wait``: wait
        for them)."""
        if not self._stopped:
            self._executor.shutdown(wait=wait)

    def stop(self) -> None:
        """Stop the workers now (:func:`stop_workers`); queued jobs never run. Calling it
        again does nothing."""
        if self._stopped:
            return
        stop_workers(self._executor)
        self._stopped = True  # only once they are stopped: an interrupted stop can be retried

    def __enter__(self) -> "Pool":
        return self

    def __exit__(self, kind, *exc) -> None:
        if kind is None:
            self.shutdown(wait=True)
        else:
            self.stop()
