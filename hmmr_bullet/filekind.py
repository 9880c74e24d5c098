"""What a path a user names is, before it is read: reading a named pipe waits for a writer
forever, and a device such as ``/dev/zero`` never ends, so every reader of a user's file (a
scenario, a CSV, a bag, a URDF) asks :func:`not_a_file` first."""

from __future__ import annotations

import errno
import os
import stat
from pathlib import Path


def not_a_file(path: str | Path) -> str | None:
    """What ``path`` is if it is not a regular file (or a link to one), for a message:
    ``"a folder"``, ``"a named pipe (FIFO)"``, ``"a device"``, ``"a socket"``, ``"a link to
    nothing"``, ``"a loop of links"``, ``"missing"``; None for a regular file."""
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        return "a link to nothing" if os.path.islink(path) else "missing"
    except OSError as e:  # ELOOP: a loop of links; EACCES on a folder of the path
        return "a loop of links" if e.errno == errno.ELOOP else f"unreadable ({e.strerror or type(e).__name__})"
    if stat.S_ISREG(mode):
        return None
    if stat.S_ISDIR(mode):
        return "a folder"
    if stat.S_ISFIFO(mode):
        return "a named pipe (FIFO)"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    return "a socket" if stat.S_ISSOCK(mode) else "not a regular file"
