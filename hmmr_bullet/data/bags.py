"""Demonstrations from ROS bags: ROS 1 ``.bag`` files and ROS 2 bags (a folder with
``metadata.yaml`` and ``.db3`` or ``.mcap`` files), read with the pure-Python ``rosbags``
library: no ROS install needed.

One topic per bag is read (:class:`BagTopic`):

* ``sensor_msgs/JointState``: the arm's joints are matched **by name** (any order; other
  joints, a gripper's, are ignored) and turned into end-effector positions by the forward
  kinematics the caller gives (``BagTopic.fk``: yourdfpy on the arm's URDF, in the arm's
  base frame, metres; :func:`hmmr_bullet.experiments.fit.arm_kinematics`).
* ``geometry_msgs/PoseStamped`` or ``geometry_msgs/TransformStamped``: the position is taken
  as it is; ``BagTopic.frame`` is checked against the header's ``frame_id`` when given, else
  ``BagTopic.base`` (the base frame of the arm the poses will run on) when the header names one.

Time is the header's stamp, or the bag's receive time for a message whose stamp is zero
(published unstamped); stamps must increase in the bag's order, and a bag holds at most
``limits.MAX_SAMPLES`` messages on the topic. One bag is one demonstration. With ``split_gap`` a long recording is
cut at every pause where the arm is still for at least that many seconds: each piece keeps
half of the pauses around it (the rest at both ends a demonstration normally has), and a piece
that never moves is dropped. Resampling and velocities are then those of every other file
(:mod:`hmmr_bullet.data.files`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import DataError
from ..filekind import other_kind
from ..interval import Interval
from ..limits import MAX_SAMPLES

JOINT_STATE = "sensor_msgs/msg/JointState"
POSE = "geometry_msgs/msg/PoseStamped"
TRANSFORM = "geometry_msgs/msg/TransformStamped"
MESSAGE_TYPES = (JOINT_STATE, POSE, TRANSFORM)
#: A step is "still" at most this share of the recording's top speed (split_gap, gaps in a pause).
STILL_SPEED = 0.02
#: m: an arm whose end effector moves less than this in a whole recording of joint states is not
#: the arm that was recorded (Baxter's left arm read from a bag of its right arm's teaching)
MIN_ARM_MOTION = 1e-3
#: s: the speed that decides is the motion over this long around a step, not the step's own: a
#: sensor's noise over one step of a 1 kHz recording (1 um in 1 ms) is a speed of its own
STILL_WINDOW = 0.1
#: a step inside a still window is still unless it alone moves at this share of the top speed:
#: across a turn at full speed a window's displacement nets out, but its steps do not
STILL_STEP_SPEED = 0.5
#: s: the pauses ``split_gap`` may ask for: one shorter than two windows cannot be told from a turn
MIN_SPLIT_GAP, MAX_SPLIT_GAP = 2 * STILL_WINDOW, 1000.0
SPLIT_GAP = Interval("float", MIN_SPLIT_GAP, MAX_SPLIT_GAP)  # s, a pause --split-gap cuts at


@dataclass(frozen=True)
class BagTopic:
    """What to read from each bag.

    Attributes
    ----------
    topic : str
        The topic, e.g. ``/joint_states`` or ``/ee_pose``.
    joints : tuple of str, optional
        The arm's joint names, in the order ``fk`` takes them (JointState topics).
    fk : callable, optional
        ``fk(q)``: joint angles ``(T, len(joints))`` (rad) -> end-effector positions ``(T, 3)`` (m).
    frame : str, optional
        The frame the poses must be in (their header's ``frame_id``), or None: not checked.
    base : str, optional
        The base frame of the arm the poses will run on (its URDF root), checked when ``frame``
        is None: a pose in another named frame would be run as if it were in this one.
    split_gap : float, optional
        Cut a recording at pauses of at least this many seconds (None: one bag, one demonstration).
    arm : str, optional
        The arm ``fk`` is of, as messages name it (e.g. "Baxter (left arm), link left_gripper").
    """

    topic: str
    joints: tuple[str, ...] | None = None
    fk: Callable[[np.ndarray], np.ndarray] | None = None
    frame: str | None = None
    split_gap: float | None = None
    arm: str | None = None
    base: str | None = None


def is_bag(path: Path) -> bool:
    """A ROS 1 bag file, or a ROS 2 bag folder."""
    return (path.is_file() and path.suffix.lower() == ".bag") or (path.is_dir() and (path / "metadata.yaml").is_file())


def check_complete(folder: Path) -> None:
    """A folder holding a ROS 2 bag's storage file (``.db3``, ``.mcap``) but not its
    ``metadata.yaml`` (a ``ros2 bag record`` that was killed) is one line, not a folder skipped."""
    try:
        if not folder.is_dir() or (folder / "metadata.yaml").is_file():
            return
        storage = next((f for f in sorted(folder.iterdir()) if f.suffix.lower() in (".db3", ".mcap")), None)
    except OSError:  # a folder that cannot be listed (lost+found) holds no bag
        return
    if storage is not None:
        raise DataError(f"{folder}: holds {storage.name} but no metadata.yaml: not a complete ROS 2 bag "
                        f"(`ros2 bag reindex {folder}` rebuilds it)")


def check_files(path: Path) -> None:
    """One line unless every file of the bag ``path`` (the ``.bag`` file, or a ROS 2 bag
    folder's metadata and storage files) is a regular file: a pipe would be read forever."""
    try:
        files = sorted(f for f in path.iterdir() if f.suffix.lower() in (".yaml", ".db3", ".mcap")) \
            if path.is_dir() else [path]
    except OSError as e:
        raise DataError(f"{path}: cannot list the bag's folder ({e.strerror or type(e).__name__})") from None
    for f in files:
        kind = other_kind(f)
        if kind:
            raise DataError(f"{f}: {kind}, not a file of a ROS bag")


def read_bag(path: Path, source: BagTopic) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """The demonstrations in one bag: ``(t (T,) s, x (T, 3), numbers (T,))`` each (one, or one
    per piece with ``split_gap``), ``numbers`` each sample's message on the topic, counted from
    0 among all of them, for messages. Every problem is one :class:`DataError` line naming the bag."""
    from rosbags.highlevel import AnyReader  # imported here: only fitting on bags pays for it
    from rosbags.typesys import Stores, get_typestore

    check_files(path)
    try:
        with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as reader:
            conns = [c for c in reader.connections if c.topic == source.topic]
            if not conns:
                known = ", ".join(sorted({c.topic for c in reader.connections})) or "none"
                raise DataError(f"{path}: no topic {source.topic} (topics: {known})")
            kinds = {c.msgtype for c in conns}
            if len(kinds) > 1 or next(iter(kinds)) not in MESSAGE_TYPES:
                raise DataError(f"{path}: {source.topic} carries {', '.join(sorted(kinds))}; expected one of "
                                f"{', '.join(t.replace('/msg/', '/') for t in MESSAGE_TYPES)}")
            kind = next(iter(kinds))
            if kind == JOINT_STATE and source.frame is not None:
                raise DataError(f"{path}: --frame checks the frame of poses (PoseStamped, TransformStamped); "
                                f"{source.topic} carries joint states, whose positions are in the frame of the "
                                f"arm's URDF root")
            stamps, values, numbers, n = [], [], [], -1  # numbers: each kept message's place on the topic
            for n, (conn, received, raw) in enumerate(reader.messages(connections=conns)):
                if len(values) >= MAX_SAMPLES:
                    raise DataError(f"{path}: more than {MAX_SAMPLES:,} messages on {source.topic}; at most that many "
                                    f"per demonstration (cut it with --split-gap, or record at a lower rate)")
                msg = reader.deserialize(raw, conn.msgtype)
                value = _value(path, msg, kind, source, n)
                if value is None:  # another publisher's joints (a gripper's) on the same topic
                    continue
                stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec  # ns, exact
                stamps.append(stamp if stamp > 0 else received)
                values.append(value)
                numbers.append(n)
    except DataError:
        raise
    except Exception as e:  # rosbags' own errors: a damaged or unknown file
        reason = " ".join(str(e).split())[:80]  # one line: a YAML parser's message spans several
        raise DataError(f"{path}: not a readable ROS bag ({type(e).__name__}: {reason})") from None
    if not values:
        raise DataError(f"{path}: no messages on {source.topic}" if n < 0 else
                        f"{path}: none of the {n + 1} messages on {source.topic} names a joint of "
                        f"{source.arm or 'the arm'} ({', '.join(source.joints or ())})")
    ns = np.asarray(stamps, dtype=np.int64)
    back = np.flatnonzero(np.diff(ns) <= 0)
    if back.size:  # in the order the bag holds them, as a controller received them
        i = int(back[0]) + 1
        raise DataError(f"{path}: message {numbers[i]} on {source.topic}: stamp {_seconds(ns[i])} s is not after "
                        f"{_seconds(ns[i - 1])} s (stamps must increase)")
    # seconds from the first message, from the exact nanoseconds: Unix time as a float64 keeps
    # only about 0.2 us
    t = (ns - ns[0]) * 1e-9
    if kind == JOINT_STATE:
        q = np.asarray(values, dtype=float)
        if not np.all(np.isfinite(q)):
            i, j = (int(k) for k in np.argwhere(~np.isfinite(q))[0])
            raise DataError(f"{path}: message {numbers[i]} on {source.topic}: joint {source.joints[j]} is {q[i, j]}")
        x = np.asarray(source.fk(q), dtype=float)
        moved = float(np.ptp(x, axis=0).max())
        if moved < MIN_ARM_MOTION:
            raise DataError(f"{path}: on {source.topic} the end effector of {source.arm or 'the arm'} moves "
                            f"{moved * 1e3:.2g} mm in all: is it the arm that was recorded? (give that one: "
                            f"--robot, with --arm right for Baxter's right arm, or --urdf and --ee-link)")
    else:
        x = np.asarray(values, dtype=float)
    m = np.asarray(numbers)
    if source.split_gap is None:
        return [(t, x, m)]
    return [(t[a:b + 1], x[a:b + 1], m[a:b + 1]) for a, b in _split(path, t, x, source.split_gap)]


def _seconds(ns: int) -> str:
    """A stamp in nanoseconds as seconds with all nine decimals."""
    return f"{int(ns) // 1_000_000_000}.{int(ns) % 1_000_000_000:09d}"


def _value(path: Path, msg, kind: str, source: BagTopic, n: int):
    """One message's joint angles (JointState, in ``source.joints`` order) or position (3,);
    None for joint states that name none of the arm's joints."""
    where = f"{path}: message {n} on {source.topic}"
    if kind == JOINT_STATE:
        if source.joints is None or source.fk is None:
            raise DataError(f"{path}: {source.topic} is a JointState topic: give the arm (--robot, or --urdf and "
                            f"--ee-link) so that joint angles become end-effector positions")
        names = list(msg.name)
        missing = [j for j in source.joints if j not in names]
        if len(missing) == len(source.joints):
            return None  # none of the arm's joints: skipped (a gripper publishing its own)
        if missing:
            raise DataError(f"{where}: no joint {missing[0]} (joints: {', '.join(names) or 'none'})")
        if len(msg.position) != len(names):
            raise DataError(f"{where}: {len(names)} joint names but {len(msg.position)} positions")
        return [float(msg.position[names.index(j)]) for j in source.joints]
    frame = msg.header.frame_id
    if source.frame is not None and frame.lstrip("/") != source.frame.lstrip("/"):  # ROS 1's tf wrote "/base"
        raise DataError(f"{where}: frame '{frame}', expected '{source.frame}' (--frame)")
    if source.frame is None and source.base is not None and frame and frame.lstrip("/") != source.base:
        # an empty frame_id claims nothing; a named other frame would run displaced on the arm
        raise DataError(f"{where}: frame '{frame}', not the base frame '{source.base}' of the arm the poses will "
                        f"run on ({source.arm}); give --frame {frame} if the two are the same")
    p = msg.pose.position if kind == POSE else msg.transform.translation
    return [float(p.x), float(p.y), float(p.z)]


def still_steps(t: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Which steps of a recording ``t`` (T,), ``x`` (T, D) are still, (T - 1,) bool: a speed at
    most :data:`STILL_SPEED` of the recording's top speed (its 99th percentile: one noisy step
    between two stamps a microsecond apart does not make every other step still). A step's speed
    is the displacement over :data:`STILL_WINDOW` s around it (at least the step itself), so
    that the noise of a still sensor, divided by a short step, does not count as motion; a
    window stops at a step longer than itself, which is judged alone. A step inside a still
    window is still too, unless it alone moves at :data:`STILL_STEP_SPEED` of the top speed: a
    pause keeps its full length, not its length less the window, and a turn is no pause."""
    T = len(t)
    if T < 2:
        return np.ones(0, bool)
    steps = np.diff(t)
    # a window never reaches across a step longer than itself (a gap in the stamps): such a
    # step is judged alone, by its own displacement, and the others within their own stretch
    long = steps > STILL_WINDOW
    first = np.flatnonzero(np.concatenate([[True], long]))  # the first sample of each stretch
    last = np.concatenate([first[1:] - 1, [T - 1]])
    stretch = np.cumsum(np.concatenate([[False], long]))[:-1]  # the stretch of each step's first sample
    a = np.maximum(np.searchsorted(t, t[:-1] - STILL_WINDOW / 2), first[stretch])
    b = np.minimum(np.searchsorted(t, t[1:] + STILL_WINDOW / 2, side="right") - 1, last[stretch])
    k = np.flatnonzero(long)
    a[k], b[k] = k, k + 1
    speed = np.linalg.norm(x[b] - x[a], axis=1) / np.maximum(t[b] - t[a], 1e-12)
    top = np.percentile(speed, 99)
    if top == 0:
        return np.ones(len(speed), bool)
    # the window of a step at a pause's edge reaches into the motion, so only steps half a window
    # inside the pause are still by their own window; the slow steps of every still window are still
    still = speed <= STILL_SPEED * top
    k = np.flatnonzero(still)
    cover = np.zeros(T, int)
    np.add.at(cover, a[k], 1)
    np.add.at(cover, b[k], -1)
    own = np.linalg.norm(np.diff(x, axis=0), axis=1) / np.maximum(steps, 1e-12)
    return still | ((np.cumsum(cover)[:-1] > 0) & (own <= STILL_STEP_SPEED * top))


def _split(path: Path, t: np.ndarray, x: np.ndarray, gap: float) -> list[tuple[int, int]]:
    """The pieces ``(first, last)`` (sample indices) cut at pauses of at least ``gap`` s (still:
    :func:`still_steps`), each piece keeping half of the pauses around it; pieces that never
    move dropped."""
    if len(t) < 3:
        return [(0, len(t) - 1)]
    still = np.concatenate([[True], still_steps(t, x)])
    cuts, i = [], 0
    while i < len(t):
        if not still[i]:
            i += 1
            continue
        j = i
        while j + 1 < len(t) and still[j + 1]:
            j += 1
        if 0 < i and j < len(t) - 1 and t[j] - t[i] >= gap:  # an inner pause long enough
            cuts.append((i + j) // 2)
        i = j + 1
    bounds = [0] + cuts + [len(t) - 1]
    # piece a..b moves if one of its steps does (still[k]: the step into sample k)
    pieces = [(a, b) for a, b in zip(bounds[:-1], bounds[1:]) if not still[a + 1:b + 1].all()]
    if not pieces:
        raise DataError(f"{path}: the arm never moves in this recording")
    return pieces
