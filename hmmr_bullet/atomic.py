"""Atomic file writes: a crash leaves the old file or the new one, never half of one.

Shared by every layer that writes (saved models in ``core``, results in ``output``).
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from .errors import cannot_write


#: the mode of every result file (a temporary file is made 0600; the result is read by others)
FILE_MODE = 0o644


def write_problem(path: str | Path) -> str | None:
    """Why :func:`atomic_write` would fail to write ``path``, or None: a folder at ``path``, a
    file standing where one of its folders must be, or a folder the process may not write into.
    Asked before the work whose result it is (a fit, an arm's run), not after it."""
    path = Path(path)
    if path.is_dir():
        return f"{path.name} is a folder"
    effective = os.access in os.supports_effective_ids  # the permissions the process writes with
    for folder in path.parents:  # the nearest that exists: atomic_write makes the rest
        if folder.is_symlink() and not folder.exists():
            return f"{folder} is a broken link, not a folder"
        if folder.exists():
            if not folder.is_dir():
                return f"{folder} is a file, not a folder"
            if not os.access(folder, os.W_OK | os.X_OK, effective_ids=effective):
                return f"no permission to write into {folder}"
            return None
    return None


def atomic_write(path: str | Path, data: str | bytes) -> Path:
    """Write ``data`` to ``path`` through a temporary file and ``os.replace``: a crash
    leaves either the old file or the new one, never half of one."""
    path = Path(path)
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        if path.is_dir():
            raise IsADirectoryError(21, "is a directory")
        # the temporary name keeps within a file name's 255 bytes whatever the target's length
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name[:40]}.", suffix=".tmp")
        with os.fdopen(fd, "wb") as f:
            f.write(data.encode("utf-8") if isinstance(data, str) else data)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, FILE_MODE)
        os.replace(tmp, path)
    except BaseException as e:
        if tmp is not None:
            Path(tmp).unlink(missing_ok=True)
        if isinstance(e, OSError):  # a directory in the way, no permission, disk full: one line
            raise cannot_write(path, e) from None
        raise
    return path
