"""A simulated Baxter arm in PyBullet: forward/inverse kinematics and path execution.

This is the only module of the package that imports :mod:`pybullet` (the math core does not);
only the CLI imports it. Everything is headless (``p.DIRECT``) and deterministic by default.

Units: metres, radians, seconds. Cartesian positions are in the frame of the URDF root link
``base``, which sits at the world origin (so base frame == world frame). The end effector is the
URDF link ``{arm}_gripper`` (the point between the gripper fingers).

Example::

    with Baxter("left", kinematic=True) as robot:
        q, residual = robot.ik(np.array([0.6, 0.3, -0.05]))
        result = robot.execute(path, dt=0.01)
"""

from __future__ import annotations

import importlib.resources
import math
import os
import pathlib
import sys
import time
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from typing import Sequence

import numpy as np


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

try:  # one-line errors that the CLI prints without a traceback
    from .errors import HmmrError as _ErrorBase
except ImportError:  # pragma: no cover - errors.py is written concurrently
    _ErrorBase = ValueError

__all__ = [
    "ARM_JOINTS",
    "HOME_POSE",
    "Baxter",
    "ExecutionResult",
    "RobotError",
    "VideoRecorder",
    "urdf_path",
    "validate_urdf",
    "yourdfpy_fk",
]


class RobotError(_ErrorBase):
    """The robot model or a robot command is unusable; the message is one line naming the file/value."""


_JOINT_SUFFIXES = ("s0", "s1", "e0", "e1", "w0", "w1", "w2")

#: The 7 revolute joints of each arm, shoulder to wrist.
ARM_JOINTS: dict[str, tuple[str, ...]] = {
    side: tuple(f"{side}_{s}" for s in _JOINT_SUFFIXES) for side in ("left", "right")
}

#: Untucked home pose (rad), close to Rethink's ``tuck_arms.py`` "untuck" pose: the gripper is in
#: front of the robot, roughly pointing down (left arm: end effector at ~(0.58, 0.18, 0.11) m).
HOME_POSE: dict[str, tuple[float, ...]] = {
    "left": (-0.08, -1.0, -1.19, 1.94, 0.67, 1.03, -0.50),
    "right": (0.08, -1.0, 1.19, 1.94, -0.67, 1.03, 0.50),
}

_URDF_REL = "assets/baxter_urdf/baxter.urdf"
_IK_INNER_ITERS = 50  # iterations of PyBullet's own DLS loop per calculateInverseKinematics call
_IK_INNER_THRESHOLD = 1e-12  # its internal residual threshold (the default 1e-4 stops far too early)
_IK_DAMPING = 1e-3  # DLS damping per DOF; PyBullet's default damps so hard it needs ~100+ iterations


def urdf_path() -> pathlib.Path:
    """Locate the bundled ``assets/baxter_urdf/baxter.urdf`` (works from any cwd).

    Looks first in the source checkout (``<repo>/assets/...``, next to the package directory),
    then inside the installed package (``importlib.resources``). Raises :class:`RobotError` if
    neither exists.
    """
    here = pathlib.Path(__file__).resolve().parent.parent / "assets" / "baxter_urdf" / "baxter.urdf"
    if here.is_file():
        return here
    try:
        res = importlib.resources.files("hmmr_bullet") / _URDF_REL
        if res.is_file():
            return pathlib.Path(str(res))
    except (ModuleNotFoundError, TypeError, OSError):  # pragma: no cover
        pass
    raise RobotError(f"{here}: Baxter URDF not found (also not in the installed package as hmmr_bullet/{_URDF_REL})")


def _check_urdf_file(path: pathlib.Path) -> ET.Element:
    """Existence + well-formed XML with a <robot> root; returns the root element."""
    if not path.is_file():
        raise RobotError(f"{path}: URDF file not found")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise RobotError(f"{path}: malformed URDF (XML error: {exc})") from None
    except OSError as exc:
        raise RobotError(f"{path}: cannot read URDF ({exc.strerror or exc})") from None
    if root.tag != "robot":
        raise RobotError(f"{path}: malformed URDF (root element is <{root.tag}>, expected <robot>)")
    return root


def validate_urdf(path: str | os.PathLike) -> "yourdfpy.URDF":  # noqa: F821
    """Parse ``path`` with yourdfpy and check every revolute/prismatic joint has limits, lower < upper.

    Returns the ``yourdfpy.URDF`` (scene graph built, no meshes loaded) for :func:`yourdfpy_fk`.
    Raises :class:`RobotError` (one line naming the file) on any problem.
    """
    import yourdfpy  # imported lazily: only needed for validation / the independent FK

    path = pathlib.Path(path)
    _check_urdf_file(path)
    try:
        urdf = yourdfpy.URDF.load(str(path), build_scene_graph=True, load_meshes=False)
    except Exception as exc:  # yourdfpy raises assorted errors on bad input
        raise RobotError(f"{path}: yourdfpy cannot parse the URDF ({type(exc).__name__}: {exc})") from None
    for joint in urdf.robot.joints:
        if joint.type not in ("revolute", "prismatic"):
            continue
        lim = joint.limit
        if lim is None or lim.lower is None or lim.upper is None:
            raise RobotError(f"{path}: joint {joint.name!r} ({joint.type}) has no lower/upper limit")
        if not (math.isfinite(lim.lower) and math.isfinite(lim.upper) and lim.lower < lim.upper):
            raise RobotError(
                f"{path}: joint {joint.name!r} has limits lower={lim.lower} >= upper={lim.upper} or non-finite"
            )
    return urdf


def yourdfpy_fk(urdf: "yourdfpy.URDF", arm: str, q: np.ndarray) -> np.ndarray:  # noqa: F821
    """Independent forward kinematics: (7,) joint angles (rad) -> (3,) position (m) of ``{arm}_gripper`` in ``base``.

    Uses yourdfpy ``update_cfg`` + ``get_transform``; other joints keep the urdf's current values.
    """
    arm = _check_arm(arm)
    q = _as_vector(q, 7, "q")
    urdf.update_cfg({name: float(v) for name, v in zip(ARM_JOINTS[arm], q)})
    return np.asarray(urdf.get_transform(f"{arm}_gripper", "base"), dtype=float)[:3, 3].copy()


def _check_arm(arm: str) -> str:
    if arm not in ARM_JOINTS:
        raise RobotError(f"arm: expected 'left' or 'right', got {arm!r}")
    return arm


def _positive(value, name: str, unit: str) -> float:
    """A finite number > 0, else RobotError naming the value."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise RobotError(f"{name}: expected a positive number ({unit}), got {value!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise RobotError(f"{name}: expected a positive number ({unit}), got {value!r}")
    return v


def _as_vector(x, n: int, name: str) -> np.ndarray:
    try:
        v = np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        raise RobotError(f"{name}: expected {n} numbers, got {x!r}") from None
    if v.shape != (n,):
        raise RobotError(f"{name}: expected shape ({n},), got {v.shape}")
    if not np.all(np.isfinite(v)):
        raise RobotError(f"{name}: contains NaN/inf: {v.tolist()}")
    return v


@dataclass
class ExecutionResult:
    """What happened when a Cartesian path was executed (T = number of path points)."""

    commanded: np.ndarray  # (T, 3) m, the Cartesian targets (base frame)
    achieved: np.ndarray  # (T, 3) m, end-effector position after each point
    q: np.ndarray  # (T, 7) rad, joint angles reached after each point
    ik_residual: np.ndarray  # (T,) m, |FK(q_ik) - target| of the IK answer
    ik_failures: int  # targets whose IK residual stayed above ik_tol (unreachable)
    wall_time: float  # s, wall-clock time of execute()

    @property
    def error(self) -> np.ndarray:
        """(T,) m, |achieved - commanded| per point."""
        return np.linalg.norm(self.achieved - self.commanded, axis=1)

    @property
    def rms_error(self) -> float:
        """m, RMS of |achieved - commanded| over the path."""
        return float(np.sqrt(np.mean(self.error**2))) if len(self.error) else 0.0


class Baxter:
    """One Baxter arm in its own PyBullet client (fixed base at the world origin, gravity -9.81).

    Args:
        arm: "left" or "right".
        gui: open a PyBullet GUI window (needs a display) instead of headless ``p.DIRECT``.
        kinematic: if True, :meth:`execute` puts the joints at the IK answers (no dynamics);
            otherwise it simulates position-controlled motors.
        sim_rate: physics rate in Hz (``p.setTimeStep(1 / sim_rate)``).
        urdf: URDF path; default :func:`urdf_path`.
        ee_orientation: target end-effector orientation, quaternion (x, y, z, w); the default
            (0, 1, 0, 0) points the gripper straight down.
        ik_tol: m, position residual (true FK) under which an IK answer counts as converged.
        ik_max_iters: maximum number of ``calculateInverseKinematics`` calls per target
            (each re-solves from the previous answer).
        position_gain, velocity_gain: PyBullet POSITION_CONTROL gains (kp, kd).
        max_force: Nm, motor force limit of every arm joint; None -> 10x each joint's URDF
            effort limit (500 Nm shoulder/elbow, 150 Nm wrist). With 1x (50/15 Nm) the motors
            saturate for a few points when a path starts at speed from rest (the real Baxter's
            shoulder is spring-assisted and gravity-compensated, which is not modelled).
    """

    def __init__(
        self,
        arm: str = "left",
        *,
        gui: bool = False,
        kinematic: bool = False,
        sim_rate: float = 240.0,
        urdf: str | os.PathLike | None = None,
        ee_orientation: Sequence[float] = (0.0, 1.0, 0.0, 0.0),
        ik_tol: float = 1e-5,
        ik_max_iters: int = 8,
        position_gain: float = 0.3,
        velocity_gain: float = 1.0,
        max_force: float | None = None,
    ) -> None:
        self.arm = _check_arm(arm)
        self.kinematic = bool(kinematic)
        self.gui = bool(gui)
        self.sim_rate = _positive(sim_rate, "sim_rate", "Hz")
        orn = _as_vector(ee_orientation, 4, "ee_orientation")
        norm = float(np.linalg.norm(orn))
        if norm < 1e-9:
            raise RobotError(f"ee_orientation: zero quaternion {orn.tolist()}")
        self.ee_orientation = tuple(float(v) for v in orn / norm)
        self.ik_tol = _positive(ik_tol, "ik_tol", "m")
        if not isinstance(ik_max_iters, (int, np.integer)) or ik_max_iters < 1:
            raise RobotError(f"ik_max_iters: expected an integer >= 1, got {ik_max_iters!r}")
        self.ik_max_iters = int(ik_max_iters)
        self.position_gain = _positive(position_gain, "position_gain", "PyBullet kp")
        try:
            self.velocity_gain = float(velocity_gain)
        except (TypeError, ValueError):
            raise RobotError(f"velocity_gain: expected a number >= 0, got {velocity_gain!r}") from None
        if not (math.isfinite(self.velocity_gain) and self.velocity_gain >= 0):
            raise RobotError(f"velocity_gain: expected a number >= 0, got {velocity_gain!r}")
        force = None if max_force is None else _positive(max_force, "max_force", "Nm")

        self.urdf = pathlib.Path(urdf) if urdf is not None else urdf_path()
        root = _check_urdf_file(self.urdf)
        names_in_file = {j.get("name") for j in root.iter("joint")}
        links_in_file = {lk.get("name") for lk in root.iter("link")}
        for name in ARM_JOINTS[self.arm]:
            if name not in names_in_file:
                raise RobotError(f"{self.urdf}: joint {name!r} missing")
        if f"{self.arm}_gripper" not in links_in_file:
            raise RobotError(f"{self.urdf}: link {self.arm}_gripper missing")

        self._cid = -1
        self._connect()
        try:
            self._load()
        except BaseException:
            self.close()
            raise
        #: Nm, per-joint motor force limit of the arm used by execute()
        self.max_force = [10.0 * f for f in self._effort] if force is None else [force] * 7
        self.reset_home()

    # ------------------------------------------------------------------ setup / teardown
    def _connect(self) -> None:
        if self.gui:
            if sys.platform.startswith("linux") and not (
                os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
            ):
                raise RobotError("gui=True needs a display, but DISPLAY is not set; use gui=False (headless)")
            cid = p.connect(p.GUI)
            if cid < 0:
                raise RobotError("gui=True: PyBullet could not open a GUI window; use gui=False (headless)")
        else:
            cid = p.connect(p.DIRECT)
            if cid < 0:  # pragma: no cover
                raise RobotError("PyBullet could not start a DIRECT physics client")
        self._cid = cid

    def _load(self) -> None:
        c = self._cid
        p.resetSimulation(physicsClientId=c)
        p.setGravity(0, 0, -9.81, physicsClientId=c)
        p.setTimeStep(1.0 / self.sim_rate, physicsClientId=c)
        try:
            self.body = p.loadURDF(
                str(self.urdf), [0, 0, 0], [0, 0, 0, 1], useFixedBase=True,
                flags=p.URDF_USE_INERTIA_FROM_FILE, physicsClientId=c,
            )
        except p.error as exc:
            raise RobotError(f"{self.urdf}: PyBullet cannot load the URDF ({exc})") from None
        n = p.getNumJoints(self.body, physicsClientId=c)
        infos = [p.getJointInfo(self.body, j, physicsClientId=c) for j in range(n)]
        self._joint_index = {info[1].decode(): j for j, info in enumerate(infos)}
        self._link_index = {info[12].decode(): j for j, info in enumerate(infos)}
        #: movable joints in PyBullet's DOF order (what calculateInverseKinematics returns)
        self._movable = [j for j, info in enumerate(infos) if info[2] != p.JOINT_FIXED]
        try:
            self._arm_idx = [self._joint_index[name] for name in ARM_JOINTS[self.arm]]
            self._ee = self._link_index[f"{self.arm}_gripper"]
        except KeyError as exc:
            raise RobotError(f"{self.urdf}: {exc.args[0]!r} not found by PyBullet") from None
        self._arm_dof = [self._movable.index(j) for j in self._arm_idx]
        self.lower = np.array([infos[j][8] for j in self._arm_idx])
        self.upper = np.array([infos[j][9] for j in self._arm_idx])
        self._effort = [infos[j][10] for j in self._arm_idx]
        if not np.all(self.lower < self.upper):
            raise RobotError(f"{self.urdf}: arm joints need limits with lower < upper")
        self._other = [j for j in self._movable if j not in self._arm_idx]
        self._other_force = [max(infos[j][10], 1.0) for j in self._other]
        self._ik_damping = [_IK_DAMPING] * len(self._movable)

    def close(self) -> None:
        """Disconnect the PyBullet client (idempotent)."""
        if getattr(self, "_cid", -1) >= 0:
            try:
                p.disconnect(physicsClientId=self._cid)
            except p.error:  # pragma: no cover - already gone
                pass
            self._cid = -1

    def __enter__(self) -> "Baxter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self) -> None:  # pragma: no cover - best effort
        try:
            self.close()
        except Exception:
            pass

    # ------------------------------------------------------------------ state helpers
    @property
    def client_id(self) -> int:
        """The PyBullet physics client id of this robot."""
        return self._cid

    @property
    def body_id(self) -> int:
        """The PyBullet body id of the robot."""
        return self.body

    def _require_open(self) -> None:
        if self._cid < 0:
            raise RobotError("Baxter: the PyBullet client is closed")

    def _set_arm(self, q: np.ndarray, qd: np.ndarray | None = None) -> None:
        for k, j in enumerate(self._arm_idx):
            v = 0.0 if qd is None else float(qd[k])
            p.resetJointState(self.body, j, float(q[k]), v, physicsClientId=self._cid)

    def joint_positions(self) -> np.ndarray:
        """(7,) rad, the arm's current joint angles."""
        self._require_open()
        states = p.getJointStates(self.body, self._arm_idx, physicsClientId=self._cid)
        return np.array([s[0] for s in states])

    def _arm_state(self) -> tuple[np.ndarray, np.ndarray]:
        states = p.getJointStates(self.body, self._arm_idx, physicsClientId=self._cid)
        return np.array([s[0] for s in states]), np.array([s[1] for s in states])

    def _ee_position(self) -> np.ndarray:
        st = p.getLinkState(self.body, self._ee, computeForwardKinematics=True, physicsClientId=self._cid)
        return np.array(st[4])  # URDF link frame origin (not the COM)

    def _hold_other_joints(self) -> None:
        """Position-hold every movable joint that is not part of the active arm."""
        if not self._other:
            return
        states = p.getJointStates(self.body, self._other, physicsClientId=self._cid)
        p.setJointMotorControlArray(
            self.body, self._other, p.POSITION_CONTROL,
            targetPositions=[s[0] for s in states], forces=self._other_force,
            physicsClientId=self._cid,
        )

    def reset_home(self, q: np.ndarray | None = None) -> None:
        """Reset the arm (zero velocity) to ``q`` (7,) rad, default :data:`HOME_POSE` of the arm.

        ``q`` is clipped to the joint limits. The other arm is reset to its home pose, the head
        and fingers to 0, and all of them are position-held.
        """
        self._require_open()
        q = np.asarray(HOME_POSE[self.arm], dtype=float) if q is None else _as_vector(q, 7, "q")
        for j in self._other:
            p.resetJointState(self.body, j, 0.0, 0.0, physicsClientId=self._cid)
        other_arm = "right" if self.arm == "left" else "left"
        for name, v in zip(ARM_JOINTS[other_arm], HOME_POSE[other_arm]):
            if name in self._joint_index:
                p.resetJointState(self.body, self._joint_index[name], v, 0.0, physicsClientId=self._cid)
        self._set_arm(np.clip(q, self.lower, self.upper))
        self._hold_other_joints()
        p.setJointMotorControlArray(
            self.body, self._arm_idx, p.POSITION_CONTROL,
            targetPositions=np.clip(q, self.lower, self.upper).tolist(),
            positionGains=[self.position_gain] * 7, velocityGains=[self.velocity_gain] * 7,
            forces=self.max_force, physicsClientId=self._cid,
        )

    # ------------------------------------------------------------------ kinematics
    def fk(self, q: np.ndarray) -> np.ndarray:
        """Forward kinematics: (7,) rad -> (3,) m, position of ``{arm}_gripper`` in the base frame.

        Uses resetJointState + getLinkState(computeForwardKinematics=True); the arm's joint
        positions and velocities are restored afterwards.
        """
        self._require_open()
        q = _as_vector(q, 7, "q")
        q_saved, qd_saved = self._arm_state()
        try:
            self._set_arm(q)
            return self._ee_position()
        finally:
            self._set_arm(q_saved, qd_saved)

    def _solve(self, target: np.ndarray, q0: np.ndarray) -> tuple[np.ndarray, float]:
        """Iterated PyBullet DLS IK from q0; leaves the arm at an arbitrary state (caller restores)."""
        c = self._cid
        q = np.clip(q0, self.lower, self.upper)
        best_q, best_r = q, math.inf
        target_l = target.tolist()
        for _ in range(self.ik_max_iters):
            self._set_arm(q)
            current = [s[0] for s in p.getJointStates(self.body, self._movable, physicsClientId=c)]
            sol = p.calculateInverseKinematics(
                self.body, self._ee, target_l, self.ee_orientation,
                currentPositions=current, maxNumIterations=_IK_INNER_ITERS,
                residualThreshold=_IK_INNER_THRESHOLD, jointDamping=self._ik_damping, physicsClientId=c,
            )
            q_new = np.clip(np.asarray(sol, dtype=float)[self._arm_dof], self.lower, self.upper)
            self._set_arm(q_new)
            r = float(np.linalg.norm(self._ee_position() - target))
            if r < best_r:
                best_q, best_r = q_new, r
            if r < self.ik_tol:
                break
            q = q_new
        return best_q, best_r

    def ik(self, target: np.ndarray, q0: np.ndarray | None = None) -> tuple[np.ndarray, float]:
        """Inverse kinematics for a position with orientation ``ee_orientation``.

        Args:
            target: (3,) m, end-effector position in the base frame.
            q0: (7,) rad warm start; default the arm's current joint angles.
        Returns:
            (q, residual): (7,) rad within the joint limits, and |FK(q) - target| in m. If the
            residual is above ``ik_tol`` after the warm-started solve, one more solve is tried
            from :data:`HOME_POSE` and the better answer is returned. A residual > ``ik_tol``
            means unreachable (no exception). The arm's joint state is restored afterwards.
        """
        self._require_open()
        target = _as_vector(target, 3, "target")
        q_saved, qd_saved = self._arm_state()
        q0 = q_saved if q0 is None else _as_vector(q0, 7, "q0")
        try:
            return self._ik_with_restart(target, q0)
        finally:
            self._set_arm(q_saved, qd_saved)

    def _ik_with_restart(self, target: np.ndarray, q0: np.ndarray) -> tuple[np.ndarray, float]:
        q, r = self._solve(target, q0)
        home = np.asarray(HOME_POSE[self.arm])
        if r >= self.ik_tol and not np.allclose(q0, home):
            q2, r2 = self._solve(target, home)
            if r2 < r:
                q, r = q2, r2
        return q, r

    # ------------------------------------------------------------------ execution
    def execute(self, path: np.ndarray, dt: float, *,
                video: "str | os.PathLike | VideoRecorder | None" = None) -> ExecutionResult:
        """Follow a Cartesian path with the end effector.

        Args:
            path: (T, 3) m, targets in the base frame, one every ``dt`` seconds.
            dt: s between path points.
            video: optional ``.gif`` or ``.mp4`` path, or an open :class:`VideoRecorder` to
                append to (several runs in one file); frames are rendered with TinyRenderer
                (~20 frames per second of path time). ``.mp4`` needs ``imageio-ffmpeg``.
        Returns:
            :class:`ExecutionResult`.

        IK is solved for all points first (each warm-started from the previous answer; the first
        from the current arm state, with one retry from the home pose). The arm is then reset
        onto the first IK answer, so the run starts on the path. With ``kinematic=True`` the
        joints are reset to each IK answer (no dynamics).

        Physics mode (gravity on): the physics runs at ``sim_rate`` Hz; point k gets
        round(dt * sim_rate) steps on average (at least 1; the per-point count is 2 or 3 for
        dt = 0.01 s at 240 Hz, chosen so that the simulated time equals the path time). The
        commanded joint trajectory is piecewise linear through the IK answers: before every
        physics step the POSITION_CONTROL motors (gains ``position_gain``/``velocity_gain``, force
        limit ``max_force``) get the desired joint position at the start of that step and the
        joint velocity of the current segment as targets. ``achieved``/``q`` are measured after
        the last step of each point. Point 0 is held for its steps (the arm starts at rest).

        An unreachable target is counted in ``ik_failures`` and its best IK answer is used; no
        exception is raised.
        """
        self._require_open()
        t_start = time.perf_counter()
        try:
            path = np.array(path, dtype=float)
        except (TypeError, ValueError):
            raise RobotError(f"path: expected a (T, 3) array of numbers, got {type(path).__name__}") from None
        if path.ndim != 2 or path.shape[1] != 3 or path.shape[0] < 1:
            raise RobotError(f"path: expected shape (T, 3) with T >= 1, got {path.shape}")
        bad = ~np.isfinite(path)
        if bad.any():
            row = int(np.argwhere(bad)[0][0])
            raise RobotError(f"path: point {row} is not finite: {path[row].tolist()}")
        dt = _positive(dt, "dt", "s")
        own_writer = video is not None and not isinstance(video, VideoRecorder)
        writer = VideoRecorder(video) if own_writer else video

        n_pts = len(path)
        c = self._cid
        # 1. IK for every point, warm-started along the path
        q_ik = np.empty((n_pts, 7))
        res = np.empty(n_pts)
        q_prev, qd_prev = self._arm_state()
        try:
            q, r = self._ik_with_restart(path[0], q_prev)
            q_ik[0], res[0] = q, r
            for k in range(1, n_pts):
                q, r = self._solve(path[k], q_ik[k - 1])
                q_ik[k], res[k] = q, r
        except BaseException:
            self._set_arm(q_prev, qd_prev)
            raise
        failures = int(np.sum(res >= self.ik_tol))

        # 2. start on the path
        self._set_arm(q_ik[0])
        self._hold_other_joints()
        if self.gui:
            for a0, a1 in zip(path[:-1], path[1:]):
                p.addUserDebugLine(a0.tolist(), a1.tolist(), [0, 0.6, 0], 2.0, physicsClientId=c)

        steps_per_pt = dt * self.sim_rate
        achieved = np.empty((n_pts, 3))
        q_reached = np.empty((n_pts, 7))
        steps_done = 0
        frame_every = max(1, int(round(1.0 / (writer.fps * dt)))) if writer is not None else 1
        markers = self._path_markers(path) if writer is not None else []
        kp, kd = [self.position_gain] * 7, [self.velocity_gain] * 7
        t_wall = time.perf_counter()
        for k in range(n_pts):
            if self.gui:  # in the window, play at path speed; headless runs go flat out
                time.sleep(max(0.0, t_wall + k * dt - time.perf_counter()))
            if self.kinematic:
                self._set_arm(q_ik[k])
            else:
                n_steps = max(1, int(round((k + 1) * steps_per_pt)) - steps_done)
                q_from = q_ik[k - 1] if k > 0 else q_ik[0]
                # velocity of the piecewise-linear joint trajectory over the n_steps of this point
                qd_target = ((q_ik[k] - q_from) * (self.sim_rate / n_steps)).tolist()
                for i in range(n_steps):
                    # Desired joint state at the *start* of this physics step, linearly interpolated
                    # between IK answers (PyBullet's motor then drives q(t+h) to q*(t) + h*qd*).
                    target = q_from + (i / n_steps) * (q_ik[k] - q_from)
                    p.setJointMotorControlArray(
                        self.body, self._arm_idx, p.POSITION_CONTROL,
                        targetPositions=target.tolist(), targetVelocities=qd_target,
                        positionGains=kp, velocityGains=kd, forces=self.max_force, physicsClientId=c,
                    )
                    p.stepSimulation(physicsClientId=c)
                steps_done += n_steps
            achieved[k] = self._ee_position()
            q_reached[k] = self._arm_state()[0]
            if writer is not None and (k % frame_every == 0 or k == n_pts - 1):
                writer.add(self._render())
        if not self.kinematic:  # leave the motors holding the last point
            p.setJointMotorControlArray(
                self.body, self._arm_idx, p.POSITION_CONTROL, targetPositions=q_ik[-1].tolist(),
                targetVelocities=[0.0] * 7, positionGains=kp, velocityGains=kd,
                forces=self.max_force, physicsClientId=c,
            )
        for m in markers:  # park them out of view until the next recorded run
            p.resetBasePositionAndOrientation(m, [0.0, 0.0, -50.0], [0, 0, 0, 1], physicsClientId=c)
        if own_writer:
            writer.close()
        return ExecutionResult(
            commanded=path, achieved=achieved, q=q_reached, ik_residual=res,
            ik_failures=failures, wall_time=time.perf_counter() - t_start,
        )

    def _path_markers(self, path: np.ndarray, every: int = 2) -> list[int]:
        """Place small green spheres along the commanded path, so it shows in TinyRenderer
        frames (debug lines only draw in the GUI). Visual only: no collision, no mass.

        The spheres are a pool reused across runs and parked out of view afterwards:
        PyBullet's removeBody of batch-created bodies corrupts later joint indexing.
        """
        c = self._cid
        pts = path[::every]
        pool = getattr(self, "_marker_pool", [])
        if len(pool) < len(pts):
            shape = p.createVisualShape(p.GEOM_SPHERE, radius=0.004, rgbaColor=[0.1, 0.8, 0.2, 1.0],
                                        physicsClientId=c)
            for _ in range(len(pts) - len(pool)):
                pool.append(p.createMultiBody(baseMass=0.0, baseVisualShapeIndex=shape,
                                              baseCollisionShapeIndex=-1, physicsClientId=c))
            self._marker_pool = pool
        for m, q in zip(pool, pts):
            p.resetBasePositionAndOrientation(m, q.tolist(), [0, 0, 0, 1], physicsClientId=c)
        return pool[:len(pts)]

    def _render(self, width: int = 320, height: int = 240) -> np.ndarray:
        """(H, W, 3) uint8 RGB frame of the scene (TinyRenderer, works headless)."""
        view = p.computeViewMatrixFromYawPitchRoll(
            cameraTargetPosition=[0.55, 0.25, -0.05], distance=1.5, yaw=150.0, pitch=-20.0, roll=0.0,
            upAxisIndex=2, physicsClientId=self._cid,
        )
        proj = p.computeProjectionMatrixFOV(fov=50.0, aspect=width / height, nearVal=0.05, farVal=6.0,
                                            physicsClientId=self._cid)
        _, _, rgba, _, _ = p.getCameraImage(width, height, view, proj, renderer=p.ER_TINY_RENDERER,
                                            physicsClientId=self._cid)
        return np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[:, :, :3].copy()


class VideoRecorder:
    """Collect frames and write them as .gif (imageio) or .mp4 (imageio-ffmpeg) on :meth:`close`.

    Pass one to several :meth:`Baxter.execute` calls to record them into one file.
    """

    FPS = 20.0

    def __init__(self, path: str | os.PathLike, fps: float = FPS) -> None:
        self.fps = float(fps)
        self.path = pathlib.Path(path)
        suffix = self.path.suffix.lower()
        if suffix not in (".gif", ".mp4"):
            raise RobotError(f"video: {self.path}: expected a .gif or .mp4 file name")
        if suffix == ".mp4":
            try:
                import imageio_ffmpeg  # noqa: F401
            except ImportError:
                raise RobotError(
                    f"video: {self.path}: writing .mp4 needs imageio-ffmpeg (pip install imageio-ffmpeg) - or use .gif"
                ) from None
        if not self.path.parent.exists():
            raise RobotError(f"video: {self.path}: directory {self.path.parent} does not exist")
        self.suffix = suffix
        self.frames: list[np.ndarray] = []

    def add(self, frame: np.ndarray) -> None:
        self.frames.append(frame)

    def close(self) -> None:
        import imageio.v2 as iio2
        import imageio.v3 as iio3

        if not self.frames:
            return
        try:
            if self.suffix == ".gif":
                iio3.imwrite(self.path, np.stack(self.frames), duration=1000.0 / self.fps, loop=0)
            else:
                iio2.mimwrite(self.path, self.frames, fps=self.fps, macro_block_size=1)
        except OSError as exc:
            raise RobotError(f"video: {self.path}: cannot write ({exc})") from None
