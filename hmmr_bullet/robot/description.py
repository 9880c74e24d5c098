"""Robot descriptions: what the package needs to know of an arm, as data.

A :class:`RobotDescription` names the URDF (shipped in ``assets/`` or inside the pybullet
wheel's ``pybullet_data``), the arm joints, the end-effector link, the home pose, a default
workspace box that is reachable with the gripper pointing down, that orientation, and the
motor gains. Baxter (either arm), Franka Panda and KUKA iiwa are three entries of
:data:`ROBOTS`, not three code paths: adding an arm is a description plus a test.
An independent forward kinematics (yourdfpy) checks PyBullet and the exported trajectories.

Units: metres, radians. Cartesian positions are in the frame of the URDF root link, which
sits at the world origin.
"""

from __future__ import annotations

import importlib.resources
import math
import os
import pathlib
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field, fields

import numpy as np

from ..errors import RobotError
from ..filekind import other_kind
from ..limits import BAXTER_SIDES

_JOINT_SUFFIXES = ("s0", "s1", "e0", "e1", "w0", "w1", "w2")

#: The 7 revolute joints of each arm, shoulder to wrist.
ARM_JOINTS: dict[str, tuple[str, ...]] = {
    side: tuple(f"{side}_{s}" for s in _JOINT_SUFFIXES) for side in BAXTER_SIDES
}

#: Untucked home pose (rad), close to Rethink's ``tuck_arms.py`` "untuck" pose: the gripper is in
#: front of the robot, roughly pointing down (left arm: end effector at ~(0.58, 0.18, 0.11) m).
HOME_POSE: dict[str, tuple[float, ...]] = {
    "left": (-0.08, -1.0, -1.19, 1.94, 0.67, 1.03, -0.50),
    "right": (0.08, -1.0, 1.19, 1.94, -0.67, 1.03, 0.50),
}

_URDF_REL = "assets/baxter_urdf/baxter.urdf"


#: The motors' modes (:mod:`hmmr_bullet.robot.execution`): rigid position control, or impedance.
CONTROL_MODES = ("position", "impedance")


@dataclass(frozen=True)
class Impedance:
    """The gains of the arm's impedance mode (:mod:`hmmr_bullet.robot.execution`): a spring and
    a damper at the end effector, in Cartesian space, and a weak posture spring in the null
    space of the end effector's Jacobian.

    Attributes
    ----------
    stiffness : float
        N/m, pulling the tool point towards its target (each axis of the base frame).
    damping : float
        N s/m, on the tool point's velocity relative to the target's.
    rotational_stiffness : float
        N m/rad, turning the gripper towards its target orientation.
    rotational_damping : float
        N m s/rad.
    null_stiffness : float
        N m/rad per joint, towards the IK answer's posture, in the Jacobian's null space only
        (the redundant elbow of a 7-joint arm).
    null_damping : float
        N m s/rad per joint, in the null space.

    Every gain is >= 0; with zero stiffnesses the arm floats, gravity compensated: the
    compliant arm of kinesthetic teaching. The defaults are one set for every arm: 2000 N/m
    holds a 40 N push at 2 cm, a person's shove moves the arm by centimetres and it springs
    back; 250 N s/m damps it near critically (damping ratio 0.8 to 1.5 over the 3 to 12 kg
    the three arms weigh at the tool point) and keeps a closed loop's tool point on its
    controller's velocity.
    """

    stiffness: float = 2000.0
    damping: float = 250.0
    rotational_stiffness: float = 50.0
    rotational_damping: float = 2.0
    null_stiffness: float = 5.0
    null_damping: float = 0.5

    def __post_init__(self):
        for f in fields(self):
            v = getattr(self, f.name)
            try:
                ok = math.isfinite(float(v)) and float(v) >= 0 and not isinstance(v, bool)
            except (TypeError, ValueError):
                ok = False
            if not ok:
                raise RobotError(f"impedance {f.name}: expected a number >= 0, got {v!r}")
            object.__setattr__(self, f.name, float(v))


@dataclass(frozen=True)
class RobotDescription:
    """One arm, as data (see the module docstring).

    Attributes
    ----------
    name : str
        The key in :data:`ROBOTS` (``--robot NAME``, ``[robot] model``).
    title : str
        A human name, for tables and figures.
    urdf : str
        ``"asset:<path>"`` (in ``assets/``) or ``"pybullet_data:<path>"`` (in the pybullet wheel).
    joints : tuple of str
        The arm's revolute joints, base to wrist, in the order of ``q``.
    ee_link : str
        The end-effector link; its frame origin is the tool point.
    home : tuple of float
        Home pose (rad), the start of every run.
    workspace_centre, workspace_size : tuple of float
        The default box (m) that scenario units map into, measured reachable with the gripper
        down (IK residual < 0.1 mm on a grid of the box; ``tests/robot``).
    ee_orientation : tuple of float
        Gripper-down orientation, quaternion (x, y, z, w).
    hold : dict
        Positions (rad or m) that the joints outside the arm are held at (others: 0).
    position_gain, velocity_gain : float
        PyBullet ``POSITION_CONTROL`` gains.
    force_factor : float
        Motor force limit as a multiple of each joint's URDF effort (in impedance mode, the
        torque limit).
    impedance : Impedance
        The gains of the impedance mode.
    """

    name: str
    title: str
    urdf: str
    joints: tuple[str, ...]
    ee_link: str
    home: tuple[float, ...]
    workspace_centre: tuple[float, float, float]
    workspace_size: tuple[float, float, float]
    ee_orientation: tuple[float, float, float, float]
    hold: dict = field(default_factory=dict)
    position_gain: float = 0.3
    velocity_gain: float = 1.0
    force_factor: float = 10.0
    impedance: Impedance = Impedance()

    def urdf_file(self) -> pathlib.Path:
        """The URDF on disk (from any working directory)."""
        where, rel = self.urdf.split(":", 1)
        if where == "asset":
            return urdf_path() if rel == "baxter_urdf/baxter.urdf" else _asset(rel)
        import pybullet_data  # pybullet's own asset folder: only its arms' descriptions read it

        path = pathlib.Path(pybullet_data.getDataPath()) / rel
        if not path.is_file():
            raise RobotError(f"{path}: URDF of {self.title} not found in pybullet_data")
        return path


def _asset(rel: str) -> pathlib.Path:
    here = pathlib.Path(__file__).resolve().parents[2] / "assets" / rel
    if here.is_file():
        return here
    res = importlib.resources.files("hmmr_bullet") / "assets" / rel
    return pathlib.Path(str(res))


def _baxter(side: str) -> RobotDescription:
    other = "right" if side == "left" else "left"
    return RobotDescription(
        name="baxter" if side == "left" else "baxter_right", title=f"Baxter ({side} arm)",
        urdf="asset:baxter_urdf/baxter.urdf", joints=ARM_JOINTS[side], ee_link=f"{side}_gripper",
        home=HOME_POSE[side],
        # in front of the arm (y mirrored for the right arm): the paper's 0.25 x 0.60 x 0.60 m box
        # less 5 cm in y and z, because its far low corner (0.725, 0.60, -0.35) is out of reach
        # with the gripper down; s_shape.toml asks for the paper's box itself
        workspace_centre=(0.60, 0.30 if side == "left" else -0.30, -0.05), workspace_size=(0.25, 0.55, 0.55),
        ee_orientation=(0.0, 1.0, 0.0, 0.0), hold=dict(zip(ARM_JOINTS[other], HOME_POSE[other])))


#: Every arm the package can drive. Baxter's URDF is ours (assets/baxter_urdf); Panda's and
#: iiwa's ship inside the pybullet wheel. Boxes measured with tests/robot/test_robots.py.
ROBOTS: dict[str, RobotDescription] = {d.name: d for d in (
    _baxter("left"),
    _baxter("right"),
    RobotDescription(
        name="panda", title="Franka Panda", urdf="pybullet_data:franka_panda/panda.urdf",
        joints=tuple(f"panda_joint{i}" for i in range(1, 8)), ee_link="panda_grasptarget",
        home=(0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785),  # the "ready" pose, gripper down
        workspace_centre=(0.50, 0.0, 0.30), workspace_size=(0.25, 0.50, 0.40),
        ee_orientation=(1.0, 0.0, 0.0, 0.0), hold={"panda_finger_joint1": 0.04, "panda_finger_joint2": 0.04}),
    RobotDescription(
        name="iiwa", title="KUKA LBR iiwa", urdf="pybullet_data:kuka_iiwa/model.urdf",
        joints=tuple(f"lbr_iiwa_joint_{i}" for i in range(1, 8)), ee_link="lbr_iiwa_link_7",
        home=(0.0, 0.6, 0.0, -1.4, 0.0, 1.1, 0.0),  # flange in front of the base, pointing down
        workspace_centre=(0.55, 0.0, 0.45), workspace_size=(0.25, 0.50, 0.40),
        ee_orientation=(0.0, 1.0, 0.0, 0.0)),
)}


def describe(name: str, arm: str = "left") -> RobotDescription:
    """The description of robot ``name`` (Baxter: ``arm`` picks the side); a one-line
    :class:`RobotError` listing the known robots otherwise."""
    key = "baxter_right" if (name == "baxter" and arm == "right") else name
    if key not in ROBOTS:
        raise RobotError(f"unknown robot {name!r} (known: {', '.join(robot_names())})")
    return ROBOTS[key]


def check_side(robot: str | None, arm: str | None) -> None:
    """``arm`` picks one of Baxter's sides (``--arm``): a one-line :class:`RobotError` for it
    on another robot (``robot``; None: none given), where it would do nothing."""
    if arm is not None and robot != "baxter":
        here = f", and the arm here is {robot}" if robot is not None else ""
        raise RobotError(f"--arm {arm} picks Baxter's side{here}: give --robot baxter with it, or leave --arm out")


def robot_names() -> tuple[str, ...]:
    """The robot names users choose from (Baxter's sides are one robot: ``[robot] arm``)."""
    return tuple(n for n in ROBOTS if n != "baxter_right")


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
    kind = other_kind(path)
    if kind:  # a pipe or a device would be read forever
        raise RobotError(f"{path}: {kind}, not a URDF file")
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
    check_tree(urdf, path)
    return urdf


def check_tree(urdf: "yourdfpy.URDF", path) -> None:  # noqa: F821
    """One :class:`RobotError` line if the joints make a loop: walking it from a link towards the
    root would never end (yourdfpy refuses a link that is the child of two joints)."""
    parent = {j.child: j for j in urdf.robot.joints}
    for link in parent:
        seen = set()
        while link in parent:
            if link in seen:
                raise RobotError(f"{path}: the joints make a loop through link {link!r}; a URDF is a tree")
            seen.add(link)
            link = parent[link].parent


def fk_independent(urdf: "yourdfpy.URDF", robot: RobotDescription, q: np.ndarray,  # noqa: F821
                   base: str | None = None) -> np.ndarray:
    """Forward kinematics by yourdfpy (independent of PyBullet): (7,) rad -> (3,) m position of
    the robot's end-effector link in the URDF's root frame (``base``: another frame)."""
    q = as_vector(q, len(robot.joints), "q")
    urdf.update_cfg({name: float(v) for name, v in zip(robot.joints, q)})
    return np.asarray(urdf.get_transform(robot.ee_link, base or urdf.base_link), dtype=float)[:3, 3].copy()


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
