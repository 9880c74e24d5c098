"""Figures drawn in forked processes while the caller goes on (runs the arm, writes files).

This module does not import matplotlib: the child that draws does, while the parent runs
(0.45 s off ``make sim``'s critical path).
"""

from __future__ import annotations

from pathlib import Path


def _draw(name: str, args: tuple) -> Path:
    from . import figures

    return getattr(figures, name)(*args)


def _start() -> None:
    """The drawing process: it dies on SIGTERM (the CLI's handler, inherited through the fork,
    would turn it into a KeyboardInterrupt that an import can outlast), then loads matplotlib."""
    import signal

    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    from . import figures  # noqa: F401


class FigurePool:
    """``draw(name, *args)`` runs ``hmmr_bullet.output.figures.<name>(*args)`` (a figure
    function, returning its path) in a forked process and returns at once; :meth:`paths`
    waits for them, in order, and re-raises a figure's error. ``processes=0`` draws each
    figure when it is asked for. Fork: the child has the data already. One process draws
    every figure by default: the second figure finds matplotlib imported and its fonts
    loaded (0.5 s for a fresh process). Use as a context manager (the processes are stopped
    on an error or an interruption)."""

    def __init__(self, processes: int = 1):
        self._pool = None
        self._results: list = []
        if processes > 0:
            import multiprocessing
            from concurrent.futures import ProcessPoolExecutor

            self._pool = ProcessPoolExecutor(max_workers=processes, mp_context=multiprocessing.get_context("fork"),
                                             initializer=_start)
            self._pool.submit(int)  # start the process now: it loads matplotlib while the caller works

    def draw(self, name: str, *args) -> None:
        """Draw figure ``name`` (a function of :mod:`hmmr_bullet.output.figures`) of ``args``."""
        self._results.append(_draw(name, args) if self._pool is None else self._pool.submit(_draw, name, args))

    def paths(self) -> list[Path]:
        """The figures' paths, once every one is written."""
        return [r if self._pool is None else r.result() for r in self._results]

    def __enter__(self) -> "FigurePool":
        return self

    def __exit__(self, kind, *exc) -> None:
        if self._pool is None:
            return
        if kind is None:
            self._pool.shutdown()
        else:  # do not wait for figures nobody will look at
            from ..experiments.workers import stop_workers

            stop_workers(self._pool)
