"""Forward kinematics of an arm from its URDF with yourdfpy (no PyBullet): joint angles in,
end-effector positions out, in the URDF's root frame (the arm's base frame), metres. Used to
turn recorded ``/joint_states`` into the Cartesian demonstrations the model learns."""

from __future__ import annotations

import os
import pathlib
from collections.abc import Callable

import numpy as np

from ..errors import RobotError
from .description import validate_urdf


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
        if j.type in ("revolute", "prismatic", "continuous"):
            chain.append(j.name)
        link = j.parent
    if not chain:
        raise RobotError(f"{urdf.robot.name}: no moving joint between the root and {ee_link!r}")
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

    def fk(q: np.ndarray) -> np.ndarray:
        q = np.asarray(q, dtype=float).reshape(-1, len(names))
        out = np.empty((len(q), 3))
        for k, row in enumerate(q):
            urdf.update_cfg(dict(zip(names, row.tolist())))
            out[k] = urdf.get_transform(ee_link, urdf.base_link)[:3, 3]
        return out

    return names, fk


def base_link(urdf_file: str | os.PathLike) -> str:
    """The URDF's root link: the frame its Cartesian positions are in."""
    return str(validate_urdf(pathlib.Path(urdf_file)).base_link)
