"""The package's one process pool (:class:`Pool`), used for ``table``'s jobs, ``sim``'s runs and
the figures: its workers die with their parent, are stopped at once on an error or an
interruption, and hand results back in submission order (or with their keys).

A pool starts no thread in its owner: a submitted job is sent at once, a map's as workers free
up, and results come back whenever the owner calls into any pool (submits, waits for a result,
maps), so that a pool forked later (``sim``'s runs while the figures' pool draws) forks a
process with no other thread; a fork beside threads may copy a lock one of them holds into the
child (Python 3.12 warns of it). A worker has a thread of its own that takes its jobs off the
pipe as they come, so an owner that sends one never waits for the worker to finish the one
before.

Shared by the layers that start processes (``experiments`` and ``output``), so that neither
imports the other for it. Why not joblib (loky) or joblib's multiprocessing backend: the
README's "Dependencies, and why" (``benchmarks/bench_pools.py`` measures them).
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import queue
import signal
import threading
import time
import traceback
import weakref
from collections import deque
from concurrent.futures import CancelledError, Future
from concurrent.futures import TimeoutError as FutureTimeout
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from multiprocessing.connection import Connection, wait
from typing import Any, Callable, Hashable, Iterable, Iterator, Literal

import tqdm

from .core.threads import pin_process

# tqdm starts a monitor thread with a bar (even a disabled one) that lives as long as a bar
# does: a pool forked inside one (sim's runs start inside their bar) would fork beside it.
# Set here, where every module that makes a bar and a pool is sure to have passed first.
tqdm.tqdm.monitor_interval = 0

__all__ = ["Pool", "START_METHODS", "default_workers", "setup_child", "die_with", "watch_parent",
           "stop_processes", "interrupts_blocked", "INTERRUPT_SIGNALS"]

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


#: The signals the CLI turns into a KeyboardInterrupt: SIGTERM, Ctrl-C, and the alarm by which
#: it takes one that came during an import (``hmmr_bullet.cli``).
INTERRUPT_SIGNALS = frozenset({signal.SIGTERM, signal.SIGINT, signal.SIGALRM})


@contextmanager
def interrupts_blocked():
    """:data:`INTERRUPT_SIGNALS` held back in this thread while the block runs; one that arrives
    meanwhile is delivered at its end. A pool's workers are started inside it, so they start
    with them blocked (the mask survives fork and exec) until :func:`die_with` has set them up.

    Why: a forked child inherits the CLI's handler, which turns SIGTERM into a
    KeyboardInterrupt. A SIGTERM that reached a child between ``fork`` and the start of its
    job (a pool stopped at once after an error) would raise in the copy of the parent's stack
    and run the parent's code on in the child. In the parent, an interruption raised in the
    callbacks that run at a fork would be printed and dropped (Python ignores their errors).
    """
    old = signal.pthread_sigmask(signal.SIG_BLOCK, INTERRUPT_SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def die_with(parent: int) -> None:
    """Set up a child process of ``parent``: SIGTERM ends it (a forked child inherits the CLI's
    handler, which turns SIGTERM into a KeyboardInterrupt that an import can outlast; and
    :func:`interrupts_blocked` started it with the interruptions blocked: a SIGTERM that is
    pending ends it now), Ctrl-C is left to the parent, and it exits when ``parent`` is gone.

    Ctrl-C at a terminal signals the whole process group: the parent unwinds and stops its
    workers with SIGTERM, where a worker's own KeyboardInterrupt would print its traceback."""
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, INTERRUPT_SIGNALS)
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


#: jobs of a map a worker holds at once: the one it runs and the next, so that it never waits
#: for the owner, while the others go to whichever worker is free first
PER_WORKER = 2


#: seconds a terminated worker has to end before it is killed: it only has to unwind a job
STOP_GRACE = 2.0


def stop_processes(procs: Iterable[multiprocessing.Process]) -> None:
    """Terminate the processes now (an interruption: their jobs are lost anyway), killing
    those that do not end within :data:`STOP_GRACE`."""
    procs = list(procs)
    for proc in procs:
        if proc.is_alive():
            proc.terminate()
    for proc in procs:
        proc.join(timeout=STOP_GRACE)
        if proc.is_alive():  # SIGTERM arrived before it could act on it (just forked): SIGKILL
            proc.kill()
            proc.join(timeout=5)


class RemoteTraceback(Exception):
    """The ``__cause__`` of an error raised in a job: the worker's traceback, as text."""

    def __init__(self, tb: str):
        super().__init__(tb)
        self.tb = tb

    def __str__(self) -> str:
        return f'\n"""\n{self.tb}"""'


def _worker_main(jobs: Connection, results: Connection, setup: tuple) -> None:
    """A worker's life: set up (:func:`setup_child`), then run the jobs as they come, sending
    back ``(True, result)`` or ``(False, error, traceback)`` for each, until the owner sends
    ``None`` or goes away."""
    inbox: queue.SimpleQueue = queue.SimpleQueue()

    def take() -> None:  # empties the pipe as jobs come, so that a send never waits on a job
        while True:
            try:
                job = jobs.recv()
            except (EOFError, OSError):
                job = None
            except BaseException as e:  # a job that cannot be unpickled here: its error is its result
                job = (_raise, (e, traceback.format_exc()))
            inbox.put(job)
            if job is None:
                return

    # taking jobs from the start, while the set-up runs (an init that loads matplotlib): the
    # thread keeps the interruptions blocked (started inside interrupts_blocked), so a signal
    # always reaches the main thread once die_with has unblocked it there
    threading.Thread(target=take, daemon=True).start()
    setup_child(*setup)
    while True:
        job = inbox.get()
        if job is None:
            return
        fn, args = job
        try:
            out = (True, fn(*args))
        except BaseException as e:
            out = (False, e, traceback.format_exc())
        try:
            results.send(out)
        except (BrokenPipeError, EOFError):
            return
        except Exception as e:  # a result or an error that does not pickle
            results.send((False, RuntimeError(f"a job's {'result' if out[0] else 'error'} could not be sent "
                                              f"back: {type(e).__name__}: {e}"), traceback.format_exc()))


def _raise(error: BaseException, tb: str):
    raise error


class _Future(Future):
    """A job's future: waiting for it serves the pools (no thread of the owner does)."""

    def __init__(self, pool: "Pool"):
        super().__init__()
        self._pool = pool

    def result(self, timeout: float | None = None):
        _serve_until(lambda: self.done(), timeout)
        return super().result(timeout=0)

    def exception(self, timeout: float | None = None):
        _serve_until(lambda: self.done(), timeout)
        return super().exception(timeout=0)


def _ended(w: "_Worker") -> str:
    """Why the pool broke: a worker ended, with its exit code."""
    w.process.join(timeout=1)  # its exit code is known once it is reaped
    return f"a worker of the pool ended unexpectedly (exit code {w.process.exitcode})"


class _Worker:
    """One worker process, its two pipes, and the futures of the jobs sent to it, in order."""

    def __init__(self, ctx, setup: tuple):
        jobs_r, self.jobs = ctx.Pipe(duplex=False)
        self.results, results_w = ctx.Pipe(duplex=False)
        self.process = ctx.Process(target=_worker_main, args=(jobs_r, results_w, setup), daemon=True)
        self.process.start()
        jobs_r.close()
        results_w.close()
        self.sent: deque[_Future] = deque()


_live: "weakref.WeakSet[Pool]" = weakref.WeakSet()  # the pools with workers, served together
# a forked worker has copies of its owner's pools: they are not its own to serve
os.register_at_fork(after_in_child=_live.clear)


def _serve(timeout: float | None) -> bool:
    """Send queued jobs to workers with room, then wait up to ``timeout`` for results (or a
    worker's end) in every live pool and take them; False if no worker had a job to answer."""
    pools = [p for p in list(_live) if p._workers]
    for p in pools:
        p._dispatch()
    ready_on = {}
    for p in pools:
        for w in p._workers:
            if w.sent:
                ready_on[w.results] = (p, w)
                ready_on[w.process.sentinel] = (p, w)
    if not ready_on:
        return False
    for obj in wait(list(ready_on), timeout):
        p, w = ready_on[obj]
        if w not in p._workers:  # the pool was stopped by what was taken before
            continue
        if obj is w.results:
            p._receive(w)
        else:  # the worker ended: take what it sent before; a job it did not answer breaks the pool
            while w.sent and w in p._workers and w.results.poll():
                p._receive(w)
            if w.sent and w in p._workers:
                p._broken(_ended(w))
    return True


def _serve_until(done: Callable[[], bool], timeout: float | None = None) -> None:
    """Serve the pools until ``done()`` (``timeout``: at most that long)."""
    end = None if timeout is None else time.monotonic() + timeout
    while not done():
        left = None if end is None else end - time.monotonic()
        if left is not None and left <= 0:
            raise FutureTimeout
        if not _serve(left) and not done():  # nothing sent anywhere: no answer can come
            raise RuntimeError("waiting for a job no worker holds (its pool was shut down)")


class Pool:
    """Worker processes that die with their parent, stop at once on an error or an
    interruption, and return results in submission order.

    Use as a context manager: on leaving the block normally it waits for the submitted jobs;
    on any exception (an error, Ctrl-C, the CLI's SIGTERM, a closed generator) it stops the
    workers at once and runs no queued job. The workers start with the first job. No thread
    is started in this process: jobs are sent and results taken whenever this process calls
    into a pool (see the module's docstring).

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
        self._ctx = multiprocessing.get_context(start)
        self._setup = (os.getpid(), level, pin_blas, init, tuple(initargs))
        self._workers: list[_Worker] = []
        self._queued: deque[tuple[_Future, Callable, tuple, bool]] = deque()
        self._stopped = False
        self._closed = False
        self._broken_reason: str | None = None

    @property
    def processes(self) -> list[multiprocessing.Process]:
        """The worker processes started so far (none once the pool is shut down or stopped)."""
        return [w.process for w in self._workers]

    def submit(self, fn: Callable, /, *args) -> Future:
        """Run ``fn(*args)`` in a worker; its :class:`~concurrent.futures.Future`. The job is
        sent at once (the worker takes it off the pipe while it runs the ones before)."""
        return self._submit(fn, args, held=False)

    def _submit(self, fn: Callable, args: tuple, held: bool) -> _Future:
        """``held``: a job of a map, sent once a worker has room (:data:`PER_WORKER`); else
        sent now, to the least busy worker (a figure, which waits for nobody to serve it)."""
        if self._broken_reason:
            raise BrokenProcessPool(self._broken_reason)
        if self._closed or self._stopped:
            raise RuntimeError("cannot submit to a pool that is shut down or stopped")
        if not self._workers:
            with interrupts_blocked():  # the workers start with them blocked, until die_with
                self._workers = [_Worker(self._ctx, self._setup) for _ in range(self.workers)]
            _live.add(self)
        future = _Future(self)
        self._queued.append((future, fn, args, held))
        self._dispatch()
        return future

    def _dispatch(self) -> None:
        """Send queued jobs, in order, each to the least busy worker (a map's once it has room)."""
        while self._queued and not self._stopped:
            w = min(self._workers, key=lambda w: len(w.sent))
            future, fn, args, held = self._queued[0]
            if held and len(w.sent) >= PER_WORKER:
                return
            try:
                w.jobs.send((fn, args))
            except (BrokenPipeError, OSError):
                self._broken(_ended(w))
                return
            except Exception as e:  # the job does not pickle: its error, here
                self._queued.popleft()
                future.set_exception(e)
                continue
            self._queued.popleft()
            w.sent.append(future)

    def _receive(self, w: _Worker) -> None:
        try:
            out = w.results.recv()
        except (EOFError, OSError):
            self._broken(_ended(w))
            return
        future = w.sent.popleft()
        if out[0]:
            future.set_result(out[1])
        else:
            error = out[1]
            error.__cause__ = RemoteTraceback(out[2])
            future.set_exception(error)

    def _broken(self, reason: str) -> None:
        """A worker died: every job not done fails, the other workers are stopped."""
        self._broken_reason = reason
        for w in self._workers:
            while w.sent:
                w.sent.popleft().set_exception(BrokenProcessPool(reason))
        while self._queued:
            self._queued.popleft()[0].set_exception(BrokenProcessPool(reason))
        self._end(stop=True)

    def map(self, fn: Callable, items: Iterable, *, progress: Callable[[], Any] | None = None) -> list:
        """``[fn(item) for item in items]``, computed in the workers, in the order of ``items``.

        ``progress``: called once per result, as each job finishes (a progress bar's
        ``update``). The first error in a job, or an interruption, stops the workers (the
        other jobs are not waited for) and is raised here.
        """
        try:
            futures = [self._submit(fn, (item,), held=True) for item in items]
            for _ in self._completed(futures):
                if progress is not None:
                    progress()
            return [f.result() for f in futures]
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
            futures = {self._submit(fn, tuple(args), held=True): key for key, args in jobs.items()}
            for f in self._completed(list(futures)):
                yield futures[f], f.result()
        except BaseException:
            self.stop()
            raise

    def _completed(self, futures: list[Future]) -> Iterator[Future]:
        """The futures as they finish; the first that failed raises its error."""
        pending = list(futures)
        while pending:
            _serve_until(lambda: any(f.done() for f in pending))
            for f in [f for f in pending if f.done()]:
                pending.remove(f)
                if f.exception(timeout=0) is not None:
                    raise f.exception(timeout=0)
                yield f

    def shutdown(self, wait: bool = True) -> None:
        """No more jobs: the workers exit once the submitted ones are done (``wait``: wait
        for them)."""
        if self._stopped or self._closed:
            return
        if wait:
            _serve_until(lambda: not self._queued and not any(w.sent for w in self._workers))
        else:  # the workers exit once they have run what they hold; nothing will be taken back
            for w in self._workers:
                for f in w.sent:
                    f.cancel()
            for f, *_ in self._queued:
                f.cancel()
            self._queued.clear()
        self._end(stop=False, wait=wait)

    def stop(self) -> None:
        """Stop the workers now (:func:`stop_processes`); queued jobs never run. Calling it
        again does nothing."""
        if self._stopped:
            return
        self._end(stop=True)

    def _end(self, stop: bool, wait: bool = True) -> None:
        workers = self._workers
        if stop:
            stop_processes(w.process for w in workers)
            for w in workers:
                for f in w.sent:
                    f.cancel() or f.done() or f.set_exception(CancelledError())
            for f, *_ in self._queued:
                f.cancel()
            self._queued.clear()
        else:
            for w in workers:
                try:
                    w.jobs.send(None)
                except OSError:
                    pass
            if wait:
                for w in workers:
                    w.process.join()
        for w in workers:
            w.jobs.close()
            w.results.close()
        self._workers = []
        _live.discard(self)
        if stop:
            self._stopped = True  # only once they are stopped: an interrupted stop can be retried
        else:
            self._closed = True

    def __enter__(self) -> "Pool":
        return self

    def __exit__(self, kind, *exc) -> None:
        if kind is None:
            self.shutdown(wait=True)
        else:
            self.stop()
