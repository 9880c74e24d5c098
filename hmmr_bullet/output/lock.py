"""An advisory lock on an output folder: two runs never write into the same folder at once.

A run holds ``<folder>/.hmmr-bullet.lock`` with ``fcntl.flock`` while it works; the file holds
its pid. A second run that asks for the same folder is refused at once with one line naming
the folder and that pid. An entry replaced as a whole (``sim --bag DIR``, a bag folder that
holds nothing else) is locked by a file beside it, ``.DIR.hmmr-bullet.lock``. The kernel
releases a lock when its holder dies, even by SIGKILL, so a killed run never leaves a folder
locked; the file it leaves behind is taken over.

Only the process that took a lock holds it: a forked worker closes its copy at once (a
worker outliving a killed parent for a moment must not keep the folder locked).
"""

from __future__ import annotations

import errno
import fcntl
import os
import time
from pathlib import Path

from ..errors import OutputError, cannot_write
from ..filekind import other_kind

LOCK_NAME = ".hmmr-bullet.lock"

# a run that has just taken the lock writes its pid a moment later: how long to wait for it
_PID_WAIT_S = 1.0

_held_fds: set[int] = set()  # the lock files this process holds (closed in a forked child)


def _close_in_child() -> None:
    for fd in _held_fds:
        try:
            os.close(fd)
        except OSError:
            pass
    _held_fds.clear()


os.register_at_fork(after_in_child=_close_in_child)


def _other_pid(fd: int) -> str:
    """The pid written in a lock file another process holds (``"unknown"`` if it wrote none)."""
    end = time.monotonic() + _PID_WAIT_S
    while True:
        text = os.pread(fd, 64, 0).decode("ascii", "replace").strip()
        if text or time.monotonic() > end:
            return text if text.isdigit() else "unknown"
        time.sleep(0.02)


class OutputLocks:
    """The output folders one command holds, released together when it ends.

    Use as a context manager (the CLI holds one for each command): :meth:`hold` takes a
    folder's lock for the rest of the block. Leaving the block removes the lock files and
    the folders :meth:`hold` created that are still empty (a run refused on bad input leaves
    nothing behind).
    """

    def __init__(self) -> None:
        self._fds: dict[Path, int] = {}  # lock file (resolved) -> its descriptor
        self._created: list[Path] = []

    def hold(self, folder: str | Path) -> Path:
        """Lock ``folder`` (created if needed) until the block ends; returns it.

        Parameters
        ----------
        folder : str or Path
            The output folder. Holding one already held does nothing.

        Returns
        -------
        Path
            ``folder``.

        Raises
        ------
        OutputError
            Another process holds it (naming the folder and its pid), or the folder cannot be
            created or written.
        """
        folder = Path(folder)
        self._lock(folder, folder / LOCK_NAME, "writing into this folder", "--out")
        return folder

    def hold_entry(self, path: str | Path, flag: str) -> Path:
        """Lock the one entry ``path`` that a run replaces as a whole (a bag folder, which
        must hold nothing but the bag), by a lock file beside it,
        ``.<name>.hmmr-bullet.lock``; its parent is created if needed. As :meth:`hold`, named
        ``flag`` in the error (``--bag``)."""
        path = Path(path)
        self._lock(path, path.parent / f".{path.name}{LOCK_NAME}", "writing it", flag)
        return path

    def _lock(self, name: Path, path: Path, doing: str, flag: str) -> None:
        """Take the lock file ``path`` (its folder created if needed) of the output ``name``,
        for :meth:`hold` and :meth:`hold_entry`; ``doing`` and ``flag`` word the error."""
        # the entry itself, not a folder of its path (a loop of links at --out has its own message)
        kind = other_kind(path) if os.path.lexists(path) else None
        if kind:  # a folder, a pipe or a dead link where the lock file goes (a pipe cannot be locked)
            raise OutputError(f"{path}: {kind}, where hmmr-bullet keeps the lock of {name}; remove it")
        try:
            self._make(path.parent)
            key = path.resolve()
            if key in self._fds:
                return
            while True:
                fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
                try:
                    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                except BlockingIOError:
                    pid = _other_pid(fd)
                    os.close(fd)
                    raise OutputError(f"{name}: another hmmr-bullet run (pid {pid}) is {doing}; wait for it to "
                                      f"end, or give another {flag}") from None
                except BaseException:
                    os.close(fd)
                    raise
                # the run before removed the file when it ended, after it was opened here: a
                # lock on that file would lock nothing; open the one now at the path again
                if _same_file(fd, path):
                    break
                os.close(fd)
            os.ftruncate(fd, 0)
            os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        except (OSError, RuntimeError) as e:  # RuntimeError: Path.resolve on a loop of links before 3.13
            self._remove_created()
            if isinstance(e, RuntimeError) or e.errno == errno.ELOOP:
                raise OutputError(f"{name}: a loop of symbolic links; give another {flag}") from None
            raise cannot_write(name, e) from None
        self._fds[key] = fd
        _held_fds.add(fd)

    def _make(self, folder: Path) -> None:
        """Create ``folder`` and its missing parents, remembering which were created here."""
        missing = []
        p = folder
        while not p.exists() and p != p.parent:
            missing.append(p)
            p = p.parent
        for p in reversed(missing):
            try:
                p.mkdir()
            except FileExistsError:
                continue
            self._created.append(p)

    def _remove_created(self) -> None:
        for p in reversed(self._created):  # the deepest first
            try:
                p.rmdir()
            except OSError:  # not empty (the run wrote into it), or gone
                pass
        self._created.clear()

    def release(self) -> None:
        """Release every lock held (removing the lock files), and remove the folders created
        here that are still empty. Calling it again does nothing."""
        for key, fd in self._fds.items():
            try:
                if _same_file(fd, key):  # removed while locked: no other run holds it
                    os.unlink(key)
            except OSError:
                pass
            _held_fds.discard(fd)
            os.close(fd)
        self._fds.clear()
        self._remove_created()

    def __enter__(self) -> "OutputLocks":
        return self

    def __exit__(self, *exc) -> None:
        self.release()


def _same_file(fd: int, path: Path) -> bool:
    """True if ``path`` is the file open as ``fd``."""
    try:
        st = os.stat(path)
    except FileNotFoundError:
        return False
    own = os.fstat(fd)
    return (st.st_dev, st.st_ino) == (own.st_dev, own.st_ino)
