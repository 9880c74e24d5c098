"""Forward kinematics of an arm from its URDF as yourdfpy parses it (no PyBullet): joint angles
in, end-effector positions out, in the URDF's root frame (the arm's base frame), metres. Used
to turn recorded ``/joint_states`` into the Cartesian demonstrations the model learns: every
sample at once through the chain's transforms, where yourdfpy's own forward kinematics updates
its scene one configuration at a time."""

from __future__ import annotations

import os
import pathlib
from collections.abc import Callable

import numpy as np

from ..errors import RobotError
from .description import validate_urdf

MOVING = ("revolute", "continuous", "prismatic")  # the joint types that move


def chain_joints(urdf: "yourdfpy.URDF", ee_link: str, source: str | None = None) -> tuple[str, ...]:  # noqa: F821
    """The moving joints (revolute, prismatic, continuous) from the URDF's root to ``ee_link``,
    root first; ``source``: the URDF's file, for messages (default: the robot's name in it)."""
    links = {lk.name for lk in urdf.robot.links}
    if ee_link not in links:
        raise RobotError(f"{source or urdf.robot.name}: no link {ee_link!r} (links: {', '.join(sorted(links))[:200]})")
    parent_joint = {j.child: j for j in urdf.robot.joints}
    chain, link = [], ee_link
    while link in parent_joint:
        j = parent_joint[link]
        if j.type in MOVING:
            chain.append(j.name)
        link = j.parent
    if not chain:
        raise RobotError(f"{source or urdf.robot.name}: no moving joint between the root and {ee_link!r}")
    return tuple(reversed(chain))


def arm_kinematics(urdf_file: str | os.PathLike, ee_link: str, joints: tuple[str, ...] | None = None
                   ) -> tuple[tuple[str, ...], Callable[[np.ndarray], np.ndarray]]:
    """The arm's joints and its forward kinematics ``fk(q)``: ``(T, n)`` rad -> ``(T, 3)`` m.

    Parameters
    ----------
    urdf_file : path
        The arm's URDF.
    ee_link : str
        The end-effector link.
    joints : tuple of str, optional
        The joints ``q`` holds, in order (default: the moving joints from the root to
        ``ee_link``); every other joint stays at 0.

    Returns
    -------
    joints : tuple of str
    fk : callable
    """
    urdf = validate_urdf(pathlib.Path(urdf_file))
    names = chain_joints(urdf, ee_link, str(urdf_file)) if joints is None else tuple(joints)
    known = {j.name for j in urdf.robot.joints}
    for name in names:
        if name not in known:
            raise RobotError(f"{urdf_file}: no joint {name!r}")
    chain = _chain(urdf, ee_link, str(urdf_file))
    for joint in chain:
        if joint.type in MOVING and joint.axis is not None and not np.linalg.norm(joint.axis) > 0:
            raise RobotError(f"{urdf_file}: joint {joint.name!r} has the axis {np.asarray(joint.axis, dtype=float).tolist()}: it moves along nothing")
    column = {n: i for i, n in enumerate(names)}

    def fk(q: np.ndarray) -> np.ndarray:
        q = np.asarray(q, dtype=float).reshape(-1, len(names))
        M = np.broadcast_to(np.eye(4), (len(q), 4, 4))
        for joint in chain:  # root first: M = M @ origin @ motion(q), for every sample at once
            M = M @ (joint.origin if joint.origin is not None else np.eye(4))
            angle = _joint_value(joint, q, column, urdf)
            if angle is not None:
                M = M @ _motion(joint, angle)
        return np.ascontiguousarray(M[:, :3, 3])

    return names, fk


def _chain(urdf: "yourdfpy.URDF", ee_link: str, source: str) -> list:  # noqa: F821
    """Every joint (fixed ones too) from the URDF's root to ``ee_link``, root first."""
    parent_joint = {j.child: j for j in urdf.robot.joints}
    chain, link = [], ee_link
    while link in parent_joint:
        chain.append(parent_joint[link])
        link = parent_joint[link].parent
    if link != urdf.base_link:
        raise RobotError(f"{source}: {ee_link!r} does not hang from the root link {urdf.base_link!r}")
    return chain[::-1]


def _joint_value(joint, q: np.ndarray, column: dict[str, int], urdf) -> np.ndarray | None:
    """The joint's value (N,) for the samples ``q`` (a mimic joint follows its leader, a joint
    ``q`` does not hold stays at 0); None for a joint that does not move."""
    if joint.type not in MOVING:
        return None
    if joint.mimic is not None:
        leader = joint.mimic.joint
        base = q[:, column[leader]] if leader in column else np.zeros(len(q))
        return joint.mimic.multiplier * base + joint.mimic.offset
    return q[:, column[joint.name]] if joint.name in column else np.zeros(len(q))


def _motion(joint, value: np.ndarray) -> np.ndarray:
    """(N, 4, 4): the joint's motion by ``value`` (N,) along its axis: a rotation (Rodrigues'
    formula) about the axis's direction for a revolute or continuous joint, a translation by
    ``value`` times the axis for a prismatic one (yourdfpy's reading of both)."""
    axis = np.asarray(joint.axis if joint.axis is not None else (1.0, 0.0, 0.0), dtype=float)
    T = np.tile(np.eye(4), (len(value), 1, 1))
    if joint.type == "prismatic":  # along the axis as written, as yourdfpy moves it
        T[:, :3, 3] = value[:, None] * axis
        return T
    axis = axis / np.linalg.norm(axis)  # a rotation about its direction
    K = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    s, c = np.sin(value)[:, None, None], np.cos(value)[:, None, None]
    T[:, :3, :3] = np.eye(3) + s * K + (1.0 - c) * (K @ K)
    return T


def base_link(urdf_file: str | os.PathLike) -> str:
    """The URDF's root link: the frame its Cartesian positions are in."""
    return str(validate_urdf(pathlib.Path(urdf_file)).base_link)
