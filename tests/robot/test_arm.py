"""Tests of the simulated Baxter (hmmr_bullet.robot) and its URDF (assets/baxter_urdf)."""

from __future__ import annotations

import importlib.util
import xml.etree.ElementTree as ET

import numpy as np
import pytest

import pybullet  # noqa: F401  (a hard dependency: a broken install must fail here, not skip)
import yourdfpy  # noqa: F401

from hmmr_bullet.robot import (  # noqa: E402
    ARM_JOINTS,
    HOME_POSE,
    Baxter,
    ExecutionResult,
    RobotError,
    urdf_path,
    validate_urdf,
    yourdfpy_fk,
)

# --------------------------------------------------------------------------------------------
# Facts copied from the kinematic table (example-robot-data 6.0.0 baxter_description):
# name, parent, child, origin xyz, origin rpy, lower, upper, velocity, effort, damping; axis 0 0 1
# --------------------------------------------------------------------------------------------
LEFT_ARM_TABLE = [
    ("left_s0", "left_arm_mount", "left_upper_shoulder", (0.055695, 0, 0.011038), (0, 0, 0),
     -1.70168, 1.70168, 1.5, 50, 0.7),
    ("left_s1", "left_upper_shoulder", "left_lower_shoulder", (0.069, 0, 0.27035), (-1.5708, 0, 0),
     -2.147, 1.047, 1.5, 50, 0.7),
    ("left_e0", "left_lower_shoulder", "left_upper_elbow", (0.102, 0, 0), (1.5708, 0, 1.5708),
     -3.05418, 3.05418, 1.5, 50, 0.7),
    ("left_e1", "left_upper_elbow", "left_lower_elbow", (0.069, 0, 0.26242), (-1.5708, -1.5708, 0),
     -0.05, 2.618, 1.5, 50, 0.7),
    ("left_w0", "left_lower_elbow", "left_upper_forearm", (0.10359, 0, 0), (1.5708, 0, 1.5708),
     -3.059, 3.059, 4, 15, 0.7),
    ("left_w1", "left_upper_forearm", "left_lower_forearm", (0.01, 0, 0.2707), (-1.5708, -1.5708, 0),
     -1.5708, 2.094, 4, 15, 0.7),
    ("left_w2", "left_lower_forearm", "left_wrist", (0.115975, 0, 0), (1.5708, 0, 1.5708),
     -3.059, 3.059, 4, 15, 0.7),
]
LEFT_MOUNT = ((0.024645, 0.219645, 0.118588), (0, 0, 0.7854))
RIGHT_MOUNT = ((0.024645, -0.219645, 0.118588), (0, 0, -0.7854))
FIXED_TAIL = [("hand_joint", (0, 0, 0.11355)), ("gripper_base_joint", (0, 0, 0.025)), ("endpoint", (0, 0, 0.1327))]

# Workspace box of the brief (base frame): centre and size along x, y, z
BOX_CENTRE = np.array([0.60, 0.30, -0.05])
BOX_SIZE = np.array([0.25, 0.60, 0.60])


def rpy_matrix(rpy) -> np.ndarray:
    """URDF convention: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p_, y = rpy
    rx = np.array([[1, 0, 0], [0, np.cos(r), -np.sin(r)], [0, np.sin(r), np.cos(r)]])
    ry = np.array([[np.cos(p_), 0, np.sin(p_)], [0, 1, 0], [-np.sin(p_), 0, np.cos(p_)]])
    rz = np.array([[np.cos(y), -np.sin(y), 0], [np.sin(y), np.cos(y), 0], [0, 0, 1]])
    return rz @ ry @ rx


def origin_matrix(xyz, rpy) -> np.ndarray:
    t = np.eye(4)
    t[:3, :3] = rpy_matrix(rpy)
    t[:3, 3] = xyz
    return t


def figure_eight(duration: float = 2.0, dt: float = 0.01) -> np.ndarray:
    """(T, 3) m: a smooth closed 3-D figure-eight inside the workspace box."""
    t = np.arange(0.0, duration + 1e-9, dt)
    w = 2 * np.pi / duration
    c = BOX_CENTRE
    return np.stack([c[0] + 0.08 * np.sin(2 * w * t), c[1] + 0.20 * np.sin(w * t), c[2] + 0.15 * np.cos(w * t)], 1)


@pytest.fixture(scope="module")
def urdf_model():
    return validate_urdf(urdf_path())


@pytest.fixture(scope="module")
def left_kin():
    with Baxter("left", kinematic=True) as robot:
        yield robot


@pytest.fixture(scope="module")
def right_kin():
    with Baxter("right", kinematic=True) as robot:
        yield robot


# ------------------------------------------------------------------------------- URDF
def test_urdf_loads_in_pybullet_direct_and_yourdfpy(urdf_model):
    path = urdf_path()
    assert path.is_file() and path.name == "baxter.urdf"
    cid = pybullet.connect(pybullet.DIRECT)
    try:
        body = pybullet.loadURDF(str(path), useFixedBase=True, flags=pybullet.URDF_USE_INERTIA_FROM_FILE,
                                 physicsClientId=cid)
        names = {pybullet.getJointInfo(body, j, physicsClientId=cid)[1].decode()
                 for j in range(pybullet.getNumJoints(body, physicsClientId=cid))}
    finally:
        pybullet.disconnect(cid)
    expected = {"torso_t0", "pedestal_fixed", "head_pan", "left_torso_arm_mount", "right_torso_arm_mount",
                "left_endpoint", "right_endpoint", "l_gripper_l_finger_joint", "l_gripper_r_finger_joint",
                "r_gripper_l_finger_joint", "r_gripper_r_finger_joint", "left_w0_to_itb_fixed",
                "right_e0_fixed", *ARM_JOINTS["left"], *ARM_JOINTS["right"]}
    assert expected <= names, f"missing in PyBullet: {sorted(expected - names)}"
    assert urdf_model.base_link == "base"
    assert set(urdf_model.actuated_joint_names) == (
        {"head_pan", *ARM_JOINTS["left"], *ARM_JOINTS["right"]}
        | {f"{g}_gripper_{s}_finger_joint" for g in "lr" for s in "lr"}
    )
    for link in ("left_gripper", "right_gripper", "left_upper_elbow_visual", "right_upper_forearm_visual",
                 "left_arm_itb", "l_gripper_l_finger_tip", "r_gripper_r_finger_tip", "pedestal", "head"):
        assert link in urdf_model.link_map, link


def test_urdf_is_primitive_only_and_generator_is_in_sync():
    text = urdf_path().read_text()
    assert "<mesh" not in text
    gen = urdf_path().parent / "make_urdf.py"
    spec = importlib.util.spec_from_file_location("make_urdf", gen)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert mod.build() == text, "baxter.urdf differs from make_urdf.py output: rerun the generator"


def test_tiny_links_have_positive_inertia():
    root = ET.parse(urdf_path()).getroot()
    for link in root.iter("link"):
        inertial = link.find("inertial")
        assert inertial is not None, link.get("name")
        i = inertial.find("inertia")
        diag = [float(i.get(k)) for k in ("ixx", "iyy", "izz")]
        assert min(diag) > 0, f"{link.get('name')}: inertia diagonal {diag}"


def test_left_arm_joints_match_table(urdf_model, left_kin):
    jm = urdf_model.joint_map
    for name, parent, child, xyz, rpy, lo, hi, vel, eff, damp in LEFT_ARM_TABLE:
        j = jm[name]
        assert (j.type, j.parent, j.child) == ("revolute", parent, child), name
        np.testing.assert_allclose(j.origin, origin_matrix(xyz, rpy), atol=1e-12, err_msg=name)
        np.testing.assert_array_equal(j.axis, [0, 0, 1], err_msg=name)
        assert (j.limit.lower, j.limit.upper, j.limit.velocity, j.limit.effort) == (lo, hi, vel, eff), name
        assert float(j.dynamics.damping) == damp, name  # yourdfpy keeps damping as a string
    mount = jm["left_torso_arm_mount"]
    assert (mount.type, mount.parent, mount.child) == ("fixed", "torso", "left_arm_mount")
    np.testing.assert_allclose(mount.origin, origin_matrix(*LEFT_MOUNT), atol=1e-12)
    for suffix, xyz in FIXED_TAIL:
        np.testing.assert_allclose(jm[f"left_{suffix}"].origin, origin_matrix(xyz, (0, 0, 0)), atol=1e-12)
    assert jm["left_endpoint"].child == "left_gripper"

    # the same facts as PyBullet sees them
    p, body, cid = pybullet, left_kin.body_id, left_kin.client_id
    index = {p.getJointInfo(body, j, physicsClientId=cid)[1].decode(): j
             for j in range(p.getNumJoints(body, physicsClientId=cid))}
    for name, _, child, _, _, lo, hi, vel, eff, damp in LEFT_ARM_TABLE:
        info = p.getJointInfo(body, index[name], physicsClientId=cid)
        assert info[2] == p.JOINT_REVOLUTE and info[12].decode() == child, name
        assert (info[8], info[9], info[10], info[11], info[6]) == pytest.approx((lo, hi, eff, vel, damp)), name
        # PyBullet reports the axis in the child's principal-inertia frame: rotate it back
        rot = np.array(p.getMatrixFromQuaternion(p.getDynamicsInfo(body, index[name], physicsClientId=cid)[4]))
        np.testing.assert_allclose(rot.reshape(3, 3) @ np.array(info[13]), [0, 0, 1], atol=1e-6, err_msg=name)
    np.testing.assert_allclose(left_kin.lower, [t[5] for t in LEFT_ARM_TABLE])
    np.testing.assert_allclose(left_kin.upper, [t[6] for t in LEFT_ARM_TABLE])


def test_head_and_fingers(urdf_model):
    jm = urdf_model.joint_map
    head = jm["head_pan"]
    assert (head.type, head.parent, head.child) == ("revolute", "torso", "head")
    np.testing.assert_allclose(head.origin, origin_matrix((0.06, 0, 0.686), (0, 0, 0)))
    assert (head.limit.lower, head.limit.upper, head.limit.velocity, head.limit.effort) == (-1.3963, 1.3963, 1, 0.9)
    for g, side in (("l", "left"), ("r", "right")):
        lf, rf = jm[f"{g}_gripper_l_finger_joint"], jm[f"{g}_gripper_r_finger_joint"]
        assert lf.type == rf.type == "prismatic"
        assert lf.parent == rf.parent == f"{side}_gripper_base_link"
        np.testing.assert_array_equal(lf.axis, [0, 1, 0])
        assert (lf.limit.lower, lf.limit.upper) == (0.0, 0.020833)
        assert (rf.limit.lower, rf.limit.upper) == (-0.020833, 0.0)
        np.testing.assert_allclose(lf.origin[:3, 3], [0, -0.0015, 0.02])
        np.testing.assert_allclose(jm[f"{g}_gripper_l_finger_tip_joint"].origin[:3, 3], [0, 0.01725, 0.1127])


def test_right_arm_mirrors_left(urdf_model, left_kin, right_kin):
    jm = urdf_model.joint_map
    np.testing.assert_allclose(jm["right_torso_arm_mount"].origin, origin_matrix(*RIGHT_MOUNT), atol=1e-12)
    lxyz, lrpy = LEFT_MOUNT
    rxyz, rrpy = RIGHT_MOUNT
    assert rxyz == (lxyz[0], -lxyz[1], lxyz[2]) and rrpy == (lrpy[0], lrpy[1], -lrpy[2])
    below_mount = [t[0][len("left_"):] for t in LEFT_ARM_TABLE] + [s for s, _ in FIXED_TAIL]
    for suffix in below_mount:
        left, right = jm[f"left_{suffix}"], jm[f"right_{suffix}"]
        np.testing.assert_array_equal(left.origin, right.origin, err_msg=suffix)
        assert left.type == right.type
        if left.type == "revolute":
            np.testing.assert_array_equal(left.axis, right.axis)
            assert left.limit == right.limit and left.dynamics == right.dynamics, suffix
    # kinematic mirror: negating s0, e0, w0, w2 mirrors the end effector in y. The URDF writes
    # pi/4 and pi/2 as 0.7854 and 1.5708, so the mirror is exact only to ~1e-5 m.
    mirror = np.array([-1, 1, -1, 1, -1, 1, -1])
    rng = np.random.default_rng(11)
    for _ in range(5):
        q = rng.uniform(left_kin.lower, left_kin.upper)
        pl, pr = left_kin.fk(q), right_kin.fk(mirror * q)
        np.testing.assert_allclose(pr, pl * [1, -1, 1], atol=1e-4)
    assert np.asarray(HOME_POSE["right"]) == pytest.approx(mirror * np.asarray(HOME_POSE["left"]))


def test_fk_pybullet_agrees_with_yourdfpy(urdf_model, left_kin, right_kin):
    rng = np.random.default_rng(20240601)
    worst = 0.0
    for robot in (left_kin, right_kin):
        for _ in range(20):
            q = rng.uniform(robot.lower, robot.upper)
            diff = np.linalg.norm(robot.fk(q) - yourdfpy_fk(urdf_model, robot.arm, q))
            worst = max(worst, diff)
    assert worst < 1e-6, f"PyBullet vs yourdfpy FK differ by up to {worst:.2e} m"


def test_fk_restores_joint_state(left_kin):
    left_kin.reset_home()
    before = left_kin.joint_positions()
    left_kin.fk(np.zeros(7))
    left_kin.ik(np.array([0.6, 0.3, 0.0]))
    np.testing.assert_array_equal(left_kin.joint_positions(), before)


# ------------------------------------------------------------------------------- IK
def test_ik_random_targets_in_workspace_box(left_kin, urdf_model):
    rng = np.random.default_rng(7)
    targets = BOX_CENTRE + (rng.random((100, 3)) - 0.5) * BOX_SIZE
    home = np.asarray(HOME_POSE["left"])
    errors, residuals, qs = [], [], []
    for target in targets:
        q, residual = left_kin.ik(target, q0=home)
        qs.append(q)
        residuals.append(residual)
        errors.append(np.linalg.norm(yourdfpy_fk(urdf_model, "left", q) - target))  # independent FK
    errors, residuals, qs = np.array(errors), np.array(residuals), np.array(qs)
    failures = int(np.sum(residuals >= left_kin.ik_tol))
    msg = (f"IK error over 100 targets: median {np.median(errors):.2e} m, max {errors.max():.2e} m, "
           f"failures (residual >= {left_kin.ik_tol:g} m) {failures}")
    print(msg)
    assert np.median(errors) <= 0.05e-3, msg
    # ~0.03 % of the box (its corner x > 0.70, y > 0.54, z < -0.31 m) is out of reach with the
    # gripper pointing down; a handful of failures in 100 draws would mean a solver problem.
    assert failures <= 2, msg
    np.testing.assert_allclose(errors, residuals, atol=1e-6)  # reported residual is the true error
    assert np.all(qs >= left_kin.lower) and np.all(qs <= left_kin.upper)


def test_ik_reachable_sub_box_has_no_failures(left_kin):
    """The measured fully reachable box: the brief's box with z >= -0.30 m (instead of -0.35)."""
    rng = np.random.default_rng(8)
    lo = BOX_CENTRE - BOX_SIZE / 2
    hi = BOX_CENTRE + BOX_SIZE / 2
    lo[2] = -0.30
    targets = lo + rng.random((100, 3)) * (hi - lo)
    residuals = np.array([left_kin.ik(t, q0=np.asarray(HOME_POSE["left"]))[1] for t in targets])
    assert np.all(residuals < left_kin.ik_tol), f"max residual {residuals.max():.2e} m"


def test_unreachable_target_is_a_failure_not_an_exception(left_kin):
    q, residual = left_kin.ik(np.array([3.0, 0.0, 0.0]))
    assert residual > 1.0  # the arm reaches ~1.3 m from the torso origin at most
    assert np.all(q >= left_kin.lower) and np.all(q <= left_kin.upper)
    left_kin.reset_home()
    path = np.array([[0.60, 0.30, -0.05], [3.0, 0.0, 0.0], [0.60, 0.30, -0.04]])
    result = left_kin.execute(path, dt=0.01)
    assert result.ik_failures == 1
    assert result.ik_residual[1] > 1.0 and result.ik_residual[0] < left_kin.ik_tol


# ------------------------------------------------------------------------------- execution
def test_figure_eight_tracking_in_physics():
    path = figure_eight(2.0, 0.01)
    with Baxter("left") as robot:
        result = robot.execute(path, dt=0.01)
    assert isinstance(result, ExecutionResult)
    assert result.commanded.shape == result.achieved.shape == (len(path), 3)
    assert result.q.shape == (len(path), 7) and result.ik_residual.shape == (len(path),)
    rms = float(np.sqrt(np.mean(np.sum((result.achieved - path) ** 2, axis=1))))
    assert result.ik_failures == 0
    assert rms <= 2e-3, f"tracking RMS {rms * 1e3:.3f} mm"
    assert result.rms_error == pytest.approx(rms)
    assert np.all(result.q >= robot.lower - 1e-3) and np.all(result.q <= robot.upper + 1e-3)


def test_physics_is_deterministic():
    path = figure_eight(0.5, 0.01)
    runs = []
    for _ in range(2):
        with Baxter("left") as robot:
            runs.append(robot.execute(path, dt=0.01))
    np.testing.assert_array_equal(runs[0].achieved, runs[1].achieved)
    np.testing.assert_array_equal(runs[0].q, runs[1].q)


def test_kinematic_execution_hits_the_ik_answers(left_kin):
    path = figure_eight(0.5, 0.01)
    left_kin.reset_home()
    result = left_kin.execute(path, dt=0.01)
    np.testing.assert_allclose(result.error, result.ik_residual, atol=1e-7)
    assert result.error.max() < left_kin.ik_tol
    # the joint velocity of each point is the one that reached it in one path step, as a
    # trajectory controller is given it (not the 0 of a joint that is only set)
    np.testing.assert_array_equal(result.qd[0], 0.0)
    np.testing.assert_allclose(result.qd[1:], np.diff(result.q, axis=0) / 0.01, rtol=1e-9, atol=1e-12)
    assert np.abs(result.qd).max() > 0.1


def test_right_arm_executes(right_kin):
    path = figure_eight(0.5, 0.01) * [1, -1, 1]
    right_kin.reset_home()
    result = right_kin.execute(path, dt=0.01)
    assert result.ik_failures == 0 and result.error.max() < 1e-5


def test_gif_video(tmp_path, left_kin):
    out = tmp_path / "run.gif"
    left_kin.reset_home()
    left_kin.execute(figure_eight(0.3, 0.01), dt=0.01, video=out)
    import imageio.v3 as iio

    frames = iio.imread(out, index=None)
    assert frames.ndim == 4 and frames.shape[0] >= 5 and frames.shape[1:3] == (240, 320)
    assert frames.std() > 1.0  # not a blank image


def test_video_errors(tmp_path, left_kin):
    with pytest.raises(RobotError, match="gif or .mp4"):
        left_kin.execute(figure_eight(0.1), dt=0.01, video=tmp_path / "run.avi")
    if importlib.util.find_spec("imageio_ffmpeg") is None:
        with pytest.raises(RobotError, match="imageio-ffmpeg"):
            left_kin.execute(figure_eight(0.1), dt=0.01, video=tmp_path / "run.mp4")


# ------------------------------------------------------------------------------- errors
def test_missing_urdf_names_the_file(tmp_path):
    missing = tmp_path / "no_such_baxter.urdf"
    with pytest.raises(RobotError, match="no_such_baxter.urdf") as info:
        Baxter(urdf=missing)
    assert "\n" not in str(info.value)
    with pytest.raises(RobotError, match="no_such_baxter.urdf"):
        validate_urdf(missing)


def test_malformed_urdf_names_the_file(tmp_path):
    bad = tmp_path / "broken.urdf"
    bad.write_text("<robot name='x'><link name='base'>")
    for call in (lambda: Baxter(urdf=bad), lambda: validate_urdf(bad)):
        with pytest.raises(RobotError, match="broken.urdf") as info:
            call()
        assert "\n" not in str(info.value)


def test_validate_urdf_rejects_bad_limits(tmp_path):
    text = urdf_path().read_text().replace('lower="-2.147" upper="1.047"', 'lower="1.047" upper="-2.147"', 1)
    bad = tmp_path / "swapped.urdf"
    bad.write_text(text)
    with pytest.raises(RobotError, match="swapped.urdf.*left_s1"):
        validate_urdf(bad)
    nolimit = tmp_path / "nolimit.urdf"
    nolimit.write_text(urdf_path().read_text().replace(
        '<limit lower="-1.3963" upper="1.3963" velocity="1" effort="0.9"/>', ""))
    with pytest.raises(RobotError, match="nolimit.urdf.*head_pan"):
        validate_urdf(nolimit)


def _two_joints(tmp_path, name, parents, children):
    joint = ('<joint name="j{n}" type="revolute"><parent link="{p}"/><child link="{c}"/><axis xyz="0 0 1"/>'
             '<limit lower="-3" upper="3" effort="10" velocity="1"/></joint>')
    path = tmp_path / name
    path.write_text('<robot name="two"><link name="base"/><link name="l1"/><link name="tool"/>'
                    + "".join(joint.format(n=n, p=p, c=c) for n, (p, c) in enumerate(zip(parents, children)))
                    + "</robot>")
    return path


def test_validate_urdf_rejects_joints_that_are_not_a_tree(tmp_path):
    """Walking a loop of joints from the end effector to the root would never end."""
    with pytest.raises(RobotError, match=r"loop\.urdf: the joints make a loop through link '(l1|tool)'; a URDF is a tree$"):
        validate_urdf(_two_joints(tmp_path, "loop.urdf", ("tool", "l1"), ("l1", "tool")))
    assert validate_urdf(_two_joints(tmp_path, "chain.urdf", ("base", "l1"), ("l1", "tool"))).base_link == "base"


def test_bad_inputs_raise_robot_error(left_kin):
    with pytest.raises(RobotError, match="path"):
        left_kin.execute(np.zeros((5, 2)), dt=0.01)
    nan_path = figure_eight(0.1)
    nan_path[3, 1] = np.nan
    with pytest.raises(RobotError, match="point 3"):
        left_kin.execute(nan_path, dt=0.01)
    with pytest.raises(RobotError, match="dt"):
        left_kin.execute(figure_eight(0.1), dt=0.0)
    with pytest.raises(RobotError, match="target"):
        left_kin.ik(np.array([0.6, np.nan, 0.0]))
    with pytest.raises(RobotError, match="q"):
        left_kin.fk(np.zeros(6))
    with pytest.raises(RobotError, match="arm"):
        Baxter("middle")
    assert issubclass(RobotError, ValueError)


def test_urdf_path_from_any_cwd(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    path = urdf_path()
    assert path.is_absolute() and path.is_file()


def test_gui_without_display_is_a_clear_error(monkeypatch):
    import sys

    monkeypatch.setattr(sys, "platform", "linux")  # the DISPLAY check is the X11/Wayland one
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(RobotError, match="display"):
        Baxter(gui=True)


def test_a_closed_loop_follows_its_controller_and_refuses_a_bad_target(left_kin):
    from hmmr_bullet.robot.execution import execute_closed

    start = np.array(left_kin.robot.workspace_centre, dtype=float)
    seen = []

    def step_towards(measured):  # 1 cm along x per tick, from wherever the arm is
        seen.append(measured.copy())
        return measured + [0.01, 0.0, 0.0]

    left_kin.reset_home()
    res = execute_closed(left_kin, step_towards, start, 6, 0.01)
    np.testing.assert_allclose(res.commanded[0], start)
    np.testing.assert_allclose(res.commanded[1:], np.array(seen) + [0.01, 0.0, 0.0])  # from each measurement
    np.testing.assert_allclose(res.achieved[-1], start + [0.05, 0.0, 0.0], atol=1e-4)
    np.testing.assert_allclose(np.array(seen), res.achieved[:-1])  # it was fed what the arm measured
    with pytest.raises(RobotError, match=r"tick 1: the controller gave \[nan, 0.0, 0.0\], not 3 finite numbers"):
        execute_closed(left_kin, lambda m: np.array([np.nan, 0.0, 0.0]), start, 3, 0.01)
    with pytest.raises(RobotError, match="n_points: expected an integer >= 1"):
        execute_closed(left_kin, step_towards, start, 0, 0.01)
