"""Writing a ROS 2 bag (mcap) atomically, with rosbags: shared by the layers that write bags
(``sim --bag`` in :mod:`hmmr_bullet.output.bag`, ``teach`` in :mod:`hmmr_bullet.robot.teach`).

The bag is written beside its path under a temporary name and moved into place when it is
complete: a crash leaves no half bag, only the temporary folder's remains, which are removed.
"""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

from .errors import OutputError, cannot_write


def stamp(t: float) -> tuple[int, int]:
    """Seconds as ROS ``(sec, nanosec)``, nanosec in [0, 1e9)."""
    sec, nsec = divmod(int(round(t * 1e9)), 1_000_000_000)
    return int(sec), int(nsec)


#: what a ROS 2 bag folder holds: its metadata and its storage files (mcap or sqlite3, and
#: their compressed or write-ahead companions)
_BAG_SUFFIXES = (".yaml", ".mcap", ".db3", ".db3-shm", ".db3-wal", ".zstd")


def replaces_a_bag(path: str | Path) -> bool:
    """Whether writing a bag at ``path`` replaces one (False: nothing is there). Anything else
    at ``path`` (a file, a folder holding other files) is an :class:`OutputError`: only a bag
    is replaced, as a whole."""
    p = Path(path)
    try:
        if not (p.exists() or p.is_symlink()):
            return False
        bag = p.is_dir() and not p.is_symlink() and (p / "metadata.yaml").is_file() and all(
            f.is_file() and f.name.endswith(_BAG_SUFFIXES) for f in p.iterdir())
    except OSError as e:
        raise OutputError(f"{p}: cannot read ({e.strerror or e})") from None
    if not bag:
        raise OutputError(f"{p}: exists and is not a ROS 2 bag folder: give a new folder (only a bag there is "
                          f"replaced)")
    return True


class BagWriter:
    """A ROS 2 bag folder (mcap) at ``path``, written as a context manager.

    Parameters
    ----------
    path : path
        The bag folder.
    replace : bool
        Replace a bag already at ``path`` (False: that is an :class:`OutputError`); anything
        else there is an :class:`OutputError` either way (:func:`replaces_a_bag`).

    Attributes
    ----------
    types : mapping
        rosbags' ROS 2 message classes by name (``types["sensor_msgs/msg/JointState"]``).
    folder : Path
        The bag's folder while it is written: files put there move into place with it.
    """

    def __init__(self, path: str | Path, *, replace: bool = False):
        from rosbags.typesys import Stores, get_typestore  # imported here: only a run that writes a bag pays for it

        self.path = Path(path)
        if self.path.exists() and not replace:
            raise OutputError(f"{self.path}: already exists")
        replaces_a_bag(self.path)
        self._store = get_typestore(Stores.ROS2_HUMBLE)
        self.types = self._store.types

    def __enter__(self) -> "BagWriter":
        from rosbags.rosbag2 import StoragePlugin, Writer  # as in __init__

        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._tmp = Path(tempfile.mkdtemp(dir=self.path.parent, prefix=f".{self.path.name}."))
        except OSError as e:
            raise cannot_write(self.path, e) from None
        self.folder = self._tmp / self.path.name
        # metadata version 8: Humble's rosbag2 fails to parse version 9's QoS profiles (a list
        # of names where it reads a string), and the distributions after it read version 8
        self._writer = Writer(self.folder, version=8, storage_plugin=StoragePlugin.MCAP)
        self._writer.open()
        return self

    def topic(self, name: str, msgtype: str):
        """A connection for the topic ``name`` of ``msgtype`` (e.g. ``sensor_msgs/msg/JointState``)."""
        return self._writer.add_connection(name, msgtype, typestore=self._store)

    def put(self, connection, t: float, msg) -> None:
        """Write ``msg`` on ``connection``, received at ``t`` seconds."""
        sec, nsec = stamp(t)
        self._writer.write(connection, sec * 1_000_000_000 + nsec,
                           self._store.serialize_cdr(msg, connection.msgtype))

    def header(self, t: float, frame: str = ""):
        """A ``std_msgs/Header`` stamped ``t`` seconds in ``frame``."""
        sec, nsec = stamp(t)
        return self.types["std_msgs/msg/Header"](stamp=self.types["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec),
                                                 frame_id=frame)

    def duration(self, t: float):
        """A ``builtin_interfaces/Duration`` of ``t`` seconds."""
        sec, nsec = stamp(t)
        return self.types["builtin_interfaces/msg/Duration"](sec=sec, nanosec=nsec)

    def __exit__(self, kind, error, *exc) -> None:
        try:
            self._writer.close()
            if kind is None:
                if self.path.exists():
                    self.path.rename(self._tmp / ".old")  # removed with the temporary folder
                self.folder.rename(self.path)
        except OSError as e:
            if kind is None:
                raise cannot_write(self.path, e) from None
        finally:
            shutil.rmtree(self._tmp, ignore_errors=True)
        if isinstance(error, OSError):  # a file written into the bag's folder failed: one line
            raise cannot_write(self.path, error) from None
