"""What stands at a path a user names, before it is read: reading a named pipe waits for a
writer forever, and a device such as ``/dev/zero`` never ends. The readers of a scenario, a
CSV, a URDF and a bag's files, and the output lock, ask :func:`other_kind` first; the model and
demonstration readers accept regular files only (``Path.is_file``) and say so in their words.
Every path a user names reads a leading ``~`` as the home folder (:func:`home`)."""

from __future__ import annotations

import errno
import os
import stat
from pathlib import Path


def home(path: str | os.PathLike) -> str:
    """``path`` with a leading ``~`` (or ``~user``) read as that home folder, as a shell reads
    it; a path holding a NUL character is left as it is, for its reader's one-line refusal. A
    file or folder literally named ``~`` is ``./~``."""
    text = os.fspath(path)
    return text if "\x00" in str(text) else os.path.expanduser(text)


def other_kind(path: str | Path) -> str | None:
    """What stands at ``path`` if it is there and is not a regular file (or a link to one), for
    a message: ``"a folder"``, ``"a named pipe (FIFO)"``, ``"a device"``, ``"a socket"``, ``"a
    link to nothing"``, ``"a loop of links"``. None for a regular file, for nothing there, and
    for a path that cannot be looked at (a folder of it not a folder, no permission): the
    reader's own error then says why."""
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        return "a link to nothing" if os.path.islink(path) else None
    except OSError as e:
        return "a loop of links" if e.errno == errno.ELOOP else None
    if stat.S_ISREG(mode):
        return None
    if stat.S_ISDIR(mode):
        return "a folder"
    if stat.S_ISFIFO(mode):
        return "a named pipe (FIFO)"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    return "a socket" if stat.S_ISSOCK(mode) else "not a regular file"
