"""Velocities of recorded positions, and the checks every demonstration shares.

Positions alone (a user's recordings) get their velocities from a Savitzky-Golay
differentiator, never from raw finite differences of noisy samples (docs/algorithm.md
section 1).
"""

from __future__ import annotations

import numpy as np

from ..errors import DataError, shown
from ..limits import MAX_TIME_STEP, MIN_SAMPLES, MIN_TIME_STEP

MAX_WINDOW = 201  # samples: the largest Savitzky-Golay window (default or given)


def check_time_step(dt) -> None:
    """A time step must be a real number of seconds in [MIN_TIME_STEP, MAX_TIME_STEP] (one-line
    DataError; a value of another type, a 0-d array or a complex number, is named as such)."""
    if isinstance(dt, bool) or not isinstance(dt, (int, float, np.integer, np.floating)):
        hint = "; give float(dt)" if isinstance(dt, np.ndarray) and dt.size == 1 else ""
        raise DataError(f"dt must be a number of seconds, got {shown(dt)} (a {type(dt).__name__}{hint})")
    if not (np.isfinite(dt) and MIN_TIME_STEP <= dt <= MAX_TIME_STEP):
        raise DataError(f"dt must be a time step in [{MIN_TIME_STEP:g}, {MAX_TIME_STEP:g}] s, got {dt!r}")


def window_problem(window: int) -> str | None:
    """What is wrong with a Savitzky-Golay window of ``window`` samples (an integer already in
    range), or None: it is centred, so odd, and one sample differentiates nothing; 0 means
    "about T/10"."""
    if window and (window < 3 or window % 2 == 0):
        return "give an odd number of samples from 3 (or 0: about T/10)"
    return None


def savgol_velocity(x: np.ndarray, dt: float, window: int = 0) -> np.ndarray:
    """Velocity of a ``(T, D)`` position record by a Savitzky-Golay differentiator.

    A cubic is fitted in a sliding window and differentiated, so measurement noise is not
    amplified as raw finite differences do. The cap keeps the cost linear in T: scipy's
    filter costs O(T w), so an uncapped T/10 window would make a long file quadratic.

    Parameters
    ----------
    x : ndarray, shape (T, D)
        Positions, one row per sample, at least ``MIN_SAMPLES`` rows.
    dt : float
        Seconds between samples, > 0.
    window : int, default=0
        Samples in the window: odd, from 3 to ``MAX_WINDOW``; 0 picks the odd number nearest
        T/10, at least 5 and at most ``MAX_WINDOW``. A window longer than the record is
        shortened to the record (less one sample if T is even).

    Returns
    -------
    ndarray, shape (T, D)
        Velocities, in ``x``'s units per second.

    Raises
    ------
    DataError
        One line, for a bad window, time step or record.
    """
    if isinstance(window, bool) or not isinstance(window, (int, np.integer)) or not 0 <= window <= MAX_WINDOW:
        raise DataError(f"velocity window must be an integer in [0, {MAX_WINDOW}] (0: about T/10), got {window!r}")
    problem = window_problem(window)
    if problem:
        raise DataError(f"velocity window {window}: {problem}")
    # a positive step only: the loaders name the file and suggest a rate for a step out of range
    if isinstance(dt, bool) or not isinstance(dt, (int, float, np.number)) or not (np.isfinite(dt) and dt > 0):
        raise DataError(f"dt must be a positive number of seconds, got {dt!r}")
    x = np.asarray(x, dtype=float)
    if x.ndim != 2 or len(x) < MIN_SAMPLES:
        raise DataError(f"positions: expected shape (T, D) with T >= {MIN_SAMPLES}, got {x.shape}")
    from scipy.signal import savgol_filter  # a slow import (scipy.stats behind it): only when needed

    w = savgol_window(len(x), window)
    return savgol_filter(x, w, polyorder=min(3, w - 1), deriv=1, delta=dt, axis=0, mode="interp")


def savgol_window(T: int, window: int = 0) -> int:
    """The window :func:`savgol_velocity` uses on ``T`` samples: ``window`` (0: the odd number
    nearest T/10, from 5, at most :data:`MAX_WINDOW`), and at most T (the odd number below it)."""
    w = window or min(MAX_WINDOW, max(5, int(round(T / 10)) | 1))
    return min(w, T if T % 2 else T - 1)
