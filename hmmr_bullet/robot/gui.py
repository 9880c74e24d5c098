"""The PyBullet window: draw the commanded path and play the run at path speed.

Headless runs (``p.DIRECT``) never use this: they draw nothing and run flat out.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import sys
import time

import numpy as np

from .bullet import p


def display_problem() -> str | None:
    """Why the PyBullet window cannot open here, or None. On Linux it needs a display, and
    the X server it names must answer: PyBullet itself, failing to reach it, ends the whole
    process (exit 1, "cannot connect to X server"), where this is one line before any work."""
    if not sys.platform.startswith("linux"):
        return None
    display = os.environ.get("DISPLAY")
    if not display:
        return None if os.environ.get("WAYLAND_DISPLAY") else "it needs a display, and DISPLAY is not set"
    name = ctypes.util.find_library("X11")
    if name is None:  # PyBullet loads the same library: without it, let PyBullet say so
        return None
    try:
        x11 = ctypes.CDLL(name)
    except OSError:
        return None
    x11.XOpenDisplay.restype, x11.XOpenDisplay.argtypes = ctypes.c_void_p, [ctypes.c_char_p]
    x11.XCloseDisplay.argtypes = [ctypes.c_void_p]
    handle = x11.XOpenDisplay(os.fsencode(display))
    if not handle:
        return f"it cannot reach the X server of DISPLAY={display}"
    x11.XCloseDisplay(handle)
    return None


class GuiPacer:
    """Paces one run in the GUI: :meth:`draw_path` once, then :meth:`wait` before each point."""

    def __init__(self, arm) -> None:
        self._cid = arm.client_id
        self._t0 = time.perf_counter()

    def draw_path(self, path: np.ndarray) -> None:
        """Draw the commanded path ``(T, 3)`` as green debug lines (they show only in the GUI)."""
        for a0, a1 in zip(path[:-1], path[1:]):
            p.addUserDebugLine(a0.tolist(), a1.tolist(), [0, 0.6, 0], 2.0, physicsClientId=self._cid)
        self._t0 = time.perf_counter()

    def wait(self, t: float) -> None:
        """Sleep until ``t`` seconds of path time have passed since :meth:`draw_path`."""
        time.sleep(max(0.0, self._t0 + t - time.perf_counter()))
