"""Tests of hmmr_bullet.robot.chain: the arm's chain that the physics steps, and the scenery."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from hmmr_bullet.robot import Arm, Baxter, describe
from hmmr_bullet.robot import arm as arm_module
from hmmr_bullet.robot.bullet import p
from hmmr_bullet.robot.chain import _matrix_rpy, _rpy_matrix, split_urdf

MOVABLE = ("revolute", "continuous", "prismatic")


def _joints(xml: str) -> dict[str, str]:
    return {j.get("name"): j.get("type") for j in ET.fromstring(xml).findall("joint")}


def _links(xml: str) -> set[str]:
    return {lk.get("name") for lk in ET.fromstring(xml).findall("link")}


def _full_body(robot) -> tuple[int, int, dict[str, int]]:
    """The uncut URDF in its own client, every joint at the robot's home / hold position."""
    c = p.connect(p.DIRECT)
    body = p.loadURDF(str(robot.urdf_file()), useFixedBase=True, flags=p.URDF_USE_INERTIA_FROM_FILE,
                      physicsClientId=c)
    links = {}
    pose = {**robot.hold, **dict(zip(robot.joints, robot.home))}
    for j in range(p.getNumJoints(body, physicsClientId=c)):
        info = p.getJointInfo(body, j, physicsClientId=c)
        links[info[12].decode()] = j
        if info[2] != p.JOINT_FIXED:
            p.resetJointState(body, j, pose.get(info[1].decode(), 0.0), physicsClientId=c)
    return c, body, links


def _link_poses(c: int, body: int) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    out = {}
    for j in range(p.getNumJoints(body, physicsClientId=c)):
        name = p.getJointInfo(body, j, physicsClientId=c)[12].decode()
        st = p.getLinkState(body, j, computeForwardKinematics=True, physicsClientId=c)
        out[name] = (np.array(st[4]), np.array(p.getMatrixFromQuaternion(st[5])).reshape(3, 3))
    return out


def _assert_same_poses(ours: dict, theirs: dict, atol: float) -> None:
    """Every link of ``ours`` is in ``theirs``, at the same position and orientation."""
    assert set(ours) <= set(theirs)
    for link, (pos, rot) in ours.items():
        np.testing.assert_allclose(pos, theirs[link][0], atol=atol, err_msg=link)
        np.testing.assert_allclose(rot, theirs[link][1], atol=atol, err_msg=link)


@pytest.mark.parametrize("name", ["baxter", "baxter_right"])
def test_baxter_chain_keeps_the_arm_and_what_it_carries(name):
    robot = describe("baxter", "right" if name == "baxter_right" else "left")
    split = split_urdf(robot.urdf_file(), robot.joints, robot.hold)
    side, other = ("right", "left") if name == "baxter_right" else ("left", "right")
    joints = _joints(split.chain)
    assert sorted(n for n, t in joints.items() if t in MOVABLE) == sorted(robot.joints)
    assert robot.ee_link in _links(split.chain)
    assert not any(n.startswith(other) or n.startswith(f"{other[0]}_gripper") for n in joints)
    assert "head_pan" not in joints
    # the fingers ride along, fixed
    assert joints[f"{side[0]}_gripper_l_finger_joint"] == "fixed"
    scenery = ET.fromstring(split.scenery)
    assert not scenery.findall(".//collision")
    assert all(j.get("type") == "fixed" for j in scenery.findall("joint"))
    assert f"{other}_gripper" in _links(split.scenery) and robot.ee_link not in _links(split.scenery)
    # links of both bodies (the torso) are drawn by the chain only
    shared = _links(split.chain) & _links(split.scenery)
    assert "torso" in shared
    assert all(not lk.findall("visual") for lk in scenery.findall("link") if lk.get("name") in shared)


def test_an_arm_only_urdf_is_not_cut():
    iiwa = describe("iiwa")
    assert split_urdf(iiwa.urdf_file(), iiwa.joints, iiwa.hold) is None


@pytest.mark.parametrize("name", ["baxter", "panda"])
def test_chain_link_poses_equal_the_full_robot(name):
    """Every link of the chain (fingers baked in at their hold position: the Panda's at
    0.04 m) sits where the uncut URDF puts it, at random arm poses."""
    robot = describe(name)
    rng = np.random.default_rng(3)
    c, body, full_links = _full_body(robot)
    try:
        with Arm(robot, kinematic=True) as arm:
            assert arm.scenery_body is None  # headless: the chain only
            for _ in range(5):
                q = rng.uniform(arm.lower, arm.upper)
                arm.set_arm(q)
                for k, j in enumerate(arm.arm_joint_indices):
                    p.resetJointState(body, full_links[p.getJointInfo(arm.body, j, physicsClientId=arm.client_id)[12]
                                                       .decode()], q[k], physicsClientId=c)
                _assert_same_poses(_link_poses(arm.client_id, arm.body), _link_poses(c, body), 1e-12)
    finally:
        p.disconnect(c)


def test_scenery_is_the_rest_of_the_robot_at_its_hold_pose():
    """The scenery's links (the other arm baked at its home pose, revolute joints turned
    into fixed origins) sit where the uncut URDF puts them."""
    robot = describe("baxter")
    c, body, _ = _full_body(robot)
    try:
        with Arm(robot, kinematic=True) as arm:
            arm.show_scenery()
            arm.show_scenery()  # idempotent
            assert p.getNumBodies(physicsClientId=arm.client_id) == 2
            ours = _link_poses(arm.client_id, arm.scenery_body)
            assert {"right_gripper", "head", "right_lower_forearm"} <= set(ours)
            _assert_same_poses(ours, _link_poses(c, body), 1e-9)
    finally:
        p.disconnect(c)


def test_rpy_round_trip_including_gimbal_lock():
    rng = np.random.default_rng(0)
    rpys = list(rng.uniform(-np.pi, np.pi, (50, 3))) + [np.array([0.3, np.pi / 2, -0.2]),
                                                         np.array([-1.0, -np.pi / 2, 0.4])]
    for rpy in rpys:
        R = _rpy_matrix(rpy)
        np.testing.assert_allclose(_rpy_matrix(_matrix_rpy(R)), R, atol=1e-12)


def _s_path() -> np.ndarray:
    s = np.linspace(0.0, 1.0, 120)[:, None]
    return np.array([0.6, 0.3, -0.05]) + np.hstack([0.05 * np.sin(2 * np.pi * s), 0.2 * s - 0.1, 0.1 * s])


def test_scenery_does_not_change_the_physics():
    path = _s_path()
    with Baxter("left") as arm:
        first = arm.execute(path, 0.01)
        arm.reset_home()
        arm.show_scenery()
        second = arm.execute(path, 0.01)
    np.testing.assert_array_equal(first.achieved, second.achieved)
    np.testing.assert_array_equal(first.q, second.q)


def test_chain_physics_is_close_to_the_uncut_robot(monkeypatch):
    """Stepping the chain instead of the whole Baxter moves the end effector by a few um
    (PyBullet's solver sees fewer joints; the fixed base keeps the rest from acting on the
    arm); measured 4.4 um at most over the s_shape runs."""
    path = _s_path()
    with Baxter("left") as arm:
        cut = arm.execute(path, 0.01)
    monkeypatch.setattr(arm_module, "_split", lambda urdf, robot: None)
    with Baxter("left") as arm:
        assert p.getNumJoints(arm.body, physicsClientId=arm.client_id) == 39
        whole = arm.execute(path, 0.01)
    gap = np.abs(cut.achieved - whole.achieved).max()
    assert 0.0 < gap < 2e-5
    assert cut.rms_error < 1e-5 and whole.rms_error < 1e-5


def test_video_draws_the_scenery(tmp_path):
    with Baxter("left", kinematic=True) as arm:
        arm.execute(_s_path()[:10], 0.01, video=tmp_path / "run.gif")
        assert arm.scenery_body is not None


def test_a_urdf_whose_joints_loop_is_a_one_line_error(tmp_path):
    """Cutting the chain walks the joint tree: a loop must be an error naming the file, not a hang."""
    from hmmr_bullet.errors import RobotError

    robot = describe("iiwa")
    root = ET.parse(robot.urdf_file()).getroot()
    loop = ET.SubElement(root, "joint", name="back_to_the_base", type="fixed")
    ET.SubElement(loop, "parent", link="lbr_iiwa_link_7")
    ET.SubElement(loop, "child", link="lbr_iiwa_link_0")
    bad = tmp_path / "loop.urdf"
    ET.ElementTree(root).write(bad)
    with pytest.raises(RobotError, match=r"loop\.urdf: the joints form a loop through link"):
        split_urdf(bad, robot.joints, robot.hold)


def test_a_held_joint_without_an_axis_moves_along_x():
    """URDF's default axis is (1, 0, 0); a prismatic axis is used as written (not normalised)."""
    from hmmr_bullet.robot.chain import _fix

    joint = ET.fromstring('<joint name="j" type="prismatic"><origin xyz="0 0 1" rpy="0 0 1.5707963267948966"/>'
                          '</joint>')
    _fix(joint, 0.5)
    assert joint.get("type") == "fixed"
    np.testing.assert_allclose([float(v) for v in joint.find("origin").get("xyz").split()], [0.0, 0.5, 1.0],
                               atol=1e-12)
    joint = ET.fromstring('<joint name="j" type="prismatic"><axis xyz="0 0 2"/></joint>')
    _fix(joint, 0.5)
    assert [float(v) for v in joint.find("origin").get("xyz").split()] == [0.0, 0.0, 1.0]


def test_meshes_are_found_as_pybullet_finds_them(tmp_path, monkeypatch):
    """The Panda laid out as a ROS package (urdf/ beside meshes/, ``package://franka/...``),
    given by a relative path: the cut chain finds every mesh, and loads."""
    import shutil

    panda = describe("panda")
    src = panda.urdf_file().parent
    pkg = tmp_path / "franka"
    shutil.copytree(src / "meshes", pkg / "meshes")
    (pkg / "urdf").mkdir()
    text = panda.urdf_file().read_text().replace("package://meshes/", "package://franka/meshes/")
    (pkg / "urdf" / "panda.urdf").write_text(text)
    monkeypatch.chdir(tmp_path)
    split = split_urdf("franka/urdf/panda.urdf", panda.joints, panda.hold)
    names = [m.get("filename") for m in ET.fromstring(split.chain).iter("mesh")]
    assert names and all(Path(n).is_absolute() and Path(n).is_file() for n in names)
    with Arm(panda, urdf="franka/urdf/panda.urdf", kinematic=True) as arm:
        q, residual = arm.ik(np.array(panda.workspace_centre))
        assert residual < 1e-5


def test_meshes_beside_a_symlinked_urdf_and_far_above_it(tmp_path):
    """As PyBullet: a mesh is looked up beside the URDF as given (a symlink, as colcon's
    --symlink-install makes), and in every folder above it; ``model://`` is stripped too."""
    iiwa = describe("iiwa")  # meshes/link_*.obj beside its URDF
    src = iiwa.urdf_file()
    text = src.read_text().replace('filename="meshes/', 'filename="model://meshes/')
    real = tmp_path / "real" / "iiwa.urdf"
    real.parent.mkdir()
    real.write_text(text)
    link_dir = tmp_path / "install" / "a" / "b" / "c" / "d" / "e" / "f" / "urdf"
    link_dir.mkdir(parents=True)
    (link_dir / "iiwa.urdf").symlink_to(real)
    (tmp_path / "install" / "meshes").symlink_to(src.parent / "meshes")  # seven folders above
    root = ET.parse(link_dir / "iiwa.urdf").getroot()
    from hmmr_bullet.robot.chain import _absolute_files

    _absolute_files(root, link_dir)
    names = [m.get("filename") for m in root.iter("mesh")]
    assert names and all(Path(n).is_absolute() and Path(n).is_file() for n in names), names
    assert all(str(tmp_path / "install" / "meshes") in n for n in names)
