"""Figures drawn in forked processes while the caller goes on (runs the arm, writes files).

This module does not import matplotlib: the child that draws does, while the parent runs
(0.45 s off ``make sim``'s critical path).
"""

from __future__ import annotations

from pathlib import Path


def _draw(name: str, args: tuple) -> Path:
    from . import figures

    return getattr(figures, name)(*args)


class FigurePool:
    """``draw(name, *args)`` runs ``hmmr_bullet.output.figures.<name>(*args)`` (a figure
    function, returning its path) in a forked process and returns at once; :meth:`paths`
    waits for them, in order, and re-raises a figure's error. ``workers <= 1`` draws each
    figure when it is asked for. Fork: the child has the data already, a figure starts in
    milliseconds. Use as a context manager (workers are stopped on an error or an interruption)."""

    def __init__(self, workers: int = 1):
        self._pool = None
        self._results: list = []
        if workers > 1:
            import multiprocessing
            from concurrent.futures import ProcessPoolExecutor

            self._pool = ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("fork"))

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
