"""Executing a Cartesian path on an arm: IK along the path, then physics or kinematic playback.

The motors run in one of two modes (``mode``):

- ``"position"``: PyBullet's position control at ``max_force`` (10x the URDF effort): rigid,
  no push of a person's strength moves it visibly;
- ``"impedance"``: torque control, as real arms run (Baxter's series-elastic joints, Panda
  and iiwa in their impedance modes). The motors' velocity control is released; at every
  physics step the torques hold the arm against gravity and Coriolis forces
  (``calculateInverseDynamics``), feed the target's acceleration forward through the mass
  matrix, and put a spring and a damper between the tool point and its target in Cartesian
  space through the Jacobian (``calculateJacobian``), with a weak posture spring in the
  Jacobian's null space (:class:`~hmmr_bullet.robot.description.Impedance` holds the gains).
  A Cartesian spring is one stiffness in newtons per metre on every arm and in every pose
  (a push of F newtons held moves the tool point by F / stiffness), where a joint-space one
  would yield by amounts that change with the arm's geometry. The dampers are integrated
  implicitly (:class:`ImpedanceLaw`): an explicit damper is unstable on light links at
  240 Hz (Baxter's hand: PyBullet's own URDF joint damping alone, applied explicitly to the
  released joints, throws the arm about), so PyBullet's joint damping is switched off and
  applied the same way.

Pushes (:class:`~hmmr_bullet.robot.push.Push`) add an external force on the end effector at
every physics step of their window, in either mode.

Recording (:mod:`hmmr_bullet.robot.video`) and GUI pacing (:mod:`hmmr_bullet.robot.gui`) are
separate parts that this loop calls; without them it runs headless and flat out.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..errors import RobotError
from .bullet import p
from .description import CONTROL_MODES, positive
from . import law
from .gui import GuiPacer
from .push import Push, check_pushes, run_seconds
from .video import VideoRecorder
_PINV_DAMPING = 1e-6  # of J J^T in the null-space projector (m^2, rad^2): finite at a singular pose


@dataclass
class ExecutionResult:
    """What happened when a Cartesian path was executed (T = number of path points)."""

    commanded: np.ndarray  # (T, 3) m, the Cartesian targets (base frame)
    achieved: np.ndarray  # (T, 3) m, end-effector position after each point
    q: np.ndarray  # (T, dof) rad, joint angles reached after each point
    qd: np.ndarray  # (T, dof) rad/s, joint velocities after each point
    ik_residual: np.ndarray  # (T,) m, |FK(q_ik) - target| of the IK answer
    ik_failures: int  # targets whose IK residual stayed above ik_tol (unreachable)
    wall_time: float  # s, wall-clock time of execute()
    control: str = "position"  # the motors' mode
    pushes: tuple[Push, ...] = ()  # the external forces applied during the run

    @property
    def error(self) -> np.ndarray:
        """(T,) m, |achieved - commanded| per point."""
        return np.linalg.norm(self.achieved - self.commanded, axis=1)

    @property
    def rms_error(self) -> float:
        """m, RMS of |achieved - commanded| over the path."""
        return float(np.sqrt(np.mean(self.error**2))) if len(self.error) else 0.0


def execute_path(arm, path: np.ndarray, dt: float, *,
                 video: "str | os.PathLike | VideoRecorder | None" = None,
                 expected: np.ndarray | None = None, mode: str = "position", pushes=()) -> ExecutionResult:
    """Follow a Cartesian path with the end effector of ``arm`` (a :class:`~hmmr_bullet.robot.arm.Baxter`).

    Parameters
    ----------
    arm : Baxter
        An open arm.
    path : ndarray, shape (T, 3)
        Targets in metres in the base frame, one every ``dt`` seconds.
    dt : float
        Seconds between path points.
    video : str, PathLike or VideoRecorder, optional
        A ``.gif`` or ``.mp4`` path, or an open :class:`VideoRecorder` to append to (several
        runs in one file); frames are rendered with TinyRenderer at the recorder's frame rate
        of path time (not the physics rate).
    expected : ndarray, shape (T, 3), optional
        The expected path, drawn over the video frames.
    mode : {"position", "impedance"}
        The motors (module docstring); a kinematic arm has none, and ignores it.
    pushes : sequence of Push
        External forces on the end effector, in seconds from the start of the run (point 0
        is the start, at 0 s, point k is reached at ``k * dt``: the run lasts ``(T - 1) * dt``);
        physics only.

    Returns
    -------
    ExecutionResult

    IK is solved for all points first (each warm-started from the previous answer; the first
    from the current arm state, with one retry from the home pose). The arm is then reset
    onto the first IK answer, so the run starts on the path. With ``kinematic=True`` the
    joints are reset to each IK answer (no dynamics).

    Physics mode (gravity on): the physics runs at ``sim_rate`` Hz; the segment to point k
    gets round(dt * sim_rate) steps on average (at least 1; the per-segment count is 2 or 3
    for dt = 0.01 s at 240 Hz, chosen so that the simulated time at point k is ``k * dt``). The
    commanded joint trajectory is piecewise linear through the IK answers: before every
    physics step the POSITION_CONTROL motors (gains ``position_gain``/``velocity_gain``, force
    limit ``max_force``) get the desired joint position at the start of that step and the
    joint velocity of the current segment as targets. In impedance mode the tool point's
    target moves linearly between path points in the same steps (the posture's target along
    the IK answers), and the torques aim at the targets at the end of each step.
    ``achieved``/``q`` of point k are measured after the last step to it, at ``k * dt``; point
    0's are the start, the arm at rest on it.

    An unreachable target is counted in ``ik_failures`` and its best IK answer is used; no
    exception is raised. A bad mode, or a push outside the run: a one-line RobotError.
    """
    arm.require_open()
    t_start = time.perf_counter()
    path = _checked_path(path)
    dt = positive(dt, "dt", "s")
    motors = _Motors(arm, mode, pushes, run_seconds(len(path), dt))
    own_writer = video is not None and not isinstance(video, VideoRecorder)
    writer = VideoRecorder(video) if own_writer else video
    pacer = GuiPacer(arm) if arm.gui else None

    n_pts = len(path)
    # 1. IK for every point, warm-started along the path
    q_ik, res = _path_ik(arm, path)
    failures = int(np.sum(res >= arm.ik_tol))

    # 2. start on the path
    arm.set_arm(q_ik[0])
    arm.hold_other_joints()
    if pacer is not None:
        pacer.draw_path(path)

    steps_per_pt = dt * arm.sim_rate
    achieved = np.empty((n_pts, 3))
    q_reached = np.empty((n_pts, arm.dof))
    qd_reached = np.empty((n_pts, arm.dof))
    steps_done = 0
    next_frame = 0.0  # s of path time: frames are taken at the recorder's rate, whatever dt
    if writer is not None:
        writer.show_path(arm, path, expected=expected)
    with motors:
        for k in range(n_pts):
            if pacer is not None:  # in the window, play at path speed; headless runs go flat out
                pacer.wait(k * dt)
            k0 = k - 1 if k > 0 else 0
            steps_done = _drive(arm, q_ik[k0], q_ik[k], k, steps_per_pt, steps_done, motors, path[k0], path[k])
            achieved[k] = arm.ee_position()
            q_reached[k], qd_reached[k] = arm.arm_state()
            if writer is not None and (k * dt >= next_frame - 1e-9 or k == n_pts - 1):
                writer.capture(arm, achieved[k])
                next_frame += 1.0 / writer.fps
        motors.hold(q_ik[-1])
    if writer is not None:
        writer.hide_path(arm)
    if own_writer:
        writer.close()
    return ExecutionResult(
        commanded=path, achieved=achieved, q=q_reached, qd=qd_reached, ik_residual=res,
        ik_failures=failures, wall_time=time.perf_counter() - t_start, control=motors.mode, pushes=motors.pushes,
    )


def _checked_path(path) -> np.ndarray:
    """``path`` as a (T, 3) float array, T >= 1, every number finite; else a one-line RobotError."""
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
    return path


def _path_ik(arm, path: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The joint answers ``(T, dof)`` and their residuals ``(T,)`` for every point of
    ``path``, each warm-started from the previous one (the first from the arm's state, with
    one retry from home). On an error the arm is put back as it was."""
    q_ik = np.empty((len(path), arm.dof))
    res = np.empty(len(path))
    q_prev, qd_prev = arm.arm_state()
    try:
        q_ik[0], res[0] = arm.ik_with_restart(path[0], q_prev)
        for k in range(1, len(path)):
            q_ik[k], res[k] = arm.solve(path[k], q_ik[k - 1])
    except BaseException:
        arm.set_arm(q_prev, qd_prev)
        raise
    return q_ik, res


class _Motors:
    """The motors of one run: their mode, its control law, and the pushes.

    Parameters
    ----------
    arm : Arm
    mode : {"position", "impedance"}
    pushes : sequence of Push
    run_time : float
        s, the run's length (every push ends within it).

    Use as a context: in impedance mode it releases the motors on entry and restores them on
    exit (:meth:`hold` then leaves the position motors holding the run's last target; an
    exception, where the arm is).
    """

    def __init__(self, arm, mode: str, pushes, run_time: float) -> None:
        if mode not in CONTROL_MODES:
            raise RobotError(f"mode: expected one of {', '.join(CONTROL_MODES)}, got {mode!r}")
        pushes = tuple(pushes)
        if pushes and arm.kinematic:
            raise RobotError("pushes need physics: this arm is kinematic (its joints are set, not driven)")
        self.mode, self.arm = mode, arm
        self.pushes = check_pushes(pushes, run_time, arm.sim_rate)
        self._windows = [(push.steps(arm.sim_rate), push.force) for push in self.pushes]
        self.law = ImpedanceLaw(arm) if mode == "impedance" and not arm.kinematic else None
        self.velocity = np.zeros(3)  # m/s, the tool point target's over the last segment

    def __enter__(self) -> "_Motors":
        if self.law is not None:
            self.arm.release_motors()
        return self

    def __exit__(self, kind=None, *exc) -> None:
        if self.law is not None:
            self.arm.restore_motors()
            self.law = None
            if kind is not None:
                _hold(self.arm, self.arm.arm_state()[0])

    def push(self, step: int) -> None:
        """Apply the pushes that act on physics step ``step`` of the run (their sum)."""
        if not self._windows:
            return
        force = [0.0, 0.0, 0.0]
        on = False
        for steps, f in self._windows:
            if step in steps:
                force = [a + b for a, b in zip(force, f)]
                on = True
        if on:
            self.arm.push_ee(force)

    def hold(self, q: np.ndarray) -> None:
        """Leave the position motors holding ``q`` (the end of a run, in either mode)."""
        self.__exit__()
        _hold(self.arm, q)


class ImpedanceLaw:
    """The impedance mode's torques (module docstring), gains from ``arm.impedance``.

    With ``e`` the tool point's position and orientation error (6,), ``J`` its Jacobian
    (``J+`` its damped pseudo-inverse), ``K``/``D`` the Cartesian stiffness and damping, ``N``
    the projector onto the Jacobian's null space, ``M`` the mass matrix and ``v*``, ``a*``,
    ``q*``, ``qd*`` the targets, the torque for a step of ``h`` seconds is

        tau = bias + s + r - B qd'
        s = J^T K e + N k_n (q* - q)                       the springs
        r = J^T D v* + N d_n qd* + M J+ a*                  the dampers' pull, the feed-forward
        B = J^T D J + d_n N + diag(URDF joint damping)
        (M + h B) qd' = M qd + h r

    ``qd'`` is the velocity the step reaches under the dampers and the feed-forward alone (an
    implicit Euler step of them, as PyBullet's semi-implicit one integrates): the dampers act
    on it, so no damping gain makes a light link unstable, and a held arm (``qd = 0``, no
    target motion) feels the springs in full, whatever holds it there (a push is unknown to
    the controller). The springs are explicit: stable while their frequency on the lightest
    link times the step stays below 2 (the shipped gains on Baxter's hand at 240 Hz: below 1).
    """

    def __init__(self, arm) -> None:
        g = arm.impedance
        self.h = 1.0 / arm.sim_rate
        self.gains = np.array([g.stiffness] * 3 + [g.rotational_stiffness] * 3 + [g.damping] * 3
                              + [g.rotational_damping] * 3 + [g.null_stiffness, g.null_damping], dtype=float)
        self.friction = np.array(arm.joint_damping, dtype=float)
        self.limit = np.array(arm.max_force, dtype=float)
        self.orientation = np.array(arm.ee_orientation, dtype=float)

    def torques(self, arm, x_target: np.ndarray, v_target: np.ndarray, a_target: np.ndarray, q_target: np.ndarray,
                qd_target: np.ndarray) -> np.ndarray:
        """The torques (dof,) N m for the next physics step, towards the tool point's target
        ``x_target`` (m) moving at ``v_target`` (m/s) and accelerating at ``a_target`` (m/s^2),
        the posture ``q_target`` (rad) moving at ``qd_target`` (rad/s), the orientation
        ``arm.ee_orientation``; at the torque limit (:func:`hmmr_bullet.robot.law.torques`)."""
        q, qd, bias, mass, jac, x, quat = arm.dynamics()
        targets = np.concatenate([x_target, v_target, a_target, self.orientation, q_target, qd_target])
        return law.torques(q, qd, bias, mass, jac, x, np.asarray(quat, dtype=float), targets, self.gains,
                           self.friction, self.limit, _PINV_DAMPING, self.h)


def rotation_error(target, quat) -> tuple[float, float, float]:
    """The rotation, base frame, axis times angle (rad), that turns the orientation ``quat``
    into ``target`` (quaternions x, y, z, w), the short way round."""
    return tuple(law.rotation_error(np.asarray(target, dtype=float), np.asarray(quat, dtype=float)).tolist())


def _drive(arm, q_from: np.ndarray, q_to: np.ndarray, k: int, steps_per_pt: float, steps_done: int,
           motors: _Motors, x_from: np.ndarray, x_to: np.ndarray) -> int:
    """Move to path point ``k`` (joint angles ``q_to``, tool point ``x_to``) from ``q_from`` /
    ``x_from``: reset onto it in kinematic mode, with the joint velocity that reaches it in one
    path step (what a trajectory controller is given), else physics steps until the simulated
    time is the path time of point ``k``, ``k * dt`` (at least one step; none for point 0, the
    start the arm was set on), the pushes of each step applied. Returns the physics steps done
    so far."""
    if arm.kinematic:
        arm.set_arm(q_to, (q_to - q_from) * (arm.sim_rate / steps_per_pt))
        return steps_done
    if k == 0:
        return steps_done
    c = arm.client_id
    kp, kd = [arm.position_gain] * arm.dof, [arm.velocity_gain] * arm.dof
    n_steps = max(1, int(round(k * steps_per_pt)) - steps_done)
    # velocity of the piecewise-linear joint trajectory over the n_steps of this point
    qd_target = ((q_to - q_from) * (arm.sim_rate / n_steps)).tolist()
    law = motors.law
    if law is not None:
        qd_star, v_star = np.array(qd_target), (x_to - x_from) * (arm.sim_rate / n_steps)
        # the target's change of velocity from the last segment (the arm starts at rest),
        # fed forward over this one: a compliant arm would otherwise lag every change
        a_star, motors.velocity = (v_star - motors.velocity) * (arm.sim_rate / n_steps), v_star
    for i in range(n_steps):
        if law is None:
            # Desired joint state at the *start* of this physics step, linearly interpolated
            # between IK answers (PyBullet's motor then drives q(t+h) to q*(t) + h*qd*).
            target = q_from + (i / n_steps) * (q_to - q_from)
            p.setJointMotorControlArray(
                arm.body_id, arm.arm_joint_indices, p.POSITION_CONTROL,
                targetPositions=target.tolist(), targetVelocities=qd_target,
                positionGains=kp, velocityGains=kd, forces=arm.max_force, physicsClientId=c,
            )
        else:  # the targets at the *end* of the step, which the law's springs pull on
            s = (i + 1) / n_steps
            arm.apply_torques(law.torques(arm, x_from + s * (x_to - x_from), v_star, a_star,
                                          q_from + s * (q_to - q_from), qd_star))
        motors.push(steps_done + i)
        p.stepSimulation(physicsClientId=c)
    return steps_done + n_steps


def _hold(arm, q: np.ndarray) -> None:
    """Leave the motors holding ``q`` (physics mode)."""
    if not arm.kinematic:
        p.setJointMotorControlArray(
            arm.body_id, arm.arm_joint_indices, p.POSITION_CONTROL, targetPositions=q.tolist(),
            targetVelocities=[0.0] * arm.dof, positionGains=[arm.position_gain] * arm.dof,
            velocityGains=[arm.velocity_gain] * arm.dof, forces=arm.max_force, physicsClientId=arm.client_id,
        )


def execute_closed(arm, next_target: Callable[[np.ndarray], np.ndarray], start: np.ndarray, n_points: int,
                   dt: float, *, video: "str | os.PathLike | VideoRecorder | None" = None,
                   expected: np.ndarray | None = None, mode: str = "impedance", pushes=()) -> ExecutionResult:
    """Run a controller on the arm, closed around its measured end effector.

    Parameters
    ----------
    arm : Arm
        An open arm.
    next_target : callable
        ``next_target(measured)``: from the end effector's position measured at a control tick
        ((3,) m, base frame), the target for the next tick ((3,) m).
    start : ndarray, shape (3,)
        The first target (m): the arm starts on it, at rest, as an open-loop run starts on
        its path.
    n_points : int
        Control ticks, one every ``dt`` seconds (the first, at 0 s, is ``start``, where the arm
        is set).
    dt : float
        Seconds between ticks.
    video, expected
        As for :func:`execute_path`.
    mode : {"impedance", "position"}
        The motors (module docstring): by default the compliant arm, which a push moves and
        the controller then continues from.
    pushes : sequence of Push
        As for :func:`execute_path` (the run lasts ``(n_points - 1) * dt``).

    Returns
    -------
    ExecutionResult
        ``commanded`` holds the targets the controller gave, tick by tick. With perfect
        tracking they are the open-loop path. IK, motors and physics are those of
        :func:`execute_path`, one tick per path point, but for the impedance mode's target
        over a tick: from the position measured at the tick to the controller's target (a
        pushed arm is not pulled back to where it was).
    """
    arm.require_open()
    t_start = time.perf_counter()
    start = np.asarray(start, dtype=float)
    if start.shape != (3,) or not np.all(np.isfinite(start)):
        raise RobotError(f"start: expected 3 finite numbers (m), got {start.tolist()}")
    if isinstance(n_points, bool) or not isinstance(n_points, (int, np.integer)) or n_points < 1:
        raise RobotError(f"n_points: expected an integer >= 1, got {n_points!r}")
    dt = positive(dt, "dt", "s")
    motors = _Motors(arm, mode, pushes, run_seconds(n_points, dt))
    own_writer = video is not None and not isinstance(video, VideoRecorder)
    writer = VideoRecorder(video) if own_writer else video
    pacer = GuiPacer(arm) if arm.gui else None
    commanded = np.empty((n_points, 3))
    achieved = np.empty((n_points, 3))
    q_reached = np.empty((n_points, arm.dof))
    qd_reached = np.empty((n_points, arm.dof))
    res = np.empty(n_points)
    q, res[0] = arm.ik_with_restart(start, arm.arm_state()[0])
    arm.set_arm(q)
    arm.hold_other_joints()
    commanded[0] = start
    if writer is not None:
        writer.show_path(arm, expected if expected is not None else start[None], expected=expected)
    steps_per_pt = dt * arm.sim_rate
    steps_done = 0
    next_frame = 0.0
    q_prev = q
    with motors:
        for k in range(n_points):
            if pacer is not None:
                pacer.wait(k * dt)
            if k > 0:
                target = np.asarray(next_target(achieved[k - 1]), dtype=float)
                if target.shape != (3,) or not np.all(np.isfinite(target)):
                    raise RobotError(f"tick {k}: the controller gave {target.tolist()}, not 3 finite numbers (m)")
                commanded[k] = target
                # IK moves the joints (it sets them at each of its iterations): the arm's
                # physical state is put back before the motors drive it
                q_now, qd_now = arm.arm_state()
                q, res[k] = arm.solve(target, q_prev)
                arm.set_arm(q_now, qd_now)
            # impedance: the tool point's target runs from where the arm is to the controller's
            # next target, at the controller's velocity; from the last target, a lag behind it
            # (a compliant arm's) would shorten every tick's step, and slow the whole motion
            x_from = achieved[k - 1] if k > 0 and motors.law is not None else commanded[max(k - 1, 0)]
            steps_done = _drive(arm, q_prev, q, k, steps_per_pt, steps_done, motors, x_from, commanded[k])
            q_prev = q
            achieved[k] = arm.ee_position()
            q_reached[k], qd_reached[k] = arm.arm_state()
            if writer is not None and (k * dt >= next_frame - 1e-9 or k == n_points - 1):
                writer.capture(arm, achieved[k])
                next_frame += 1.0 / writer.fps
        motors.hold(q_prev)
    if writer is not None:
        writer.hide_path(arm)
    if own_writer:
        writer.close()
    return ExecutionResult(commanded=commanded, achieved=achieved, q=q_reached, qd=qd_reached, ik_residual=res,
                           ik_failures=int(np.sum(res >= arm.ik_tol)), wall_time=time.perf_counter() - t_start,
                           control=motors.mode, pushes=motors.pushes)
