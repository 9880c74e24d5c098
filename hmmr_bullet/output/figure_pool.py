"""Every figure is drawn through here: in a forked process while the caller goes on (fits,
runs the arm, writes files), or in this process (``FigurePool(0)``).

This is the one place that loads :mod:`hmmr_bullet.output.figures` (and with it
matplotlib): a command that draws nothing does not pay for it, and a drawing process loads
it while its parent works.
"""

from __future__ import annotations

from pathlib import Path

from ..processes import Pool


def _figures():
    """:mod:`hmmr_bullet.output.figures`, imported on first use."""
    from . import figures

    return figures


def _draw(name: str, args: tuple) -> Path:
    return getattr(_figures(), name)(*args)


def draw(name: str, *args) -> Path:
    """Draw figure ``name`` (a function of :mod:`hmmr_bullet.output.figures`) of ``args`` in
    this process, now; returns the figure's path."""
    return _draw(name, args)


class FigurePool:
    """``draw(name, *args, path)`` runs ``hmmr_bullet.output.figures.<name>(*args, path)`` (a
    figure function, writing ``path`` and returning it) in a forked process and returns at
    once; :meth:`paths` waits for them, in order, and re-raises a figure's error.
    ``processes=0`` draws each figure when it is asked for.

    One process draws every figure (the default): started with the pool, it loads matplotlib
    while the caller works, and the second figure finds its fonts loaded. The data reach it
    pickled. Use as a context manager: on an error or an interruption the process is stopped
    and the temporary file of a figure it was writing is removed."""

    def __init__(self, processes: int = 1):
        self._pool = None
        self._stopped = False
        self._results: list = []
        self._paths: list[Path] = []
        if processes > 0:
            # no BLAS pin: a drawing process fits nothing, and pinning would load the fit's libraries
            self._pool = Pool(processes, start="fork", init=_figures, pin_blas=False)
            self._pool.submit(int)  # start the process now: it loads matplotlib while the caller works

    def draw(self, name: str, *args) -> None:
        """Draw figure ``name`` (a function of :mod:`hmmr_bullet.output.figures`) of ``args``,
        whose last is the figure's path."""
        self._paths.append(Path(args[-1]))
        self._results.append(_draw(name, args) if self._pool is None else self._pool.submit(_draw, name, args))

    def paths(self) -> list[Path]:
        """The figures' paths, once every one is written."""
        return [r if self._pool is None else r.result() for r in self._results]

    def __enter__(self) -> "FigurePool":
        return self

    def __exit__(self, kind, *exc) -> None:
        if self._pool is not None and kind is None:
            self._pool.shutdown(wait=True)
        elif kind is not None:
            self.abort()

    def abort(self) -> None:
        """Stop drawing now (an error or an interruption): the process is stopped and the
        temporary file of a figure it was writing removed. Calling it again does nothing."""
        if self._pool is None or self._stopped:
            return
        self._pool.stop()  # do not wait for figures nobody will look at
        self._stopped = True  # only once they are stopped: an interrupted stop can be retried
        for path in self._paths:  # what atomic_write of a killed process left behind
            for tmp in path.parent.glob(f".{path.name}.*.tmp"):
                tmp.unlink(missing_ok=True)
