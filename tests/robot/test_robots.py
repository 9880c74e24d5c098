"""Every arm (Baxter, Panda, iiwa) from its description: the registry holds each, and the
default box is reachable with the gripper down. (A saved model run on each arm end to end is
tests/cli/test_robots.py.)"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from hmmr_bullet.robot import ROBOTS, Arm, robot_names

ARMS = robot_names()


def test_the_registry_holds_the_three_arms():
    assert set(ARMS) == {"baxter", "panda", "iiwa"}
    for name in ARMS:
        d = ROBOTS[name]
        assert len(d.joints) == len(d.home) == 7 and d.urdf_file().is_file()


@pytest.mark.parametrize("name", ARMS)
def test_the_default_box_is_reachable_with_the_gripper_down(name):
    """IK residual below 0.1 mm on a 5 x 5 x 5 grid of the default box, each target solved
    from the home pose (the boxes in robot/description.py were chosen this way)."""
    d = ROBOTS[name]
    c, z = np.array(d.workspace_centre), np.array(d.workspace_size)
    grid = [c + (np.array(f) - 0.5) * z for f in itertools.product(np.linspace(0, 1, 5), repeat=3)]
    with Arm(d, kinematic=True) as arm:
        worst = max(arm.ik(t, np.array(d.home))[1] for t in grid)
    assert worst < 1e-4, f"{name}: worst IK residual {worst * 1e3:.3f} mm"
