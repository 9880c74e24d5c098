"""Executing a Cartesian path on an arm: IK along the path, then physics or kinematic playback.

Recording (:mod:`hmmr_bullet.robot.video`) and GUI pacing (:mod:`hmmr_bullet.robot.gui`) are
separate parts that this loop calls; without them it runs headless and flat out.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass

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
    c = arm.client_id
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
    kp, kd = [arm.position_gain] * arm.dof, [arm.velocity_gain] * arm.dof
    for k in range(n_pts):
        if pacer is not None:  # in the window, play at path speed; headless runs go flat out
            pacer.wait(k * dt)
        if arm.kinematic:
            arm.set_arm(q_ik[k])
        else:
            n_steps = max(1, int(round((k + 1) * steps_per_pt)) - steps_done)
            q_from = q_ik[k - 1] if k > 0 else q_ik[0]
            # velocity of the piecewise-linear joint trajectory over the n_steps of this point
            qd_target = ((q_ik[k] - q_from) * (arm.sim_rate / n_steps)).tolist()
            for i in range(n_steps):
                # Desired joint state at the *start* of this physics step, linearly interpolated
                # between IK answers (PyBullet's motor then drives q(t+h) to q*(t) + h*qd*).
                target = q_from + (i / n_steps) * (q_ik[k] - q_from)
                p.setJointMotorControlArray(
                    arm.body_id, arm.arm_joint_indices, p.POSITION_CONTROL,
                    targetPositions=target.tolist(), targetVelocities=qd_target,
                    positionGains=kp, velocityGains=kd, forces=arm.max_force, physicsClientId=c,
                )
                p.stepSimulation(physicsClientId=c)
            steps_done += n_steps
        achieved[k] = arm.ee_position()
        q_reached[k], qd_reached[k] = arm.arm_state()
        if writer is not None and (k * dt >= next_frame - 1e-9 or k == n_pts - 1):
            writer.capture(arm, achieved[k])
            next_frame += 1.0 / writer.fps
    if not arm.kinematic:  # leave the motors holding the last point
        p.setJointMotorControlArray(
            arm.body_id, arm.arm_joint_indices, p.POSITION_CONTROL, targetPositions=q_ik[-1].tolist(),
            targetVelocities=[0.0] * arm.dof, positionGains=kp, velocityGains=kd,
            forces=arm.max_force, physicsClientId=c,
        )
    if writer is not None:
        writer.hide_path(arm)
    if own_writer:
        writer.close()
    return ExecutionResult(
        commanded=path, achieved=achieved, q=q_reached, qd=qd_reached, ik_residual=res,
        ik_failures=failures, wall_time=time.perf_counter() - t_start,
    )
