"""Child processes of every pool (``table``'s jobs, ``sim``'s runs, the figures): they die with
their parent and are stopped at once on an interruption.

Shared by the layers that start processes (``experiments`` and ``output``), so that neither
imports the other for it.
"""

from __future__ import annotations

import os
import signal
import threading
import time
from concurrent.futures import ProcessPoolExecutor


def watch_parent(parent: int, period: float = 0.5) -> None:
    """Exit this process as soon as its parent is gone (killed, even by SIGKILL): the process
    is then re-parented, so ``os.getppid()`` changes."""
    while True:
        time.sleep(period)
        if os.getppid() != parent:
            os._exit(1)


def die_with(parent: int) -> None:
    """Set up a child process of ``parent``: SIGTERM ends it (a forked child inherits the CLI's
    handler, which turns SIGTERM into a KeyboardInterrupt that an import can outlast), and it
    exits when ``parent`` is gone."""
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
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
