"""The ``sim`` command's request and plan (experiments/sim.py): the arm and side it runs on,
its folder, a model's recorded arm, the motors and pushes, the closed loop."""

import numpy as np
import pytest

from hmmr_bullet import Scenario
from hmmr_bullet.experiments.arm_runs import scenario_setup


def test_the_other_side_of_baxter_takes_its_own_box_and_names_the_run(scenario_dir):
    """``sim s_shape --arm right``: the box s_shape writes for the left arm gives way to the
    right arm's own (in front of it, y < 0), as for another robot, and the run's folder says
    so; the scenario's own side keeps its table."""
    from hmmr_bullet.experiments.sim import SimPlan, SimRequest

    sc = Scenario.load(scenario_dir / "s_shape.toml")
    assert SimRequest(("hmmr",), model=object()).name is None  # a model run's arm is in its file
    assert scenario_setup(sc, arm="left").wmap.scale == pytest.approx(0.12)
    setup = scenario_setup(sc, arm="right")
    assert setup.robot.name == "baxter_right" and setup.wmap.scale != pytest.approx(0.12)
    np.testing.assert_allclose(setup.wmap.centre, setup.robot.workspace_centre)
    assert setup.wmap.centre[1] < 0 < sc.robot.workspace_centre[1]
    for t in sc.types:
        assert not setup.wmap.outside(setup.wmap.to_world(t.dense(500))).any(), t.name
    names = [SimRequest(("hmmr",), scenario=sc, **kw).name for kw in ({}, {"arm": "left"}, {"arm": "right"},
                                                                       {"robot": "panda"}, {"robot": "baxter"})]
    assert names == ["s_shape", "s_shape", "s_shape-baxter_right", "s_shape-panda", "s_shape"]
    plan = SimPlan(SimRequest(("hmmr",), scenario=sc, arm="right"), sc.name, setup, [], reproduction=object())
    assert plan.name == "s_shape-baxter_right"


def test_a_baxter_model_saved_without_its_side_was_the_left_arm():
    """fit read Baxter's left arm before models kept the side (``arm_`` None): ``--arm right``
    then runs it as on another arm (the right arm's box), ``--arm left`` where it was recorded."""
    from hmmr_bullet.experiments.sim import SimRequest, recorded_on
    from hmmr_bullet.scenario.config import RobotConfig, build, table_defaults

    base = build(RobotConfig, table_defaults("robot"))
    points = np.array([[0.55, 0.25, 0.0], [0.65, 0.35, 0.1]])  # in front of the left arm (m)
    for arm, centre in (("left", (0.6, 0.3, 0.05)), ("right", None), (None, (0.6, 0.3, 0.05))):
        request = SimRequest(("hmmr",), model=object(), arm=arm)
        config = recorded_on(request.robot_config(base), "baxter", points, request, None)
        assert config.arm == (arm or "left")
        if centre is None:
            assert config.workspace_centre is None  # the right arm's own box
        else:
            np.testing.assert_allclose(config.workspace_centre, centre)


def _runs(scenario_dir, closed: bool, kinematic: bool, methods=("hmmr", "calinon", "bcf"), **request):
    from hmmr_bullet.experiments.sim import SimRequest, execute_sim, plan_sim

    sc = Scenario.load(scenario_dir / "s_shape.toml")
    return execute_sim(plan_sim(SimRequest(methods, scenario=sc, kinematic=kinematic, closed_loop=closed, **request)))


def test_closed_loop_with_perfect_tracking_is_the_open_loop_path(scenario_dir):
    # kinematic: the arm is where it is told (to the IK residual), so the policy fed the
    # measured end effector walks the offline path
    open_, closed = (_runs(scenario_dir, c, kinematic=True) for c in (False, True))
    for a, b in zip(open_.runs, closed.runs):
        assert (a.plan.loop, b.plan.loop) == ("open", "closed")
        np.testing.assert_allclose(b.commanded, a.commanded, rtol=0, atol=1e-6)
        np.testing.assert_allclose(b.achieved, a.achieved, rtol=0, atol=1e-6)
    assert {r["loop"] for r in closed.rows} == {"closed"} and {r["loop"] for r in open_.rows} == {"open"}


def test_on_rigid_motors_the_closed_loop_is_the_open_loop_path(scenario_dir):
    """Position control tracks to microns, so the policy fed the measured arm walks the offline
    path on physics too (the IK inside the loop leaves the arm's state alone)."""
    open_, closed = (_runs(scenario_dir, c, kinematic=False, methods=("hmmr",), control="position")
                     for c in (False, True))
    for a, b in zip(open_.runs, closed.runs):
        assert (a.plan.control, b.plan.control) == ("position", "position")
        np.testing.assert_allclose(b.achieved, a.achieved, rtol=0, atol=1e-3)


def test_closed_loop_on_physics_stays_within_10_percent_of_open_loop(scenario_dir):
    """Both loops on the same compliant arm (the closed loop's default motors): per method, the
    RMS against the expected path over the starts (Table 1's mean) within 10 % of open loop."""
    open_, closed = (_runs(scenario_dir, c, kinematic=False, control="impedance") for c in (False, True))
    assert {pl.control for pl in closed.plan.plans} == {"impedance"}
    for a, b in zip(open_.rows, closed.rows):
        assert (a["start"], a["method"]) == (b["start"], b["method"])
        assert b["followed"] == a["followed"]
    for a, b in zip(open_.summary, closed.summary):
        mean = [np.mean([r["rms_expected_m"] for r in res.rows if r["method"] == a["method"]]) for res in (open_, closed)]
        assert mean[1] <= 1.1 * mean[0], (a["method"], mean)
    # the loop is closed: the targets follow the measured arm, not the offline path
    assert max(np.abs(b.commanded - a.commanded).max() for a, b in zip(open_.runs, closed.runs)) > 1e-4


def test_a_pushed_closed_loop_run_of_s_shape_recovers(scenario_dir):
    """hmmr on Baxter, 40 N across the S for 0.3 s at 1.5 s of 4.76: the compliant arm is
    knocked off its target by a centimetre, and the policy, continuing from where the arm is,
    still brings it to its type's goal (measured: 11-12 mm off, ending 0.30 units from the
    goal, the tolerance 0.59)."""
    from hmmr_bullet.experiments.sim import SimRequest, execute_sim, plan_sim
    from hmmr_bullet.robot.push import Push

    sc = Scenario.load(scenario_dir / "s_shape.toml")
    push = Push(1.5, (0.0, 40.0, 0.0), 0.3)
    res = execute_sim(plan_sim(SimRequest(("hmmr",), scenario=sc, closed_loop=True, pushes=(push,))))
    wmap = res.plan.setup.wmap
    for run in res.runs:
        assert (run.plan.control, run.plan.pushes) == ("impedance", (push,))
        off = np.linalg.norm(run.achieved - run.commanded, axis=1)
        window = (run.t > push.at) & (run.t <= push.end + 0.2)  # point k is measured at its time, k dt
        assert off[window].max() > 0.005 and off[window].max() > 3 * off[run.t <= push.at].max()
        goal = sc.expected(sc.type_index(run.plan.followed if run.plan.intended == "any" else run.plan.intended))[-1]
        assert np.linalg.norm(wmap.to_scenario(run.achieved[-1]) - goal) < sc.scoring.completion_tol


def test_the_motors_and_the_pushes_reach_every_plan(scenario_dir, tmp_path):
    """Impedance for closed-loop and pushed runs, position control otherwise, the request's or
    the scenario's choice first; ``[[push]]`` tables are every run's pushes unless the request
    gives its own."""
    from hmmr_bullet.experiments.sim import SimRequest, plan_sim
    from hmmr_bullet.robot.push import Push

    sc = Scenario.load(scenario_dir / "v_shape.toml")

    def controls(**kw):
        return {(pl.control, pl.pushes) for pl in plan_sim(SimRequest(("hmmr",), scenario=sc, **kw)).plans}

    push = Push(0.5, (0.0, 0.0, 20.0), 0.2)
    assert controls() == {("position", ())}
    assert controls(closed_loop=True) == {("impedance", ())}
    assert controls(pushes=(push,)) == {("impedance", (push,))}
    assert controls(closed_loop=True, control="position") == {("position", ())}
    text = (scenario_dir / "v_shape.toml").read_text()
    assert text.count("[robot]\n") == 1
    (tmp_path / "v_pushed.toml").write_text(text.replace("[robot]\n", '[robot]\ncontrol = "impedance"\n')
                                            + '\n[[push]]\nat = 0.5\nforce = [0.0, 0.0, 20.0]\nduration = 0.2\n')
    pushed = Scenario.load(tmp_path / "v_pushed.toml")
    assert (pushed.robot.control, pushed.pushes) == ("impedance", (push,))
    plans = plan_sim(SimRequest(("hmmr",), scenario=pushed)).plans
    assert {(pl.control, pl.pushes) for pl in plans} == {("impedance", (push,))}
    plans = plan_sim(SimRequest(("hmmr",), scenario=pushed, pushes=(), control="position")).plans
    assert {(pl.control, pl.pushes) for pl in plans} == {("position", ())}


def test_a_push_outside_the_runs_is_refused_before_the_fit(scenario_dir, monkeypatch, tmp_path):
    from hmmr_bullet.errors import RobotError, ScenarioError
    from hmmr_bullet.experiments import sim
    from hmmr_bullet.robot.push import Push

    def no_fit(*a, **kw):
        raise AssertionError("fitted before the push was checked")

    monkeypatch.setattr(sim, "run_reproduce", no_fit)
    sc = Scenario.load(scenario_dir / "s_shape.toml")  # 120 points 0.04 s apart: 4.76 s runs
    with pytest.raises(RobotError, match=r"^s_shape\.toml: push #1 .* ends at 5 s, after the run \(4\.76 s long\)"):
        sim.plan_sim(sim.SimRequest(("hmmr",), scenario=sc, pushes=(Push(4.7, (0, 30, 0), 0.3),)))
    late = sc.replace(pushes=(Push(100.0, (0, 30, 0), 0.3),))  # the file's own push
    with pytest.raises(RobotError, match=r"^s_shape\.toml: push #1 .* after the run \(4\.76 s long\)"):
        sim.plan_sim(sim.SimRequest(("hmmr",), scenario=late))
    with pytest.raises(RobotError, match="pushes need physics"):
        sim.plan_sim(sim.SimRequest(("hmmr",), scenario=sc, kinematic=True, pushes=(Push(1, (0, 30, 0), 0.3),)))
    with pytest.raises(RobotError, match="control: expected one of position, impedance"):
        sim.plan_sim(sim.SimRequest(("hmmr",), scenario=sc, control="torque"))
    text = (scenario_dir / "s_shape.toml").read_text()
    for table, words in [("at = 1.0\nforce = [0, 900, 900]\nduration = 0.3", "N is more than 1000 N"),
                         ("at = 1.0\nforce = [0, 9, 9]\nduration = 0.0", "duration: expected a number in \\(0, 60\\], got 0.0$"),
                         ("at = 1.0\nforce = [0, 9]\nduration = 0.3", "force: expected an array of 3 numbers")]:
        with pytest.raises(ScenarioError, match=r"s_shape\.toml: \[\[push\]\] #1 .*" + words):
            (tmp_path / "s_shape.toml").write_text(text + "\n[[push]]\n" + table)
            Scenario.load(tmp_path / "s_shape.toml")  # the package's own TOML reader (tomli on 3.10)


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


@pytest.mark.parametrize("change, message", [
    ({"workspace_size": (0.0, 1.0, 1.0)}, r"^SimRequest: workspace_size: expected an array of 3 numbers, each in \(0, 10\]"),
    ({"workspace_centre": (0.0, 0.0)}, r"^SimRequest: workspace_centre: expected an array of 3 numbers"),
    ({"scale": float("nan")}, r"^SimRequest: scale: expected a number in \[1e-06, 10\], got nan$"),
    ({"time_scale": 0.0}, r"^SimRequest: time_scale: expected a number in \(0, 100\], got 0.0$"),
    ({"plane": "ab"}, r"^SimRequest: plane: expected one of 'xy', 'yz', 'xz', got 'ab'$"),
])
def test_a_request_s_box_is_checked_as_the_robot_keys_it_overrides(change, message):
    """The Python API's requests are checked as the command line's flags and a scenario's
    [robot] table are: one line, before anything runs."""
    from hmmr_bullet.errors import DataError
    from hmmr_bullet.experiments.sim import SimRequest

    with pytest.raises(DataError, match=message):
        SimRequest(("hmmr",), **change)
    box = SimRequest(("hmmr",), workspace_size=np.array([0.2, 0.3, 0.4]), workspace_centre=[np.float64(0.5), 0, 0.2],
                     scale=np.float32(0.25))  # numpy's numbers are numbers
    assert box.workspace_size == (0.2, 0.3, 0.4) and box.workspace_centre == (0.5, 0.0, 0.2) and box.scale == 0.25
    assert all(type(v) is float for v in (*box.workspace_size, *box.workspace_centre, box.scale))
