"""A scenario's robot setup (experiments/arm_runs.py): the ``[robot]`` table's scale and box on its
own robot, the chosen robot's default box on another."""

import numpy as np
import pytest

from hmmr_bullet import Scenario
from hmmr_bullet.experiments.arm_runs import scenario_setup


def test_s_shape_on_baxter_is_0_12_m_per_scenario_unit(scenario_dir):
    sc = Scenario.load(scenario_dir / "s_shape.toml")
    setup = scenario_setup(sc)
    assert setup.robot.name == "baxter"
    assert setup.wmap.scale == pytest.approx(0.12)
    # one scenario unit along each axis is 0.12 m in the world, in every direction
    unit = setup.wmap.to_world(np.vstack([np.zeros(3), np.eye(3)]))
    np.testing.assert_allclose(np.linalg.norm(unit[1:] - unit[0], axis=1), 0.12, rtol=1e-12)
    for t in sc.types:
        assert not setup.wmap.outside(setup.wmap.to_world(t.dense(500))).any(), t.name


def test_another_robot_ignores_the_scenarios_scale_and_fits_its_own_box(scenario_dir):
    """``sim s_shape --robot panda``: the scale written for Baxter's box gives way to one that
    fits the Panda's default box."""
    sc = Scenario.load(scenario_dir / "s_shape.toml")
    setup = scenario_setup(sc, robot="panda")
    assert setup.robot.name == "panda"
    assert setup.wmap.scale != pytest.approx(0.12)
    np.testing.assert_allclose(setup.wmap.centre, setup.robot.workspace_centre)
    for t in sc.types:
        assert not setup.wmap.outside(setup.wmap.to_world(t.dense(500))).any(), t.name


def test_runs_the_arm_did_not_follow_are_one_note():
    """A [robot] table whose motors cannot follow the path (50 Hz physics, 1 N) gave runs a metre
    off their command with exit 0 and nothing said."""
    from hmmr_bullet.experiments.arm_runs import OFF_COMMAND_M, off_command

    def row(start, rms, pushes=0):
        return {"method": "hmmr", "start": start, "rms_commanded_m": rms, "pushes": pushes}

    assert off_command([row("a", 4e-6), row("b", OFF_COMMAND_M)]) == []
    assert off_command([row("a", 0.777), row("b", 4e-6), row("c", 0.995)], "s_shape, seed 0: ") == [
        "s_shape, seed 0: on 2 of 3 runs (hmmr from a, hmmr from c) the arm was 777-995 mm (RMS) off its commanded "
        "path: the motors did not follow it (raise [robot] sim_rate, max_force or the gains, or run --kinematic)"]
    (note,) = off_command([row(s, 0.05, pushes=1) for s in "abcd"])
    assert note.startswith("on 4 of 4 runs (hmmr from a, hmmr from b, hmmr from c, ...) the arm was 50 mm (RMS)") \
        and note.endswith("(pushes moved it)")


def test_the_camera_keys_apply_with_or_without_a_target():
    """camera_distance, camera_yaw and camera_pitch were read only beside a camera_target:
    without one the video was the same whatever they said."""
    import dataclasses

    from hmmr_bullet.robot.video import Camera

    setup = scenario_setup(Scenario.load("v_shape"))
    framing = Camera.framing(setup.wmap.centre)
    assert setup.camera() == framing  # no key: the camera that frames the arm and its box
    keys = dict(camera_distance=3.0, camera_yaw=10.0, camera_pitch=-60.0)
    cam = dataclasses.replace(setup, config=dataclasses.replace(setup.config, **keys)).camera()
    assert (cam.target, cam.distance, cam.yaw, cam.pitch) == (framing.target, 3.0, 10.0, -60.0)
    aimed = dataclasses.replace(setup, config=dataclasses.replace(setup.config, camera_target=(0.5, 0.0, 0.2))).camera()
    assert aimed == Camera((0.5, 0.0, 0.2))  # a target alone: the camera's own distance and angles
