"""What the physics simulates: the arm's own chain, cut out of the robot's URDF.

A robot's URDF holds more than the arm that follows a path: Baxter has a second arm, a head
and grippers (19 movable joints for 7 that move). With a fixed base and no self-collision
(PyBullet's default), the links off the arm's chain cannot push on it, yet PyBullet steps
every one of them, and the physics step of the whole Baxter costs several times that of the
arm alone (docs/algorithm.md section 6; the figures in docs/performance.md).
:func:`split_urdf` therefore cuts the URDF in two:

- the **chain**: the links from the root to the arm's first joint, and everything the arm
  carries; the arm's joints stay movable, every other joint becomes fixed at the position
  the robot holds it at (Baxter's fingers, the Panda's at 0.04 m);
- the **scenery**: the rest of the robot, every joint fixed at its hold position, without
  collision shapes, a static body drawn in the GUI and in videos so the robot looks whole.

Only the geometry of the joints' origins changes; link inertias, limits and visuals are copied.
"""

from __future__ import annotations

import math
import pathlib
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np

from ..errors import RobotError

_MOVABLE = ("revolute", "continuous", "prismatic")


@dataclass(frozen=True)
class SplitUrdf:
    """The two URDF texts of :func:`split_urdf`; ``scenery`` is None when nothing is left over."""

    chain: str
    scenery: str | None


def _floats(text: str | None, default: tuple[float, ...]) -> np.ndarray:
    return np.array(default if text is None else [float(v) for v in text.split()], dtype=float)


def _rpy_matrix(rpy: np.ndarray) -> np.ndarray:
    """URDF's fixed-axis roll-pitch-yaw: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    (cr, cp, cy), (sr, sp, sy) = np.cos(rpy), np.sin(rpy)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def _matrix_rpy(R: np.ndarray) -> np.ndarray:
    pitch = math.atan2(-R[2, 0], math.hypot(R[0, 0], R[1, 0]))
    if math.cos(pitch) < 1e-12:  # gimbal lock: roll and yaw share one axis, put it all in yaw
        return np.array([0.0, pitch, math.atan2(-R[0, 1], R[1, 1])])
    return np.array([math.atan2(R[2, 1], R[2, 2]), pitch, math.atan2(R[1, 0], R[0, 0])])


def _axis_matrix(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation by ``angle`` about the unit ``axis`` (Rodrigues)."""
    k = axis / np.linalg.norm(axis)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * (K @ K)


def _fix(joint: ET.Element, q: float) -> None:
    """Make ``joint`` fixed with its child where it is at position ``q`` (rad or m)."""
    kind = joint.get("type")
    axis_el = joint.find("axis")
    axis = _floats(None if axis_el is None else axis_el.get("xyz"), (1.0, 0.0, 0.0))  # URDF's default: x
    joint.set("type", "fixed")
    for tag in ("axis", "limit", "dynamics", "mimic", "safety_controller", "calibration"):
        for el in joint.findall(tag):
            joint.remove(el)
    if q == 0.0:  # the child frame is the joint origin itself: nothing to move
        return
    origin = joint.find("origin")
    if origin is None:
        origin = ET.SubElement(joint, "origin")
    xyz = _floats(origin.get("xyz"), (0.0, 0.0, 0.0))
    rpy = _floats(origin.get("rpy"), (0.0, 0.0, 0.0))
    R = _rpy_matrix(rpy)
    if kind == "prismatic":  # along the axis as written (PyBullet does not normalise it)
        xyz = xyz + R @ axis * q
    else:
        rpy = _matrix_rpy(R @ _axis_matrix(axis, q))
    origin.set("xyz", " ".join(repr(float(v)) for v in xyz))
    origin.set("rpy", " ".join(repr(float(v)) for v in rpy))


def _absolute_files(root: ET.Element, base: pathlib.Path) -> None:
    """Mesh and texture file names made absolute, found where PyBullet looks for them, so the
    cut URDFs load from a temporary folder: a name (``package://`` or ``model://`` stripped)
    relative to the working directory, then to the original URDF's folder and each folder
    above it (a ROS package: ``package://pkg/...`` from its parent). A name found nowhere is
    left as it is."""
    folders = [pathlib.Path.cwd(), base, *base.parents]
    for el in list(root.iter("mesh")) + list(root.iter("texture")):
        name = el.get("filename")
        if not name:
            continue
        for scheme in ("package://", "model://"):
            if name.startswith(scheme):
                name = name[len(scheme):]
        if pathlib.Path(name).is_absolute() or "://" in name:
            continue
        for folder in folders:
            try:
                found = (folder / name).is_file()
            except OSError:  # unreadable folder, name too long: not there
                found = False
            if found:
                el.set("filename", str((folder / name).absolute()))
                break


def split_urdf(path: str | pathlib.Path, joints: tuple[str, ...], hold: dict[str, float]) -> SplitUrdf | None:
    """Cut the URDF at ``path`` into the arm's chain and the scenery (module docstring).

    Parameters
    ----------
    path : str or Path
        The robot's URDF.
    joints : tuple of str
        The arm's joints, base to wrist (they stay movable).
    hold : dict
        Positions (rad or m) of the joints that become fixed; others are fixed at 0.

    Returns
    -------
    SplitUrdf or None
        None when the URDF is already just the arm, or has planar or floating joints (load it
        as it is).
    """
    path = pathlib.Path(path).absolute()  # not resolve(): PyBullet looks beside a symlink, not its target
    root = ET.parse(path).getroot()
    js = root.findall("joint")
    by_child = {j.find("child").get("link"): j for j in js if j.find("child") is not None}
    children: dict[str, list[str]] = {}
    for j in js:
        if j.find("parent") is not None and j.find("child") is not None:
            children.setdefault(j.find("parent").get("link"), []).append(j.find("child").get("link"))
    first = next((j for j in js if j.get("name") == joints[0]), None)
    if first is None:
        raise RobotError(f"{path}: joint {joints[0]!r} missing")
    # the links the arm hangs from (root .. the first joint's parent), then what it carries
    ancestors, link = [], first.find("parent").get("link")
    while True:
        if link in ancestors:
            raise RobotError(f"{path}: the joints form a loop through link {link!r}")
        ancestors.append(link)
        if link not in by_child:
            break
        link = by_child[link].find("parent").get("link")
    carried, stack = set(), [first.find("child").get("link")]
    while stack:
        link = stack.pop()
        if link in carried:
            raise RobotError(f"{path}: the joints form a loop through link {link!r}")
        carried.add(link)
        stack.extend(children.get(link, []))
    chain_links = set(ancestors) | carried
    all_links = {lk.get("name") for lk in root.findall("link")}
    movable_outside = [j for j in js if j.get("type") in _MOVABLE and j.get("name") not in joints]
    if chain_links == all_links and not movable_outside:
        return None
    if any(j.get("type") in ("planar", "floating") for j in js):  # not bakeable here: load it whole
        return None
    _absolute_files(root, path.parent)

    def cut(keep: set[str], *, drawn_only: bool, hidden: set[str] = frozenset()) -> str:
        doc = ET.fromstring(ET.tostring(root))
        for lk in doc.findall("link"):
            if lk.get("name") not in keep:
                doc.remove(lk)
            elif drawn_only:  # scenery: no collisions; links the chain draws are not drawn twice
                for tag in ("collision",) + (("visual",) if lk.get("name") in hidden else ()):
                    for el in lk.findall(tag):
                        lk.remove(el)
        for j in doc.findall("joint"):
            child = j.find("child").get("link")
            if child not in keep or j.find("parent").get("link") not in keep:
                doc.remove(j)
            elif j.get("type") in _MOVABLE and (drawn_only or j.get("name") not in joints):
                _fix(j, float(hold.get(j.get("name"), 0.0)))
        return ET.tostring(doc, encoding="unicode")

    rest = all_links - carried
    scenery = cut(rest, drawn_only=True, hidden=set(ancestors)) if rest - set(ancestors) else None
    return SplitUrdf(chain=cut(chain_links, drawn_only=False), scenery=scenery)
