"""Kinesthetic teaching in the simulator: the arm made compliant, moved by a hand, recorded as
``fit`` reads it.

The compliant arm (:class:`CompliantArm`) is the impedance mode of
:mod:`hmmr_bullet.robot.execution` with no translational or posture spring: its torques hold
it against gravity and Coriolis forces (inverse dynamics) and damp it lightly (Cartesian and
joint dampers), while a rotational spring keeps the gripper pointing down, as a hand holding
the tool keeps it. A force on the end effector moves it, and where the force stops it floats.

Two hands move it, through one loop (:meth:`CompliantArm.advance`: one recording sample of
physics steps), one :class:`Recorder` and one writer (:func:`write_recording`):

* :func:`guided_recording` (headless, for CI and scripted studies): a spring-damper between
  the end effector and a Cartesian guide (:func:`read_guide`, a CSV of ``t, x, y, z`` in
  metres, the arm's base frame) pulls the arm along it, as a hand would;
* :func:`run_gui`: a person in the PyBullet window drags the end effector with the mouse
  (PyBullet's own mouse picking); keys (:class:`TeachSession`): space starts and stops a
  recording, digits 1-9 choose the type folder, q quits.

Each recording is written as ``OUT/<type>/recN``: a ROS 2 bag (mcap) of ``/joint_states``
(``sensor_msgs/JointState``, the arm's joints by name, header stamps) and, inside the bag's
folder, ``ee_path.csv`` (``t, x, y, z``, the end effector by PyBullet's forward kinematics),
so that ``hmmr-bullet fit --demos OUT --topic /joint_states --robot NAME`` reads one bag per
demonstration and type folders for the types, and the CSV can guide a headless replay.
"""

from __future__ import annotations

import csv
import math
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Callable

import numpy as np

from ..bagio import BagWriter
from ..errors import DataError, RobotError
from ..csvfile import read_rows
from ..limits import EXPORT_RATE_HZ, MAX_COORD, MAX_NAME_LENGTH, MAX_ROBOT_STEPS, MAX_SAMPLES, MIN_SAMPLES, RATE_HZ
from .bullet import p
from .execution import ImpedanceLaw

#: Hz, the rate of the recorded /joint_states (the rate of the exports, too)
RATE = EXPORT_RATE_HZ
#: Hz, the least physics rate (the impedance law's springs are stable at 240 Hz on every arm)
MIN_PHYSICS_RATE = 240.0
#: m: a guide point the arm's IK misses by more than this is out of reach
REACH_TOL = 1e-3
#: m: how closely the hand's spring keeps a recording on its guide, up to about 0.5 m/s
FOLLOW_TOL = 5e-3
#: s: the first stamp of a recording (0 reads as "unstamped" to a bag reader)
START = 1.0
TOPIC = "/joint_states"
CSV_NAME = "ee_path.csv"
GUIDE_COLUMNS = ("t", "x", "y", "z")


@dataclass(frozen=True)
class HandGains:
    """The guiding hand: a spring and a damper between the end effector and the guide.

    Attributes
    ----------
    stiffness : float
        N/m, towards the guide's point at the current time.
    damping : float
        N s/m, on the end effector's velocity relative to the guide's.

    The arm's own dampers lag it behind a moving guide by ``arm damping * speed / stiffness``
    and its inertia by ``mass * acceleration / stiffness``: the defaults keep both within a
    few millimetres at a hand's speeds (tenths of a metre per second) on the shipped arms,
    and are explicit-step stable at 240 Hz on their tool points (3 to 12 kg).
    """

    stiffness: float = 4000.0
    damping: float = 150.0


@dataclass(frozen=True)
class CompliantGains:
    """The compliant arm's dampers (no translational or posture spring).

    Attributes
    ----------
    damping : float
        N s/m, Cartesian damper at the tool point (light: a hand feels little drag).
    null_damping : float
        N m s/rad per joint in the Jacobian's null space (the redundant elbow settles).
    """

    damping: float = 10.0
    null_damping: float = 0.5


@dataclass(frozen=True)
class Guide:
    """A Cartesian path a hand follows: ``t`` (T,) s strictly increasing, ``x`` (T, 3) m in the
    arm's base frame; ``source`` names it in messages, and ``rows`` gives each sample's line in
    its file (empty: sample ``k`` is row ``k + 2``, below a header)."""

    t: np.ndarray
    x: np.ndarray
    source: str = "guide"
    rows: tuple[int, ...] = ()

    def row(self, k: int) -> int:
        """The file line of sample ``k``, for messages."""
        return self.rows[k] if self.rows else k + 2

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """The guide's point (m) and velocity (m/s) at ``t`` s from its start, linear between its
        samples, held at its ends."""
        tt = self.t[0] + t
        k = int(np.clip(np.searchsorted(self.t, tt, side="right") - 1, 0, len(self.t) - 2))
        t0, t1 = self.t[k], self.t[k + 1]
        s = min(max((tt - t0) / (t1 - t0), 0.0), 1.0)
        moving = self.t[0] <= tt <= self.t[-1]
        v = (self.x[k + 1] - self.x[k]) / (t1 - t0) if moving else np.zeros(3)
        return self.x[k] + s * (self.x[k + 1] - self.x[k]), v

    @property
    def duration(self) -> float:
        """s, from the first sample to the last."""
        return float(self.t[-1] - self.t[0])


@dataclass
class Recording:
    """One recording: ``t`` (T,) s from its start, ``q``/``qd`` (T, dof) rad and rad/s of the arm's
    joints ``joints``, ``ee`` (T, 3) m the end effector (base frame)."""

    joints: tuple[str, ...]
    t: list = field(default_factory=list)
    q: list = field(default_factory=list)
    qd: list = field(default_factory=list)
    ee: list = field(default_factory=list)

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``t``, ``q``, ``qd``, ``ee`` as arrays."""
        dof = len(self.joints)
        return (np.asarray(self.t, float), np.asarray(self.q, float).reshape(-1, dof),
                np.asarray(self.qd, float).reshape(-1, dof), np.asarray(self.ee, float).reshape(-1, 3))

    def __len__(self) -> int:
        return len(self.t)


# ---------------------------------------------------------------------------- guides
def read_guide(path: str | Path) -> Guide:
    """A guide CSV: a header ``t,x,y,z`` (any order, nothing else), then one row of numbers per
    sample; ``t`` strictly increasing (s), positions in metres. Every problem: a one-line
    :class:`~hmmr_bullet.errors.DataError` naming the file and the row (the header is row 1)."""
    path = Path(path)
    if not path.is_file():
        raise DataError(f"{path}: no such guide file")
    lines = read_rows(path, "a guide CSV")
    if not lines:
        raise DataError(f"{path}: empty; expected a header t,x,y,z and rows of numbers")
    (head_row, names), samples = lines[0], lines[1:]
    if sorted(names) != sorted(GUIDE_COLUMNS):
        raise DataError(f"{path}: row {head_row}: columns {','.join(names)}; a guide has exactly t,x,y,z (s, m)")
    if len(samples) > MAX_SAMPLES:
        raise DataError(f"{path}: more than {MAX_SAMPLES:,} rows")
    order = [names.index(c) for c in GUIDE_COLUMNS]
    data = np.empty((len(samples), 4))
    for i, (row, cells) in enumerate(samples):
        if len(cells) != len(names):
            raise DataError(f"{path}: row {row} has {len(cells)} cells, expected {len(names)}")
        try:
            data[i] = [float(cells[j]) for j in order]
        except ValueError:
            raise DataError(f"{path}: row {row}: {','.join(cells)} is not 4 numbers") from None
        if not (np.all(np.isfinite(data[i])) and np.all(np.abs(data[i]) <= MAX_COORD)):
            raise DataError(f"{path}: row {row}: {data[i].tolist()} is not finite (or beyond {MAX_COORD:g})")
    if len(data) < 2:
        raise DataError(f"{path}: {len(data)} sample(s); a guide needs at least 2")
    back = np.flatnonzero(np.diff(data[:, 0]) <= 0)
    if back.size:
        i = int(back[0]) + 1
        raise DataError(f"{path}: row {samples[i][0]}: t = {data[i, 0]:g} s is not after {data[i - 1, 0]:g} s "
                        f"(t must increase)")
    return Guide(data[:, 0].copy(), data[:, 1:].copy(), str(path), tuple(row for row, _ in samples))


def type_name(name: str, flag: str = "--type") -> str:
    """A type folder's name: a plain folder name (no path separator, not hidden), or a
    one-line DataError."""
    name = str(name).strip()
    if not name or name.startswith(".") or "/" in name or "\\" in name or len(name) > MAX_NAME_LENGTH:
        raise DataError(f"{flag}: {name!r} is not a type folder name (a plain name, e.g. left)")
    return name


def guide_files(paths, kind: str | None = None) -> list[tuple[Path, str]]:
    """The guides of ``--guide`` arguments with their types: a CSV file (type ``kind``, default
    ``type1``), or a folder with one sub-folder of CSVs per type (named for it; ``kind`` not
    allowed). A path that is neither: a one-line DataError."""
    found = []
    for path in map(Path, paths):
        if path.is_dir():
            if kind is not None:
                raise DataError(f"{path}: a folder of type folders names its types; --type goes with a guide file")
            folders = sorted(d for d in path.iterdir() if d.is_dir() and not d.name.startswith("."))
            pairs = [(f, d.name) for d in folders for f in sorted(d.glob("*.csv")) if not f.name.startswith(".")]
            if not pairs:
                raise DataError(f"{path}: no type folders of guide CSVs (<type>/*.csv) in this folder")
            found += pairs
        elif path.is_file():
            found.append((path, type_name(kind if kind is not None else "type1")))
        else:
            raise DataError(f"{path}: no such guide file or folder")
    return found


def check_reach(arm, guide: Guide) -> np.ndarray:
    """The IK answers (T, dof) of the guide's points, warm-started along it (the arm put back);
    a point the arm cannot reach with the gripper down: a one-line DataError naming its row."""
    q_saved, qd_saved = arm.arm_state()
    try:
        q, r = arm.ik_with_restart(guide.x[0], q_saved)
        answers = [q]
        for k in range(len(guide.t)):
            if k:
                q, r = arm.solve(guide.x[k], q)
                answers.append(q)
            if r > REACH_TOL:
                point = ", ".join(f"{v:.3f}" for v in guide.x[k])
                raise DataError(f"{guide.source}: row {guide.row(k)}: ({point}) m is out of the "
                                f"{arm.robot.title}'s reach (IK misses it by {r * 1000:.1f} mm)")
    finally:
        arm.set_arm(q_saved, qd_saved)
    return np.array(answers)


# ---------------------------------------------------------------------------- the arm
class CompliantArm:
    """An open arm made compliant for teaching (module docstring), stepped one recording
    sample at a time.

    Parameters
    ----------
    arm : Arm
        An open physics arm (not kinematic) whose ``sim_rate`` is a whole multiple of ``rate``.
    rate : float
        Hz of the samples (:meth:`advance` runs ``sim_rate / rate`` physics steps).
    gains : CompliantGains

    Use as a context: the motors are released on entry and hold the arm where it is on exit.
    """

    def __init__(self, arm, rate: float = RATE, gains: CompliantGains = CompliantGains()) -> None:
        if arm.kinematic:
            raise RobotError("teaching needs physics: this arm is kinematic")
        n = arm.sim_rate / rate
        if abs(n - round(n)) > 1e-9 or round(n) < 1:
            raise RobotError(f"rate: {rate:g} Hz does not divide the physics rate {arm.sim_rate:g} Hz")
        self.arm, self.rate, self.steps = arm, float(rate), int(round(n))
        imp = replace(arm.impedance, stiffness=0.0, damping=gains.damping, null_stiffness=0.0,
                      null_damping=gains.null_damping)
        saved, arm.impedance = arm.impedance, imp
        try:
            self.law = ImpedanceLaw(arm)
        finally:
            arm.impedance = saved
        self.time = 0.0  # s of physics since entry
        self._x = None  # m, the tool point at the previous step the hand acted on
        self._zero = np.zeros(3)
        self._qd_zero = np.zeros(arm.dof)

    def __enter__(self) -> "CompliantArm":
        self.arm.release_motors()
        self.arm.hold_other_joints()
        return self

    def __exit__(self, *exc) -> None:
        arm = self.arm
        arm.restore_motors()
        q = arm.arm_state()[0]
        p.setJointMotorControlArray(arm.body_id, arm.arm_joint_indices, p.POSITION_CONTROL, targetPositions=q.tolist(),
                                    targetVelocities=[0.0] * arm.dof, positionGains=[arm.position_gain] * arm.dof,
                                    velocityGains=[arm.velocity_gain] * arm.dof, forces=arm.max_force,
                                    physicsClientId=arm.client_id)

    def advance(self, hand: Callable[[float, np.ndarray, np.ndarray], np.ndarray] | None = None) -> None:
        """One sample period of physics: at each step the compliant torques, and the hand's force
        ``hand(t, x, v)`` (N, base frame; t s since entry, x m and v m/s the tool point) if any."""
        arm, h = self.arm, 1.0 / self.arm.sim_rate
        for _ in range(self.steps):
            q = arm.arm_state()[0]
            # zero springs: the targets only set the dampers' reference, at rest
            arm.apply_torques(self.law.torques(arm, self._zero, self._zero, self._zero, q, self._qd_zero))
            if hand is not None:
                x = arm.ee_position()
                # the tool point's velocity over the last step (the arm's, not the hand's, measure)
                v = (x - self._x) / h if self._x is not None else self._zero
                self._x = x
                arm.push_ee(hand(self.time, x, v))
            p.stepSimulation(physicsClientId=arm.client_id)
            self.time += h


class Recorder:
    """Samples of the arm while recording (:meth:`sample` after each :meth:`CompliantArm.advance`)."""

    def __init__(self, arm) -> None:
        self.arm = arm
        self.current: Recording | None = None
        self._t0 = 0.0

    @property
    def on(self) -> bool:
        """A recording is running."""
        return self.current is not None

    def start(self, t: float) -> None:
        """Start a recording at ``t`` s of physics time."""
        self.current, self._t0 = Recording(tuple(self.arm.joint_names)), t

    def sample(self, t: float) -> None:
        """Record the arm's joints and end effector at ``t`` s (nothing when not recording)."""
        if self.current is None:
            return
        if len(self.current) >= MAX_SAMPLES:
            raise DataError(f"a recording holds at most {MAX_SAMPLES:,} samples: stop it (space)")
        q, qd = self.arm.arm_state()
        self.current.t.append(t - self._t0)
        self.current.q.append(q)
        self.current.qd.append(qd)
        self.current.ee.append(self.arm.ee_position())

    def stop(self) -> Recording | None:
        """End the recording; returns it (None if none was running)."""
        rec, self.current = self.current, None
        return rec


# ---------------------------------------------------------------------------- guided teaching
def physics_rate(rate: float) -> float:
    """The physics rate for samples at ``rate`` Hz: its least multiple of at least
    :data:`MIN_PHYSICS_RATE` (``rate`` in ``limits.RATE_HZ``)."""
    if not RATE_HZ.accepts(rate):
        raise RobotError(f"rate: expected {RATE_HZ.describe()} Hz, got {rate!r}")
    return rate * max(1, math.ceil(MIN_PHYSICS_RATE / rate - 1e-9))


def check_guide(arm, guide: Guide) -> np.ndarray:
    """:func:`check_reach`, and a run that the arm can simulate (at most ``MAX_ROBOT_STEPS``
    physics steps): the guide's joint path, or one line naming the guide."""
    if guide.duration * arm.sim_rate > MAX_ROBOT_STEPS:
        raise DataError(f"{guide.source}: {guide.duration:g} s at {arm.sim_rate:g} Hz is more than "
                        f"{MAX_ROBOT_STEPS:,} physics steps")
    return check_reach(arm, guide)


def guided_recording(arm, guide: Guide, rate: float = RATE, hand: HandGains = HandGains(),
                     gains: CompliantGains = CompliantGains(), q_path: np.ndarray | None = None) -> Recording:
    """Move the compliant arm along ``guide`` with a hand's spring-damper force, and record it.

    Parameters
    ----------
    arm : Arm
        An open physics arm whose ``sim_rate`` is a whole multiple of ``rate``
        (:func:`physics_rate`).
    guide : Guide
        The path, in the arm's base frame.
    rate : float
        Hz of the recorded samples.
    hand : HandGains
    gains : CompliantGains
    q_path : ndarray, optional
        The guide's joint path as :func:`check_guide` gave it (None: checked here).

    Returns
    -------
    Recording
        From the guide's start (the arm put there at rest) to its end, one sample every
        ``1 / rate`` s.
    """
    n = int(math.floor(guide.duration * rate + 1e-9)) + 1
    if n < MIN_SAMPLES:  # a recording fit could not read (it would blame the arm for not moving)
        raise RobotError(f"{guide.source}: {guide.duration:.3g} s at {rate:g} Hz is {n} sample{'s' * (n != 1)}; a "
                         f"demonstration needs at least {MIN_SAMPLES} (a higher --rate, or a slower guide)")
    q_path = check_guide(arm, guide) if q_path is None else q_path
    arm.set_arm(q_path[0])
    recorder = Recorder(arm)

    def force(t, x, v):
        target, speed = guide.at(t)
        return hand.stiffness * (target - x) + hand.damping * (speed - v)

    with CompliantArm(arm, rate, gains) as compliant:
        recorder.start(compliant.time)
        for k in range(n):
            recorder.sample(compliant.time)
            if k < n - 1:
                compliant.advance(force)
    return recorder.stop()


def guide_error(recording: Recording, guide: Guide) -> np.ndarray:
    """(T,) m, the recorded end effector's distance from the guide's point at each sample."""
    t, _, _, ee = recording.arrays()
    return np.linalg.norm(ee - np.array([guide.at(float(s))[0] for s in t]), axis=1)


# ---------------------------------------------------------------------------- writing
def next_recording(out: Path, kind: str) -> Path:
    """``out/<kind>/recN``, N one more than the largest there (rec1 in a new folder)."""
    folder = Path(out) / kind
    taken = [int(f.name[3:]) for f in folder.glob("rec*") if f.name[3:].isdigit()] if folder.is_dir() else []
    return folder / f"rec{max(taken, default=0) + 1}"


def write_recording(rec: Recording, path: Path) -> Path:
    """Write ``rec`` as a ROS 2 bag folder (mcap) of ``/joint_states`` at ``path``, with
    ``ee_path.csv`` inside it, atomically (written beside it, then moved into place; an
    existing ``path`` is an error). Returns ``path``."""
    t, q, qd, ee = rec.arrays()
    with BagWriter(path) as bag:  # an existing path is an error: recordings are never overwritten
        conn = bag.topic(TOPIC, "sensor_msgs/msg/JointState")
        for k in range(len(t)):
            bag.put(conn, START + t[k], bag.types["sensor_msgs/msg/JointState"](
                header=bag.header(START + t[k]), name=list(rec.joints), position=q[k], velocity=qd[k],
                effort=np.array([], dtype=float)))
        with open(bag.folder / CSV_NAME, "w", newline="") as fh:
            out = csv.writer(fh)
            out.writerow(GUIDE_COLUMNS)
            out.writerows([f"{t[k]:.6f}", *(repr(float(v)) for v in ee[k])] for k in range(len(t)))
    return Path(path)


# ---------------------------------------------------------------------------- interactive teaching
class TeachSession:
    """The GUI's keys and what they do, apart from the window (so that they run headless).

    Parameters
    ----------
    compliant : CompliantArm
    out : Path
        The folder of type folders.
    types : tuple of str
        The type folders keys 1..9 choose (at most 9).
    say : callable
        Prints a line for the person (what is recorded where).
    """

    def __init__(self, compliant: CompliantArm, out: Path, types: tuple[str, ...], say: Callable[[str], None] = print):
        if not 1 <= len(types) <= 9:
            raise DataError(f"--types: 1 to 9 names (keys 1-9), got {len(types)}")
        self.compliant, self.out, self.types, self.say = compliant, Path(out), tuple(types), say
        self.recorder = Recorder(compliant.arm)
        self.kind = self.types[0]
        self.written: list[Path] = []
        self.running = True

    def press(self, key: str) -> None:
        """Space: start, or stop and write, a recording; '1'..'9': the type of the next one; 'q':
        quit (a running recording is written first)."""
        if key == " ":
            if self.recorder.on:
                self._write()
            else:
                self.recorder.start(self.compliant.time)
                self.say(f"recording {self.kind} (space stops it)")
        elif key.isdigit() and key != "0":
            i = int(key) - 1
            if i < len(self.types):
                self.kind = self.types[i]
                self.say(f"type {self.kind}: the next recording goes to {self.out / self.kind}")
        elif key == "q":
            if self.recorder.on:
                self._write()
            self.running = False

    def tick(self) -> None:
        """One sample: physics (the mouse's force comes from PyBullet), then the recorder."""
        self.compliant.advance()
        self.recorder.sample(self.compliant.time)

    def _write(self) -> None:
        rec = self.recorder.stop()
        if rec is None or len(rec) < MIN_SAMPLES:  # fit would refuse it
            self.say(f"recording too short ({0 if rec is None else len(rec)} samples; a demonstration needs at least "
                     f"{MIN_SAMPLES}): nothing written")
            return
        path = write_recording(rec, next_recording(self.out, self.kind))
        self.written.append(path)
        self.say(f"wrote {path} ({len(rec)} samples, {rec.t[-1]:.1f} s)")


_KEYS = {ord(" "): " ", ord("q"): "q", **{ord(str(d)): str(d) for d in range(1, 10)}}


def run_gui(arm, out: Path, types: tuple[str, ...], rate: float = RATE, say: Callable[[str], None] = print,
            gains: CompliantGains = CompliantGains()) -> list[Path]:
    """Teach in the PyBullet window until 'q' (or the window is closed): :class:`TeachSession`
    paced at wall-clock speed. Returns the recordings written."""
    c = arm.client_id
    p.configureDebugVisualizer(p.COV_ENABLE_KEYBOARD_SHORTCUTS, 0, physicsClientId=c)  # 'q', digits are ours
    with CompliantArm(arm, rate, gains) as compliant:
        session = TeachSession(compliant, out, types, say)
        say(f"drag the end effector with the mouse (ctrl-drag turns the camera); space: start/stop a recording, "
            f"1-{len(types)}: type ({', '.join(types)}), q: quit; recording {session.kind} into {out}")
        t0 = time.perf_counter()
        while session.running:
            try:
                events = p.getKeyboardEvents(physicsClientId=c)
            except p.error:  # the window was closed
                break
            for code, state in events.items():
                if state & p.KEY_WAS_TRIGGERED and code in _KEYS:
                    session.press(_KEYS[code])
            session.tick()
            time.sleep(max(0.0, t0 + compliant.time - time.perf_counter()))
        if session.recorder.on:
            session.press("q")
    return session.written
