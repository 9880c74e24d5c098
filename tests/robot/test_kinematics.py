"""yourdfpy forward kinematics of every arm (robot.kinematics), against PyBullet's own."""

import numpy as np
import pytest

from hmmr_bullet.errors import RobotError
from hmmr_bullet.robot import Arm, describe, robot_names
from hmmr_bullet.robot.kinematics import arm_kinematics, base_link, chain_joints
from hmmr_bullet.robot.description import validate_urdf


@pytest.mark.parametrize("name", robot_names())
def test_joint_states_give_the_positions_pybullet_gives(name):
    desc = describe(name)
    joints, fk = arm_kinematics(desc.urdf_file(), desc.ee_link, desc.joints)
    assert joints == desc.joints
    rng = np.random.default_rng(0)
    with Arm(desc, kinematic=True) as arm:
        q = arm.lower + rng.uniform(0.1, 0.9, (20, arm.dof)) * (arm.upper - arm.lower)
        ours = fk(q)
        theirs = np.array([arm.fk(qk) for qk in q])
    assert np.abs(ours - theirs).max() < 1e-4  # 0.1 mm


@pytest.mark.parametrize("name, link", [*((n, None) for n in robot_names()), ("panda", "panda_leftfinger")])
def test_the_batch_forward_kinematics_is_yourdfpy_s_sample_by_sample(name, link):
    """All samples at once through the chain's transforms, equal to yourdfpy's own forward
    kinematics (``update_cfg``, ``get_transform``) one sample at a time: each arm's end effector,
    and a finger (a prismatic joint)."""
    desc = describe(name)
    link = link or desc.ee_link
    urdf = validate_urdf(desc.urdf_file())
    joints, fk = arm_kinematics(desc.urdf_file(), link, desc.joints if link == desc.ee_link else None)
    q = np.random.default_rng(1).uniform(-2.0, 2.0, (50, len(joints)))
    want = []
    for row in q:
        urdf.update_cfg(dict(zip(joints, row.tolist())))
        want.append(urdf.get_transform(link, urdf.base_link)[:3, 3])
    np.testing.assert_allclose(fk(q), np.array(want), rtol=0, atol=1e-12)


def test_the_chain_and_the_base_of_a_urdf():
    desc = describe("panda")
    urdf = validate_urdf(desc.urdf_file())
    assert chain_joints(urdf, desc.ee_link) == desc.joints  # root to the tool, the fingers left out
    assert base_link(desc.urdf_file()) == "panda_link0"
    with pytest.raises(RobotError, match="no link 'tool0'"):
        chain_joints(urdf, "tool0")
    with pytest.raises(RobotError, match=r"panda\.urdf: no link 'tool0'"):  # the file, for the user's own URDF
        arm_kinematics(desc.urdf_file(), "tool0")


@pytest.mark.filterwarnings("ignore:invalid value encountered in divide:RuntimeWarning")  # yourdfpy's, on loading it
def test_a_joint_along_no_axis_is_one_line(tmp_path):
    urdf = tmp_path / "arm.urdf"
    urdf.write_text("""<robot name="arm">
  <link name="base"/><link name="tip"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="tip"/>
    <axis xyz="0 0 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
</robot>""")
    with pytest.raises(RobotError, match=r"arm\.urdf: joint 'j1' has the axis \[0\.0, 0\.0, 0\.0\]: it moves along nothing"):
        arm_kinematics(urdf, "tip")
