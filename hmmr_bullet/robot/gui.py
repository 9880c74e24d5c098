"""The PyBullet window: draw the commanded path and play the run at path speed.

Headless runs (``p.DIRECT``) never use this: they draw nothing and run flat out.
"""

from __future__ import annotations

import time

import numpy as np

from .bullet import p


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
