"""The impedance law's arithmetic (:class:`~hmmr_bullet.robot.execution.ImpedanceLaw`),
compiled with numba.

The law runs at every physics step of an impedance-controlled run, on matrices of the arm's
size (7 x 7, 6 x 7): numpy's per-call cost, not the arithmetic, would set its speed. The
formula is the one :class:`~hmmr_bullet.robot.execution.ImpedanceLaw` documents; the tests
compare this with it written in numpy. ``cache=True``: compiled at the first call after an
install (the Makefile warms it), then loaded.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# IEEE semantics as numpy's (no exceptions, no fast-math), as in the rollout loop
_JIT = dict(cache=True, nogil=True, error_model="numpy")


@njit(**_JIT)
def rotation_error(target, quat):
    """The rotation, base frame, axis times angle (rad), that turns the orientation ``quat``
    into ``target`` (quaternions x, y, z, w, (4,) each), the short way round: (3,)."""
    x1, y1, z1, w1 = target[0], target[1], target[2], target[3]
    x2, y2, z2, w2 = -quat[0], -quat[1], -quat[2], quat[3]  # the inverse of quat
    w = w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2
    x = w1 * x2 + w2 * x1 + y1 * z2 - z1 * y2
    y = w1 * y2 + w2 * y1 + z1 * x2 - x1 * z2
    z = w1 * z2 + w2 * z1 + x1 * y2 - y1 * x2
    if w < 0:  # q and -q are one rotation: take the one of angle <= pi
        w, x, y, z = -w, -x, -y, -z
    s = math.sqrt(x * x + y * y + z * z)
    f = 2.0 * math.atan2(s, w) / s if s > 1e-12 else 2.0
    out = np.empty(3)
    out[0], out[1], out[2] = x * f, y * f, z * f
    return out


@njit(**_JIT)
def torques(q, qd, bias, mass, jac, x, quat, targets, gains, friction, limit, pinv_damping, h):
    """The torques (dof,) N m of one physics step (:class:`ImpedanceLaw`'s formula).

    Parameters
    ----------
    q, qd, bias : ndarray, shape (dof,)
        Joint angles (rad), velocities (rad/s), gravity and Coriolis torques (N m).
    mass : ndarray, shape (dof, dof)
    jac : ndarray, shape (6, dof)
        The tool point's Jacobian, linear rows over angular rows.
    x : ndarray, shape (3,)
        m, the tool point.
    quat : ndarray, shape (4,)
        Its orientation (x, y, z, w).
    targets : ndarray, shape (13 + 2 dof,)
        The tool point's target position (3, m), velocity (3, m/s), acceleration (3, m/s^2),
        orientation (4), then the posture's target angles (dof, rad) and velocities (dof, rad/s).
    gains : ndarray, shape (14,)
        Cartesian stiffness (6) and damping (6), null-space stiffness and damping.
    friction : ndarray, shape (dof,)
        N m s/rad, the URDF's joint damping.
    limit : ndarray, shape (dof,)
        N m, the torque limit.
    pinv_damping : float
        Added to ``J J^T``'s diagonal in the null-space projector.
    h : float
        s, the physics step.
    """
    dof = q.shape[0]
    e = np.empty(6)
    e[:3] = targets[0:3] - x
    e[3:] = rotation_error(targets[9:13], quat)
    v = np.zeros(6)
    v[:3] = targets[3:6]
    a = np.zeros(6)
    a[:3] = targets[6:9]
    q_target, qd_target = targets[13:13 + dof], targets[13 + dof:13 + 2 * dof]
    k, d, kn, dn = gains[0:6], gains[6:12], gains[12], gains[13]
    jjt = jac @ jac.T
    for i in range(6):
        jjt[i, i] += pinv_damping
    pinv_t = np.linalg.solve(jjt, jac)  # (6, dof): the damped pseudo-inverse, transposed
    null = np.eye(dof) - jac.T @ pinv_t
    jd = jac.T * d  # (dof, 6): J^T D
    spring = (jac.T * k) @ e + null @ (kn * (q_target - q))
    # the dampers' pull towards the target's velocity, and the target's acceleration fed
    # forward through the mass matrix (the joint acceleration of least norm that gives it)
    reference = jd @ v + null @ (dn * qd_target) + mass @ (pinv_t.T @ a)
    big_b = jd @ jac + dn * null
    for i in range(dof):
        big_b[i, i] += friction[i]
    qd_next = np.linalg.solve(mass + h * big_b, mass @ qd + h * reference)
    tau = bias + spring + reference - big_b @ qd_next
    return np.minimum(np.maximum(tau, -limit), limit)


def warm() -> None:
    """Compile (or load) the law for the shapes every arm gives it."""
    dof = 7
    rng = np.random.default_rng(0)
    jac = rng.normal(size=(6, dof))
    torques(np.zeros(dof), np.zeros(dof), np.zeros(dof), np.eye(dof), jac, np.zeros(3),
            np.array([0.0, 0.0, 0.0, 1.0]), np.zeros(13 + 2 * dof), np.ones(14), np.zeros(dof),
            np.ones(dof), 1e-6, 1.0 / 240.0)
