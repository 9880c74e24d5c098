"""PyBullet, imported once and quietly: the only door through which the package reaches it."""

from __future__ import annotations

import os
import sys


def _import_pybullet():
    """Import pybullet without the "pybullet build time" banner its C code writes to stderr,
    where only our one-line errors belong (it appeared once per worker in `table`)."""
    if "pybullet" in sys.modules:
        return sys.modules["pybullet"]
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 2)
            import pybullet
    finally:
        os.dup2(saved, 2)
        os.close(saved)
    return pybullet


p = _import_pybullet()
