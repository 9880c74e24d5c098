"""One arm in PyBullet: loading its URDF, the joint state, forward and inverse kinematics.

:class:`Arm` drives any :class:`~hmmr_bullet.robot.description.RobotDescription`;
:class:`Baxter` is the same class with Baxter's description picked by side.

Everything is headless (``p.DIRECT``) and deterministic by default. Path execution lives in
:mod:`hmmr_bullet.robot.execution`; :meth:`Baxter.execute` calls it.

Example::

    with Baxter("left", kinematic=True) as robot:
        q, residual = robot.ik(np.array([0.6, 0.3, -0.05]))
        result = robot.execute(path, dt=0.01)
"""

from __future__ import annotations

import math
import os
import pathlib
import tempfile
import xml.etree.ElementTree as ET
from typing import Sequence

import numpy as np

from ..errors import RobotError
from ..limits import MIN_QUATERNION_NORM
from .bullet import p
from .chain import split_urdf
from .description import Impedance, RobotDescription, as_vector, check_arm, check_urdf_file, describe, positive
from .execution import execute_path
from .gui import display_problem

_IK_INNER_ITERS = 50  # iterations of PyBullet's own DLS loop per calculateInverseKinematics call
_IK_INNER_THRESHOLD = 1e-12  # its internal residual threshold (the default 1e-4 stops far too early)
_IK_DAMPING = 1e-3  # DLS damping per DOF; PyBullet's default damps so hard it needs ~100+ iterations


class Arm:
    """One robot arm in its own PyBullet client (fixed base at the world origin, gravity -9.81).

    Parameters
    ----------
    robot : RobotDescription
        The arm's description (:data:`~hmmr_bullet.robot.description.ROBOTS`).
    gui : bool
        Open a PyBullet GUI window (needs a display) instead of headless ``p.DIRECT``.
    kinematic : bool
        If True, :meth:`execute` puts the joints at the IK answers (no dynamics); otherwise
        it simulates position-controlled motors.
    sim_rate : float
        Physics rate in Hz (``p.setTimeStep(1 / sim_rate)``).
    urdf : str or PathLike, optional
        URDF path; default the description's.
    ee_orientation : sequence of float, optional
        Target end-effector orientation, quaternion (x, y, z, w); default the description's
        gripper-down orientation.
    ik_tol : float
        Position residual in m (true FK) under which an IK answer counts as converged.
    ik_max_iters : int
        Maximum number of ``calculateInverseKinematics`` calls per target (each re-solves
        from the previous answer).
    position_gain, velocity_gain : float, optional
        PyBullet ``POSITION_CONTROL`` gains (kp, kd); default the description's.
    max_force : float, optional
        Motor force limit in Nm of every arm joint; None: ``force_factor`` (10) times each
        joint's URDF effort limit (Baxter: 500 Nm shoulder/elbow, 150 Nm wrist). With 1x
        (50/15 Nm) Baxter's motors saturate for a few points when a path starts at speed
        from rest (the real Baxter's shoulder is spring-assisted and gravity-compensated,
        which is not modelled). In impedance mode, the torque limit.
    impedance : Impedance, optional
        The gains of the impedance mode (``execute(..., mode="impedance")``); default the
        description's.

    Raises
    ------
    RobotError
        A bad setting, a URDF without the description's joints or end-effector link, or no
        display for ``gui=True``: one line naming the value.
    """

    def __init__(
        self,
        robot: RobotDescription,
        *,
        gui: bool = False,
        kinematic: bool = False,
        sim_rate: float = 240.0,
        urdf: str | os.PathLike | None = None,
        ee_orientation: Sequence[float] | None = None,
        ik_tol: float = 1e-5,
        ik_max_iters: int = 8,
        position_gain: float | None = None,
        velocity_gain: float | None = None,
        max_force: float | None = None,
        impedance: Impedance | None = None,
    ) -> None:
        self.robot = robot
        self.impedance = robot.impedance if impedance is None else impedance
        if not isinstance(self.impedance, Impedance):
            raise RobotError(f"impedance: expected an Impedance, got {type(self.impedance).__name__}")
        ee_orientation = robot.ee_orientation if ee_orientation is None else ee_orientation
        position_gain = robot.position_gain if position_gain is None else position_gain
        velocity_gain = robot.velocity_gain if velocity_gain is None else velocity_gain
        self.kinematic = bool(kinematic)
        self.gui = bool(gui)
        self.sim_rate = positive(sim_rate, "sim_rate", "Hz")
        orn = as_vector(ee_orientation, 4, "ee_orientation")
        norm = float(np.linalg.norm(orn))
        if norm < MIN_QUATERNION_NORM:
            raise RobotError(f"ee_orientation: expected a quaternion of length at least {MIN_QUATERNION_NORM:g}, got "
                             f"{orn.tolist()}")
        self.ee_orientation = tuple(float(v) for v in orn / norm)
        self.ik_tol = positive(ik_tol, "ik_tol", "m")
        if not isinstance(ik_max_iters, (int, np.integer)) or ik_max_iters < 1:
            raise RobotError(f"ik_max_iters: expected an integer >= 1, got {ik_max_iters!r}")
        self.ik_max_iters = int(ik_max_iters)
        self.position_gain = positive(position_gain, "position_gain", "PyBullet kp")
        try:
            self.velocity_gain = float(velocity_gain)
        except (TypeError, ValueError):
            raise RobotError(f"velocity_gain: expected a number >= 0, got {velocity_gain!r}") from None
        if not (math.isfinite(self.velocity_gain) and self.velocity_gain >= 0):
            raise RobotError(f"velocity_gain: expected a number >= 0, got {velocity_gain!r}")
        force = None if max_force is None else positive(max_force, "max_force", "Nm")

        self.urdf = pathlib.Path(urdf) if urdf is not None else robot.urdf_file()
        root = check_urdf_file(self.urdf)
        names_in_file = {j.get("name") for j in root.iter("joint")}
        links_in_file = {lk.get("name") for lk in root.iter("link")}
        for name in robot.joints:
            if name not in names_in_file:
                raise RobotError(f"{self.urdf}: joint {name!r} missing")
        if robot.ee_link not in links_in_file:
            raise RobotError(f"{self.urdf}: link {robot.ee_link} missing")

        self._cid = -1
        self._connect()
        try:
            self._load()
        except BaseException:
            self.close()
            raise
        #: Nm, per-joint motor force limit of the arm used by execute()
        self.max_force = [robot.force_factor * f for f in self._effort] if force is None else [force] * self.dof
        self.reset_home()

    # ------------------------------------------------------------------ setup / teardown
    def _connect(self) -> None:
        if self.gui:
            problem = display_problem()
            if problem:
                raise RobotError(f"gui=True opens the PyBullet window: {problem}; use gui=False (headless)")
            cid = p.connect(p.GUI)
            if cid < 0:
                raise RobotError("gui=True: PyBullet could not open a GUI window; use gui=False (headless)")
            # a user drags the arm with the mouse (a pick constraint PyBullet adds while a link is
            # held): on the compliant arm of a closed-loop run, the policy continues from there
            p.configureDebugVisualizer(p.COV_ENABLE_MOUSE_PICKING, 1, physicsClientId=cid)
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
        # the physics steps the arm's chain only (robot/chain.py); the rest is scenery
        self._split = _split(self.urdf, self.robot)
        self.body = self._load_urdf(None if self._split is None else self._split.chain)
        self.scenery_body = None
        if self.gui:
            self.show_scenery()
        n = p.getNumJoints(self.body, physicsClientId=c)
        infos = [p.getJointInfo(self.body, j, physicsClientId=c) for j in range(n)]
        self._joint_index = {info[1].decode(): j for j, info in enumerate(infos)}
        self._link_index = {info[12].decode(): j for j, info in enumerate(infos)}
        #: movable joints in PyBullet's DOF order (what calculateInverseKinematics returns)
        self._movable = [j for j, info in enumerate(infos) if info[2] != p.JOINT_FIXED]
        try:
            self.arm_joint_indices = [self._joint_index[name] for name in self.robot.joints]
            self._ee = self._link_index[self.robot.ee_link]
        except KeyError as exc:
            raise RobotError(f"{self.urdf}: {exc.args[0]!r} not found by PyBullet") from None
        self._arm_dof = [self._movable.index(j) for j in self.arm_joint_indices]
        self.lower = np.array([infos[j][8] for j in self.arm_joint_indices])
        self.upper = np.array([infos[j][9] for j in self.arm_joint_indices])
        self._effort = [infos[j][10] for j in self.arm_joint_indices]
        self._joint_damping = [infos[j][6] for j in self.arm_joint_indices]  # the URDF's, PyBullet applies it
        if not np.all(self.lower < self.upper):
            raise RobotError(f"{self.urdf}: arm joints need limits with lower < upper")
        self._other = [j for j in self._movable if j not in self.arm_joint_indices]
        self._other_force = [max(infos[j][10], 1.0) for j in self._other]
        self._ik_damping = [_IK_DAMPING] * len(self._movable)
        self._zeros = [0.0] * len(self._movable)

    def _load_urdf(self, text: str | None) -> int:
        """Load the URDF file, or the URDF ``text`` (through a temporary file), at the origin."""
        if text is None:
            return self._load_file(self.urdf)
        with tempfile.TemporaryDirectory(prefix="hmmr_bullet-") as tmp:
            file = pathlib.Path(tmp) / self.urdf.name
            file.write_text(text)
            return self._load_file(file)

    def _load_file(self, file: pathlib.Path) -> int:
        try:
            return p.loadURDF(str(file), [0, 0, 0], [0, 0, 0, 1], useFixedBase=True,
                              flags=p.URDF_USE_INERTIA_FROM_FILE, physicsClientId=self._cid)
        except p.error as exc:
            raise RobotError(f"{self.urdf}: PyBullet cannot load the URDF ({exc})") from None

    def show_scenery(self) -> None:
        """Load the rest of the robot (Baxter's other arm, head, pedestal) as a static body
        without collisions, so the GUI and videos show the whole robot (idempotent). It does
        not touch the arm's physics: its numbers are the same with and without it (a test)."""
        self.require_open()
        if self.scenery_body is None and self._split is not None and self._split.scenery is not None:
            self.scenery_body = self._load_urdf(self._split.scenery)

    def close(self) -> None:
        """Disconnect the PyBullet client (idempotent)."""
        if getattr(self, "_cid", -1) >= 0:
            try:
                p.disconnect(physicsClientId=self._cid)
            except p.error:  # pragma: no cover - already gone
                pass
            self._cid = -1

    def __enter__(self) -> "Arm":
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
    def dof(self) -> int:
        """Number of arm joints."""
        return len(self.robot.joints)

    @property
    def joint_names(self) -> tuple[str, ...]:
        """The arm's joints, in the order of ``q``."""
        return self.robot.joints

    @property
    def client_id(self) -> int:
        """The PyBullet physics client id of this robot."""
        return self._cid

    @property
    def body_id(self) -> int:
        """The PyBullet body id of the robot."""
        return self.body

    def require_open(self) -> None:
        """Raise :class:`RobotError` if the PyBullet client is closed."""
        if self._cid < 0:
            raise RobotError(f"{self.robot.title}: the PyBullet client is closed")

    def set_arm(self, q: np.ndarray, qd: np.ndarray | None = None) -> None:
        """Reset the arm's joints to ``q`` (dof,) rad (velocities ``qd``, default 0), no dynamics."""
        # one call for all the arm's joints, not one per joint: IK sets the arm twice per
        # iteration, so this call is on the hot path of every run (docs/performance.md);
        # the same effect as resetJointState joint by joint
        p.resetJointStatesMultiDof(self.body, self.arm_joint_indices, [[float(v)] for v in q],
                                   targetVelocities=[[0.0]] * len(q) if qd is None else [[float(v)] for v in qd],
                                   physicsClientId=self._cid)

    def joint_positions(self) -> np.ndarray:
        """(dof,) rad, the arm's current joint angles."""
        self.require_open()
        states = p.getJointStates(self.body, self.arm_joint_indices, physicsClientId=self._cid)
        return np.array([s[0] for s in states])

    def arm_state(self) -> tuple[np.ndarray, np.ndarray]:
        """The arm's joint angles (rad) and velocities (rad/s), (dof,) each."""
        states = p.getJointStates(self.body, self.arm_joint_indices, physicsClientId=self._cid)
        return np.array([s[0] for s in states]), np.array([s[1] for s in states])

    def ee_position(self) -> np.ndarray:
        """(3,) m, the end-effector link origin in the base frame, by PyBullet's FK."""
        st = p.getLinkState(self.body, self._ee, computeForwardKinematics=True, physicsClientId=self._cid)
        return np.array(st[4])  # URDF link frame origin (not the COM)

    def hold_other_joints(self) -> None:
        """Position-hold every movable joint that is not part of the active arm."""
        if not self._other:
            return
        states = p.getJointStates(self.body, self._other, physicsClientId=self._cid)
        p.setJointMotorControlArray(
            self.body, self._other, p.POSITION_CONTROL,
            targetPositions=[s[0] for s in states], forces=self._other_force,
            physicsClientId=self._cid,
        )

    # ------------------------------------------------------------------ torque control
    @property
    def joint_damping(self) -> np.ndarray:
        """(dof,) N m s/rad, the URDF's damping of the arm's joints."""
        return np.array(self._joint_damping)

    def release_motors(self) -> None:
        """Hand the arm's joints to torque control: the motors' default velocity control
        released (``VELOCITY_CONTROL`` with force 0) and PyBullet's own joint damping off, for
        :meth:`apply_torques` to take over (it applies the damping itself, see
        :mod:`~hmmr_bullet.robot.execution`). :meth:`restore_motors` undoes it."""
        c = self._cid
        for j in self.arm_joint_indices:
            p.changeDynamics(self.body, j, jointDamping=0.0, physicsClientId=c)
        p.setJointMotorControlArray(self.body, self.arm_joint_indices, p.VELOCITY_CONTROL,
                                    targetVelocities=[0.0] * self.dof, forces=[0.0] * self.dof, physicsClientId=c)

    def restore_motors(self) -> None:
        """The URDF's joint damping back (after :meth:`release_motors`); the caller then sets
        the position motors (:meth:`reset_home` does)."""
        for j, d in zip(self.arm_joint_indices, self._joint_damping):
            p.changeDynamics(self.body, j, jointDamping=d, physicsClientId=self._cid)

    def dynamics(self) -> tuple[np.ndarray, ...]:
        """The arm's state and its rigid-body model, for a torque controller.

        Returns
        -------
        q, qd : ndarray, shape (dof,)
            Joint angles (rad) and velocities (rad/s).
        bias : ndarray, shape (dof,)
            N m, the torques that hold the arm against gravity and Coriolis forces at this
            state (``calculateInverseDynamics`` with zero acceleration).
        mass : ndarray, shape (dof, dof)
            The joint-space mass matrix (``calculateMassMatrix``).
        jacobian : ndarray, shape (6, dof)
            Of the tool point: linear rows (m/rad) over angular rows (rad/rad), base frame
            (``calculateJacobian``).
        x : ndarray, shape (3,)
            m, the tool point.
        orientation : tuple of 4 floats
            The end-effector link's quaternion (x, y, z, w).

        PyBullet's model functions take the positions of every movable joint of the body;
        a URDF with movable joints outside the arm (loaded uncut) gets theirs, and only the
        arm's rows and columns are returned.
        """
        c, b = self._cid, self.body
        states = p.getJointStates(b, self._movable, physicsClientId=c)
        q_all, qd_all = [s[0] for s in states], [s[1] for s in states]
        bias = np.array(p.calculateInverseDynamics(b, q_all, qd_all, self._zeros, physicsClientId=c))
        mass = np.array(p.calculateMassMatrix(b, q_all, physicsClientId=c))
        # at the link frame's origin, the tool point (whatever PyBullet's docstring says of the
        # centre of mass: a test compares with finite differences of the link frame)
        lin, ang = p.calculateJacobian(b, self._ee, [0.0, 0.0, 0.0], q_all, qd_all, self._zeros, physicsClientId=c)
        jac = np.array(lin + ang)
        q, qd = np.array(q_all), np.array(qd_all)
        if self._other:
            arm = self._arm_dof
            q, qd, bias, mass, jac = q[arm], qd[arm], bias[arm], mass[np.ix_(arm, arm)], jac[:, arm]
        st = p.getLinkState(b, self._ee, computeForwardKinematics=True, physicsClientId=c)
        return q, qd, bias, mass, jac, np.array(st[4]), st[5]

    def apply_torques(self, tau: np.ndarray) -> None:
        """Joint torques (N m) for the next physics step (after :meth:`release_motors`)."""
        p.setJointMotorControlArray(self.body, self.arm_joint_indices, p.TORQUE_CONTROL, forces=tau.tolist(),
                                    physicsClientId=self._cid)

    def push_ee(self, force) -> None:
        """An external force (N, base frame) on the tool point for the next physics step."""
        st = p.getLinkState(self.body, self._ee, computeForwardKinematics=True, physicsClientId=self._cid)
        p.applyExternalForce(self.body, self._ee, list(force), st[4], p.WORLD_FRAME, physicsClientId=self._cid)

    def reset_home(self, q: np.ndarray | None = None) -> None:
        """Reset the arm (zero velocity) to a pose, its motors holding it there.

        Parameters
        ----------
        q : ndarray, shape (dof,), optional
            Joint angles in rad, clipped to the joint limits; default the description's home
            pose.

        Notes
        -----
        The joints outside the arm go to the description's ``hold`` positions (Baxter: the
        other arm's home pose), or 0, and all of them are position-held.
        """
        self.require_open()
        q = np.asarray(self.robot.home, dtype=float) if q is None else as_vector(q, self.dof, "q")
        for j in self._other:
            p.resetJointState(self.body, j, 0.0, 0.0, physicsClientId=self._cid)
        for name, v in self.robot.hold.items():  # movable ones of an uncut URDF (a user's own)
            if self._joint_index.get(name) in self._other:
                p.resetJointState(self.body, self._joint_index[name], v, 0.0, physicsClientId=self._cid)
        self.set_arm(np.clip(q, self.lower, self.upper))
        self.hold_other_joints()
        p.setJointMotorControlArray(
            self.body, self.arm_joint_indices, p.POSITION_CONTROL,
            targetPositions=np.clip(q, self.lower, self.upper).tolist(),
            positionGains=[self.position_gain] * self.dof, velocityGains=[self.velocity_gain] * self.dof,
            forces=self.max_force, physicsClientId=self._cid,
        )

    # ------------------------------------------------------------------ kinematics
    def fk(self, q: np.ndarray) -> np.ndarray:
        """Forward kinematics by PyBullet (``getLinkState(computeForwardKinematics=True)``).

        Parameters
        ----------
        q : ndarray, shape (dof,)
            Joint angles in rad.

        Returns
        -------
        ndarray, shape (3,)
            Position in m of the end-effector link in the base frame. The arm's joint
            positions and velocities are restored afterwards.
        """
        self.require_open()
        q = as_vector(q, self.dof, "q")
        q_saved, qd_saved = self.arm_state()
        try:
            self.set_arm(q)
            return self.ee_position()
        finally:
            self.set_arm(q_saved, qd_saved)

    def solve(self, target: np.ndarray, q0: np.ndarray) -> tuple[np.ndarray, float]:
        """Iterated PyBullet DLS IK from ``q0``, up to ``ik_max_iters`` calls.

        Parameters
        ----------
        target : ndarray, shape (3,)
            End-effector position in m in the base frame.
        q0 : ndarray, shape (dof,)
            Start of the first iteration, rad.

        Returns
        -------
        q : ndarray, shape (dof,)
            The best answer found, rad, within the joint limits.
        residual : float
            ``|FK(q) - target|`` in m.

        The arm is left at an arbitrary state: the caller restores it.
        """
        c = self._cid
        q = np.clip(q0, self.lower, self.upper)
        best_q, best_r = q, math.inf
        target_l = target.tolist()
        for _ in range(self.ik_max_iters):
            # from the joint state just set: passing it again as currentPositions makes PyBullet
            # 3.2 settle 50 mm off target on the Panda (the fingers' prismatic DOFs), whatever q
            self.set_arm(q)
            sol = p.calculateInverseKinematics(
                self.body, self._ee, target_l, self.ee_orientation, maxNumIterations=_IK_INNER_ITERS,
                residualThreshold=_IK_INNER_THRESHOLD, jointDamping=self._ik_damping, physicsClientId=c,
            )
            q_new = np.clip(np.asarray(sol, dtype=float)[self._arm_dof], self.lower, self.upper)
            self.set_arm(q_new)
            r = float(np.linalg.norm(self.ee_position() - target))
            if r < best_r:
                best_q, best_r = q_new, r
            if r < self.ik_tol:
                break
            q = q_new
        return best_q, best_r

    def ik(self, target: np.ndarray, q0: np.ndarray | None = None) -> tuple[np.ndarray, float]:
        """Inverse kinematics for a position with orientation ``ee_orientation``.

        Parameters
        ----------
        target : ndarray, shape (3,)
            End-effector position in m in the base frame.
        q0 : ndarray, shape (dof,), optional
            Warm start in rad; default the arm's current joint angles.

        Returns
        -------
        q : ndarray, shape (dof,)
            Joint angles in rad, within the joint limits.
        residual : float
            ``|FK(q) - target|`` in m. Above ``ik_tol`` the target is unreachable (no
            exception is raised).

        Notes
        -----
        If the residual is above ``ik_tol`` after the warm-started solve, one more solve is
        tried from the home pose and the better answer is returned. The arm's joint state is
        restored afterwards.
        """
        self.require_open()
        target = as_vector(target, 3, "target")
        q_saved, qd_saved = self.arm_state()
        q0 = q_saved if q0 is None else as_vector(q0, self.dof, "q0")
        try:
            return self.ik_with_restart(target, q0)
        finally:
            self.set_arm(q_saved, qd_saved)

    def ik_with_restart(self, target: np.ndarray, q0: np.ndarray) -> tuple[np.ndarray, float]:
        """:meth:`solve` from ``q0``, and once more from the home pose if that did not converge.

        Parameters
        ----------
        target : ndarray, shape (3,)
            End-effector position in m in the base frame.
        q0 : ndarray, shape (dof,)
            Warm start in rad.

        Returns
        -------
        q : ndarray, shape (dof,)
            The better of the two answers, rad.
        residual : float
            Its ``|FK(q) - target|`` in m.
        """
        q, r = self.solve(target, q0)
        home = np.asarray(self.robot.home)
        if r >= self.ik_tol and not np.allclose(q0, home):
            q2, r2 = self.solve(target, home)
            if r2 < r:
                q, r = q2, r2
        return q, r

    # ------------------------------------------------------------------ execution
    def execute(self, path: np.ndarray, dt: float, *, video=None, expected: np.ndarray | None = None,
                mode: str = "position", pushes=()):
        """Follow a Cartesian path with the end effector.

        Parameters
        ----------
        path : ndarray, shape (T, 3)
            Targets in m in the base frame.
        dt : float
            Seconds between path points.
        video : str, PathLike or VideoRecorder, optional
            Record the run (see :func:`hmmr_bullet.robot.execution.execute_path`).
        expected : ndarray, shape (T, 3), optional
            The expected path, drawn over the video frames.
        mode : {"position", "impedance"}
            The motors: rigid position control, or the compliant impedance mode.
        pushes : sequence of Push
            External forces on the end effector during the run.

        Returns
        -------
        ExecutionResult
            See :func:`hmmr_bullet.robot.execution.execute_path`.
        """
        return execute_path(self, path, dt, video=video, expected=expected, mode=mode, pushes=pushes)


_SPLITS: dict = {}  # (URDF path, mtime, joints, hold) -> SplitUrdf | None, cut once per process


def _split(urdf: pathlib.Path, robot: RobotDescription):
    """The arm's chain and the scenery of ``urdf`` (:func:`~hmmr_bullet.robot.chain.split_urdf`),
    cut once per process and file version."""
    key = (str(urdf), urdf.stat().st_mtime_ns, robot.joints, tuple(sorted(robot.hold.items())))
    if key not in _SPLITS:
        try:
            _SPLITS[key] = split_urdf(urdf, robot.joints, robot.hold)
        except (ET.ParseError, AttributeError, ValueError) as exc:
            raise RobotError(f"{urdf}: malformed URDF ({exc})") from None
    return _SPLITS[key]


class Baxter(Arm):
    """One Baxter arm.

    Parameters
    ----------
    arm : {"left", "right"}
        Which arm.
    **kwargs
        :class:`Arm`'s keyword arguments.
    """

    def __init__(self, arm: str = "left", **kwargs) -> None:
        self.arm = check_arm(arm)
        super().__init__(describe("baxter", self.arm), **kwargs)
