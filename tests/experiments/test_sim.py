"""A scenario's robot setup (experiments/sim.py): the ``[robot]`` table's scale and box on its
own robot, the chosen robot's default box on another."""

import numpy as np
import pytest

from hmmr_bullet import Scenario
from hmmr_bullet.experiments.sim import scenario_setup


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


def _runs(scenario_dir, closed: bool, kinematic: bool, methods=("hmmr", "calinon", "bcf")):
    from hmmr_bullet.experiments.sim import SimRequest, execute_sim, plan_sim

    sc = Scenario.load(scenario_dir / "s_shape.toml")
    return execute_sim(plan_sim(SimRequest(methods, scenario=sc, kinematic=kinematic, closed_loop=closed)))


def test_closed_loop_with_perfect_tracking_is_the_open_loop_path(scenario_dir):
    # kinematic: the arm is where it is told (to the IK residual), so the policy fed the
    # measured end effector walks the offline path
    open_, closed = (_runs(scenario_dir, c, kinematic=True) for c in (False, True))
    for a, b in zip(open_.runs, closed.runs):
        assert (a.plan.loop, b.plan.loop) == ("open", "closed")
        np.testing.assert_allclose(b.commanded, a.commanded, rtol=0, atol=1e-6)
        np.testing.assert_allclose(b.achieved, a.achieved, rtol=0, atol=1e-6)
    assert {r["loop"] for r in closed.rows} == {"closed"} and {r["loop"] for r in open_.rows} == {"open"}


def test_closed_loop_on_physics_stays_within_10_percent_of_open_loop(scenario_dir):
    open_, closed = (_runs(scenario_dir, c, kinematic=False) for c in (False, True))
    for a, b in zip(open_.rows, closed.rows):
        assert (a["start"], a["method"]) == (b["start"], b["method"])
        assert b["rms_expected_m"] <= 1.1 * a["rms_expected_m"], (a["method"], a["start"])
        assert b["followed"] == a["followed"]
    # the loop is closed: the targets follow the measured arm, not the offline path
    assert max(np.abs(b.commanded - a.commanded).max() for a, b in zip(open_.runs, closed.runs)) > 1e-4


def test_a_scenario_can_ask_for_the_closed_loop(scenario_dir, tmp_path):
    from hmmr_bullet.experiments.sim import SimRequest, plan_sim

    text = (scenario_dir / "s_shape.toml").read_text()
    assert "[robot]" in text
    (tmp_path / "s_closed.toml").write_text(text.replace("[robot]", '[robot]\nloop = "closed"', 1))
    sc = Scenario.load(tmp_path / "s_closed.toml")
    assert sc.robot.loop == "closed"
    plan = plan_sim(SimRequest(("hmmr",), scenario=sc, kinematic=True))
    assert {pl.loop for pl in plan.plans} == {"closed"}


def test_a_saved_model_runs_closed_loop_with_its_own_step(scenario_dir, tmp_path):
    from hmmr_bullet.experiments.reproduce import ModelRequest, fit_scenario
    from hmmr_bullet.experiments.sim import SimRequest, execute_sim, plan_sim

    sc = Scenario.load(scenario_dir / "v_shape.toml")
    _, model = fit_scenario(sc, 0)
    model.save(tmp_path / "v.npz")
    req = ModelRequest(str(tmp_path / "v.npz"), ((1.7, 1.0), (2.3, 1.0)))
    res = [execute_sim(plan_sim(SimRequest(("hmmr",), model=req, kinematic=True, closed_loop=c))) for c in (False, True)]
    assert [r["loop"] for r in res[1].rows] == ["closed", "closed"]
    for a, b in zip(res[0].runs, res[1].runs):  # perfect tracking: the offline path, at the model's dt
        np.testing.assert_allclose(b.commanded, a.commanded, rtol=0, atol=1e-6)
