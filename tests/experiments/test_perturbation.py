"""Perturbation recovery (experiments/perturbation.py): when and where each push goes, and how
a pushed run is scored; the experiment itself runs in the ``pushed_table`` fixture."""

from __future__ import annotations

import numpy as np
import pytest

from hmmr_bullet import Scenario
from hmmr_bullet.experiments import perturbation as pert
from hmmr_bullet.experiments.arm_runs import Plan, Run, scenario_setup


def test_every_closed_loop_condition_and_the_open_loop_subset():
    conds = pert.conditions()
    closed = [c for c in conds if c.loop == "closed"]
    assert {(c.size, c.time) for c in closed} == {(s, t) for s in pert.PUSH_SIZES for t in pert.PUSH_TIMES}
    assert [(c.size, c.time) for c in conds if c.loop == "open"] == list(pert.OPEN_LOOP)
    assert len(set(conds)) == len(conds)


@pytest.mark.parametrize("decision, before, after", [(40, 20, 60), (0, 1, 30), (1, 1, 30), (None, 15, 52)])
def test_a_push_comes_half_way_to_the_decision_and_a_quarter_of_the_rest_after_it(decision, before, after):
    assert pert.push_tick(decision, 120, "before") == before
    assert pert.push_tick(decision, 120, "after") == after


def test_a_push_after_a_late_decision_still_ends_within_the_run():
    # 120 points: the last, tick 119, is the run's end; a push of 8 ticks starts by tick 111
    assert pert.push_tick(115, 120, "after") == 116 and pert.push_tick(115, 120, "after", 8) == 111
    assert pert.push_tick(118, 120, "before", 8) == 59 and pert.push_tick(1, 3, "before", 8) == 1


def test_the_push_is_perpendicular_to_the_motion_towards_the_other_type():
    t = np.linspace(0, 1, 50)[:, None]
    path = np.hstack([t, np.zeros_like(t), np.zeros_like(t)])  # along x
    other = path + np.array([0.3, -0.2, 0.05])
    d = pert.push_direction(path, [other, path + np.array([0.0, 5.0, 0.0])], 20)
    np.testing.assert_allclose(d, np.array([0.0, -0.2, 0.05]) / np.hypot(0.2, 0.05), atol=1e-12)
    # the other type right there: still a unit push across the motion
    d = pert.push_direction(path, [path.copy()], 20)
    assert np.isclose(np.linalg.norm(d), 1.0) and abs(d @ np.array([1.0, 0, 0])) < 1e-12


@pytest.fixture(scope="module")
def v_setup(scenario_dir):
    sc = Scenario.load(scenario_dir / "v_shape.toml")
    return sc, scenario_setup(sc)


def _run(sc, setup, achieved_scenario, expected):
    plan = Plan("unbiased", "hmmr", "any", "right", expected, expected, control=pert.CONTROL)
    w = setup.wmap.to_world(achieved_scenario)
    return Run(plan, np.arange(len(w)) * setup.dt, None, None, w, w, setup.wmap.to_world(expected), 0, 0, 0.0)


def test_a_run_on_its_path_succeeds_and_one_pushed_onto_the_other_type_changed_it(v_setup):
    sc, setup = v_setup
    right, left = sc.type_index("right"), sc.type_index("left")
    expected = sc.expected(right, 120)
    row = pert.score(sc, setup, _run(sc, setup, expected, expected), right, 30)
    assert row["success"] and row["at_goal"] and not row["type_changed"]
    assert row["recovery_s"] == 0.0 and row["extra_length_m"] == pytest.approx(0.0, abs=1e-12)
    # on the right arm until tick 30, then across to the left arm's path: a changed type that
    # ends on a goal, and no success
    x = expected.copy()
    x[30:] = sc.expected(left, 120)[30:]
    row = pert.score(sc, setup, _run(sc, setup, x, expected), right, 30)
    assert row["type_changed"] and row["at_goal"] and not row["success"] and row["followed"] == "left"
    assert row["peak_speed_mps"] > 0 and row["extra_length_m"] > 0


def test_recovery_is_the_time_from_the_push_until_the_arm_is_back_for_good(v_setup):
    sc, setup = v_setup
    k = sc.type_index("right")
    expected = sc.expected(k, 120)
    x = expected.copy()
    off = 3 * sc.scoring.completion_tol
    x[40:50] += np.array([off, 0.0])  # out of tolerance (away from both arms) for ticks 40-49
    row = pert.score(sc, setup, _run(sc, setup, x, expected), k, 38)
    assert row["recovery_s"] == pytest.approx((50 - 38) * setup.dt)
    x[100:] += np.array([off, 0.0])  # away at the end: never back
    row = pert.score(sc, setup, _run(sc, setup, x, expected), k, 38)
    assert row["recovery_s"] is None and not row["success"]


def test_the_peak_speed_is_measured_from_the_push_on(v_setup):
    """Point k is measured at k dt and the push starts at point ``tick``'s time: a fast move
    into point ``tick`` (before the push) is not the push's; the move out of it is."""
    sc, setup = v_setup
    k = sc.type_index("right")
    expected = sc.expected(k, 120)
    x = expected.copy()
    x[38] += np.array([0.5, 0.0])  # a jump into point 38 and back out of it
    before = pert.score(sc, setup, _run(sc, setup, expected, expected), k, 39)["peak_speed_mps"]
    assert pert.score(sc, setup, _run(sc, setup, x, expected), k, 39)["peak_speed_mps"] == pytest.approx(before)
    jump = pert.score(sc, setup, _run(sc, setup, x, expected), k, 38)["peak_speed_mps"]
    assert jump > 3 * before


def test_summaries_count_the_runs_with_wilson_intervals():
    base = {"scenario": "v", "method": "hmmr", "loop": "closed", "size": "small", "time": "before",
            "type_changed": False, "at_goal": True, "recovery_s": 0.5, "peak_speed_mps": 1.0,
            "extra_length_m": 0.1, "push_at_s": 0.2, "decision_s": 0.4}
    rows = [{**base, "seed": s, "success": s < 3} for s in range(4)] + [{**base, "seed": 9, "success": True,
                                                                          "method": "gmm"}]
    (s,) = pert.summarise(rows, "v", ["hmmr"])
    assert (s["n_runs"], s["success_rate"]) == (4, 0.75)
    lo, hi = s["success_ci"]
    assert 0.2 < lo < 0.75 < hi < 1.0


# --- the experiment on the arm (the pushed_table fixture: v_shape, calinon and hmmr, seeds 0-1) ---

def test_every_method_seed_and_condition_is_one_pushed_run(pushed_table):
    from hmmr_bullet.experiments.columns import PERTURBATION_COLUMNS

    res, _, _ = pushed_table
    keys = [(r["seed"], r["method"], r["loop"], r["size"], r["time"]) for r in res.perturbation]
    want = [(s, m, c.loop, c.size, c.time) for s in (0, 1) for m in ("calinon", "hmmr") for c in pert.conditions()]
    assert sorted(keys) == sorted(want)
    assert all(set(r) == set(PERTURBATION_COLUMNS) for r in res.perturbation)


def test_the_pushes_are_sized_on_the_workspace_and_the_free_arm_yields_force_over_stiffness(pushed_table):
    res, _, _ = pushed_table
    pushed = res.pushes["v_shape"]
    sc = res.scenario("v_shape")
    shares = np.array(list(pert.PUSH_SIZES.values()))
    forces = np.array([pushed.forces[s] for s in pert.PUSH_SIZES])
    moved = np.array([pushed.displacement[s] for s in pert.PUSH_SIZES])
    scale = scenario_setup(sc).wmap.scale
    np.testing.assert_allclose(forces, pushed.stiffness * shares * sc.extent * scale, rtol=1e-12)
    # a 0.3 s push on the compliant arm: within a fifth of the held push's F / K, in proportion
    np.testing.assert_allclose(moved, forces / pushed.stiffness, rtol=0.2)
    assert np.all(np.diff(moved) > 0)


def test_a_push_comes_at_its_tick_and_the_decision_orders_the_two_times(pushed_table):
    res, _, _ = pushed_table
    dt = scenario_setup(res.scenario("v_shape")).dt
    for r in res.perturbation:
        tick = round(r["push_at_s"] / dt)
        assert r["push_at_s"] == pytest.approx(tick * dt)
        decision = round(r["decision_s"] / dt)
        if r["time"] == "before":
            assert tick == max(1, decision // 2)
        else:
            assert tick > decision


def test_open_loop_is_pulled_back_to_its_path_and_the_closed_loop_continues_from_where_it_is(pushed_table):
    """The medium push after the decision: the time-indexed path drags the open-loop arm back
    (it ends on the goal); the policy does not, so its path is longer and it ends further off."""
    res, _, _ = pushed_table
    pair = {(r["seed"], r["method"], r["loop"]): r for r in res.perturbation
            if (r["size"], r["time"]) == pert.OPEN_LOOP[0]}
    for (seed, method, loop), r in pair.items():
        if loop == "open":
            assert r["success"] and r["at_goal"] and not r["type_changed"]
            assert pair[(seed, method, "closed")]["extra_length_m"] > r["extra_length_m"]
