"""Worker processes of the pools (``table``'s jobs, ``sim``'s runs): set up for their whole
life, dying with their parent, and stopped at once on an interruption."""

from __future__ import annotations

import logging
import os
import time
from concurrent.futures import ProcessPoolExecutor


def watch_parent(parent: int, period: float = 0.5) -> None:
    """Exit this worker as soon as its parent is gone (killed, even by SIGKILL): the worker
    is then re-parented, so ``os.getppid()`` changes."""
    while True:
        time.sleep(period)
        if os.getppid() != parent:
            os._exit(1)


def init_worker(level: int, parent: int) -> None:
    """A worker process (``initializer`` of the pools): logs hmmlearn as its parent does (the CLI hides its convergence
    chatter), pins BLAS to one thread for its whole life (two workers on two cores), and dies
    with its parent, or at once on SIGTERM (a forked worker inherits the CLI's handler, which
    turns SIGTERM into a KeyboardInterrupt)."""
    import signal
    import threading

    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    logging.getLogger("hmmlearn").setLevel(level)
    from ..core.threads import pin_process

    pin_process()
    threading.Thread(target=watch_parent, args=(parent,), daemon=True).start()


def stop_workers(pool: ProcessPoolExecutor) -> None:
    """Terminate the pool's worker processes now (an interruption: their jobs are lost
    anyway), then let the executor clean up without waiting for them."""
    procs = list(getattr(pool, "_processes", {}).values())
    for proc in procs:
        if proc.is_alive():
            proc.terminate()
    for proc in procs:
        proc.join(timeout=2)
        if proc.is_alive():  # SIGTERM arrived before it could act on it (just forked): SIGKILL
            proc.kill()
            proc.join(timeout=5)
    pool.shutdown(wait=False, cancel_futures=True)


def default_workers() -> int:
    """One worker per core this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)
