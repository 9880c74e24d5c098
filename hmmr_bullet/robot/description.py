"""The Baxter description: the URDF shipped in ``assets/baxter_urdf``, the arm joints, the
home pose, and an independent forward kinematics (yourdfpy) to check PyBullet against.

Units: metres, radians. Cartesian positions are in the frame of the URDF root link ``base``,
which sits at the world origin. The end effector is the link ``{arm}_gripper``.
"""

from __future__ import annotations

import importlib.resources
import math
import os
import pathlib
import xml.etree.ElementTree as ET

import numpy as np

from ..errors import RobotError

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


def urdf_path() -> pathlib.Path:
    """Locate the bundled ``assets/baxter_urdf/baxter.urdf`` (works from any cwd).

    Looks first in the source checkout (``<repo>/assets/...``, next to the package directory),
    then inside the installed package (``importlib.resources``). Raises :class:`RobotError` if
    neither exists.
    """
    here = pathlib.Path(__file__).resolve().parents[2] / "assets" / "baxter_urdf" / "baxter.urdf"
    if here.is_file():
        return here
    try:
        res = importlib.resources.files("hmmr_bullet") / _URDF_REL
        if res.is_file():
            return pathlib.Path(str(res))
    except (ModuleNotFoundError, TypeError, OSError):  # pragma: no cover
        pass
    raise RobotError(f"{here}: Baxter URDF not found (also not in the installed package as hmmr_bullet/{_URDF_REL})")


def check_urdf_file(path: pathlib.Path) -> ET.Element:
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
    check_urdf_file(path)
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
    arm = check_arm(arm)
    q = as_vector(q, 7, "q")
    urdf.update_cfg({name: float(v) for name, v in zip(ARM_JOINTS[arm], q)})
    return np.asarray(urdf.get_transform(f"{arm}_gripper", "base"), dtype=float)[:3, 3].copy()


def check_arm(arm: str) -> str:
    """``arm`` if it is 'left' or 'right', else a one-line RobotError."""
    if arm not in ARM_JOINTS:
        raise RobotError(f"arm: expected 'left' or 'right', got {arm!r}")
    return arm


def positive(value, name: str, unit: str) -> float:
    """A finite number > 0, else RobotError naming the value."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise RobotError(f"{name}: expected a positive number ({unit}), got {value!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise RobotError(f"{name}: expected a positive number ({unit}), got {value!r}")
    return v


def as_vector(x, n: int, name: str) -> np.ndarray:
    """``x`` as a finite float vector of shape (n,), else a one-line RobotError naming ``name``."""
    try:
        v = np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        raise RobotError(f"{name}: expected {n} numbers, got {x!r}") from None
    if v.shape != (n,):
        raise RobotError(f"{name}: expected shape ({n},), got {v.shape}")
    if not np.all(np.isfinite(v)):
        raise RobotError(f"{name}: contains NaN/inf: {v.tolist()}")
    return v
