"""Executing a Cartesian path on an arm: IK along the path, then physics or kinematic playback.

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
from .description import positive
from .gui import GuiPacer
from .video import VideoRecorder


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
                 expected: np.ndarray | None = None) -> ExecutionResult:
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

    Returns
    -------
    ExecutionResult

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
    arm.require_open()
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
    dt = positive(dt, "dt", "s")
    own_writer = video is not None and not isinstance(video, VideoRecorder)
    writer = VideoRecorder(video) if own_writer else video
    pacer = GuiPacer(arm) if arm.gui else None

    n_pts = len(path)
    # 1. IK for every point, warm-started along the path
    q_ik = np.empty((n_pts, arm.dof))
    res = np.empty(n_pts)
    q_prev, qd_prev = arm.arm_state()
    try:
        q, r = arm.ik_with_restart(path[0], q_prev)
        q_ik[0], res[0] = q, r
        for k in range(1, n_pts):
            q, r = arm.solve(path[k], q_ik[k - 1])
            q_ik[k], res[k] = q, r
    except BaseException:
        arm.set_arm(q_prev, qd_prev)
        raise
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
    for k in range(n_pts):
        if pacer is not None:  # in the window, play at path speed; headless runs go flat out
            pacer.wait(k * dt)
        steps_done = _drive(arm, q_ik[k - 1] if k > 0 else q_ik[0], q_ik[k], k, steps_per_pt, steps_done)
        achieved[k] = arm.ee_position()
        q_reached[k], qd_reached[k] = arm.arm_state()
        if writer is not None and (k * dt >= next_frame - 1e-9 or k == n_pts - 1):
            writer.capture(arm, achieved[k])
            next_frame += 1.0 / writer.fps
    _hold(arm, q_ik[-1])
    if writer is not None:
        writer.hide_path(arm)
    if own_writer:
        writer.close()
    return ExecutionResult(
        commanded=path, achieved=achieved, q=q_reached, qd=qd_reached, ik_residual=res,
        ik_failures=failures, wall_time=time.perf_counter() - t_start,
    )


def _drive(arm, q_from: np.ndarray, q_to: np.ndarray, k: int, steps_per_pt: float, steps_done: int) -> int:
    """Move to path point ``k`` (joint angles ``q_to``) from ``q_from``: reset onto it in
    kinematic mode, else physics steps until the simulated time is the path time of point
    ``k`` (at least one). Returns the physics steps done so far."""
    if arm.kinematic:
        arm.set_arm(q_to)
        return steps_done
    c = arm.client_id
    kp, kd = [arm.position_gain] * arm.dof, [arm.velocity_gain] * arm.dof
    n_steps = max(1, int(round((k + 1) * steps_per_pt)) - steps_done)
    # velocity of the piecewise-linear joint trajectory over the n_steps of this point
    qd_target = ((q_to - q_from) * (arm.sim_rate / n_steps)).tolist()
    for i in range(n_steps):
        # Desired joint state at the *start* of this physics step, linearly interpolated
        # between IK answers (PyBullet's motor then drives q(t+h) to q*(t) + h*qd*).
        target = q_from + (i / n_steps) * (q_to - q_from)
        p.setJointMotorControlArray(
            arm.body_id, arm.arm_joint_indices, p.POSITION_CONTROL,
            targetPositions=target.tolist(), targetVelocities=qd_target,
            positionGains=kp, velocityGains=kd, forces=arm.max_force, physicsClientId=c,
        )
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
                   expected: np.ndarray | None = None) -> ExecutionResult:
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
        Control ticks, one every ``dt`` seconds (the first holds ``start``).
    dt : float
        Seconds between ticks.
    video, expected
        As for :func:`execute_path`.

    Returns
    -------
    ExecutionResult
        ``commanded`` holds the targets the controller gave, tick by tick. With perfect
        tracking they are the open-loop path. IK, motors and physics are those of
        :func:`execute_path`, one tick per path point.
    """
    arm.require_open()
    t_start = time.perf_counter()
    start = np.asarray(start, dtype=float)
    if start.shape != (3,) or not np.all(np.isfinite(start)):
        raise RobotError(f"start: expected 3 finite numbers (m), got {start.tolist()}")
    if isinstance(n_points, bool) or not isinstance(n_points, (int, np.integer)) or n_points < 1:
        raise RobotError(f"n_points: expected an integer >= 1, got {n_points!r}")
    dt = positive(dt, "dt", "s")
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
    for k in range(n_points):
        if pacer is not None:
            pacer.wait(k * dt)
        if k > 0:
            target = np.asarray(next_target(achieved[k - 1]), dtype=float)
            if target.shape != (3,) or not np.all(np.isfinite(target)):
                raise RobotError(f"tick {k}: the controller gave {target.tolist()}, not 3 finite numbers (m)")
            commanded[k] = target
            q, res[k] = arm.solve(target, q_prev)
        steps_done = _drive(arm, q_prev, q, k, steps_per_pt, steps_done)
        q_prev = q
        achieved[k] = arm.ee_position()
        q_reached[k], qd_reached[k] = arm.arm_state()
        if writer is not None and (k * dt >= next_frame - 1e-9 or k == n_points - 1):
            writer.capture(arm, achieved[k])
            next_frame += 1.0 / writer.fps
    _hold(arm, q_prev)
    if writer is not None:
        writer.hide_path(arm)
    if own_writer:
        writer.close()
    return ExecutionResult(commanded=commanded, achieved=achieved, q=q_reached, qd=qd_reached, ik_residual=res,
                           ik_failures=int(np.sum(res >= arm.ik_tol)), wall_time=time.perf_counter() - t_start)
