"""Decision accuracy on constructed inputs, the first states' duration gap, and the switch
point found on a line wide enough for every seed."""

import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest

from hmmr_bullet import Scenario
from hmmr_bullet.experiments.decision import (decision_row, first_state_gap, line_fit,
                                              summarise_decision)
from hmmr_bullet.experiments.stats import wilson
from hmmr_bullet.experiments.sweep import switch_point


def _model(stay_left=0.9, stay_right=0.95):
    """Four states, two per type; each type starts in its first (pi 0.5/0.5)."""
    A = np.diag([stay_left, 0.9, stay_right, 0.9])
    A[0, 1], A[1, 1], A[2, 3], A[3, 3] = 1 - stay_left, 1.0, 1 - stay_right, 1.0
    return SimpleNamespace(startprob_=np.array([0.5, 0.0, 0.5, 0.0]), transmat_=A,
                           state_types_=np.array([[1.0, 0.0], [1.0, 0.0], [0.0, 1.0], [0.0, 1.0]]))


def test_the_gap_is_the_first_states_expected_durations():
    # 1 / (1 - 0.95) - 1 / (1 - 0.9) = 20 - 10 frames
    assert first_state_gap(_model(), 0, 1) == pytest.approx(10.0)
    assert first_state_gap(_model(), 1, 0) == pytest.approx(-10.0)
    assert first_state_gap(_model(0.98, 0.5), 0, 1) == pytest.approx(2.0 - 50.0)
    assert first_state_gap(SimpleNamespace(state_types_=None), 0, 1) is None
    assert first_state_gap(_model(1.0, 0.5), 0, 1) is None  # a first state that never ends


def test_a_row_counts_each_side_of_the_window(scenario_dir):
    sc = Scenario.load(scenario_dir / "v_shape.toml")  # boundary 2, margin 0.1, window 1.5..2.5
    values = np.round(np.arange(0.5, 3.5 + 1e-9, 0.1), 12)
    _, low, high = sc.sweep.sides(values)
    np.testing.assert_allclose(values[low], [1.5, 1.6, 1.7, 1.8, 1.9])  # 2 - 0.1 itself counts
    np.testing.assert_allclose(values[high], [2.1, 2.2, 2.3, 2.4, 2.5])
    left, right = sc.type_index("left"), sc.type_index("right")
    # right from 1.75 on: two of the five left-side starts go right; outside the window never counts
    types = np.where(values < 1.75, left, right)
    types[values > 3.0] = left
    r = decision_row(sc, "hmmr", values, types, _model())
    assert (r["low_correct"], r["low_starts"], r["high_correct"], r["high_starts"]) == (3, 5, 5, 5)
    assert r["accuracy"] == pytest.approx(0.8) and r["splits"] and r["gap_frames"] == pytest.approx(10.0)
    one = decision_row(sc, "hmmr", values, np.full(len(values), right), _model())
    assert one["accuracy"] == pytest.approx(0.5) and not one["splits"]
    # a change outside the window is no split of it
    outside = np.where(values < 1.2, left, right)
    assert not decision_row(sc, "hmmr", values, outside, _model())["splits"]


def test_the_summary_pools_the_seeds_and_counts_them_as_the_units():
    dec, sweep = [], []
    for seed in range(6):
        correct = 10 if seed < 4 else 5  # seeds 4 and 5: half right
        dec.append({"scenario": "v", "seed": seed, "method": "hmmr", "low_correct": correct, "low_starts": 10,
                    "high_correct": 10, "high_starts": 10, "splits": seed != 5, "gap_frames": float(seed)})
        sweep.append({"scenario": "v", "seed": seed, "method": "hmmr",
                      "switch_at": None if seed == 5 else 1.9 + 0.05 * seed})
    dec.append({**dec[0], "scenario": "other"})  # another scenario's row is left out
    (r,) = summarise_decision(dec, sweep, "v", ["hmmr", "calinon"])  # calinon has no rows: no line
    assert (r["correct"], r["counted"], r["n_seeds"]) == (110, 120, 6)
    assert r["accuracy"] == pytest.approx(110 / 120)
    lo, hi = wilson(110 / 120 * 6, 6)
    assert (r["ci_low"], r["ci_high"]) == (pytest.approx(lo), pytest.approx(hi))
    assert r["ci_low"] < wilson(110, 120)[0]  # wider than an interval over the 120 starts
    assert r["never_split"] == "5" and r["switch_found"] == 5
    assert r["switch_median"] == pytest.approx(2.0)  # 1.9, 1.95, 2.0, 2.05, 2.1
    # switch = 1.9 + 0.05 gap exactly on the 5 seeds with a switch
    assert (r["slope"], r["intercept"], r["r"]) == (pytest.approx(0.05), pytest.approx(1.9), pytest.approx(1.0))
    assert r["per_seed"][5] == (5, 5.0, None)


def test_the_line_needs_three_points_with_spread():
    assert line_fit([1, 2], [3, 4]) == (None, None, None)
    assert line_fit([1, 1, 1], [3, 4, 5]) == (None, None, None)
    slope, intercept, r = line_fit([0, 1, 2, 3], [1.0, 0.5, 0.0, -0.5])
    assert (slope, intercept, r) == (pytest.approx(-0.5), pytest.approx(1.0), pytest.approx(-1.0))


def test_the_wide_line_finds_a_switch_the_papers_window_misses(fitted):
    """v_shape seed 2: hmmr gives the right type across the whole window 1.5..2.5 (the issue's
    measurement), so only the line of the scenario file (0.5..3.5) finds where it switches."""
    sc, _, model = fitted("v_shape", 2)
    coarse = sc.replace(sweep=dataclasses.replace(sc.sweep, step=0.05))
    row, types = switch_point(coarse, model, "hmmr")
    assert row["low_type"] == "left" and row["high_type"] == "right"
    assert 0.5 < row["switch_at"] < 1.5
    window = coarse.replace(sweep=dataclasses.replace(coarse.sweep, first=1.5, last=2.5))
    narrow, narrow_types = switch_point(window, model, "hmmr")
    assert narrow["switch_at"] is None and set(narrow_types) == {coarse.type_index("right")}
    # the first states' gap puts it there: the right arm's first state lasts longer
    gap = first_state_gap(model, sc.type_index("left"), sc.type_index("right"))
    assert gap < -5  # frames: the left arm's first state reaches farther up its arm


def test_the_line_runs_over_more_seeds_than_the_table():
    from hmmr_bullet.errors import DataError
    from hmmr_bullet.experiments.table import TableConfig, check_config

    assert TableConfig(seeds=tuple(range(10))).line_seeds == tuple(range(20))
    assert TableConfig(seeds=(5, 3), sweep_seeds=4).line_seeds == (3, 5, 6, 7)
    assert TableConfig(seeds=tuple(range(30))).line_seeds == tuple(range(30))
    for bad, message in ((0, "sweep seeds: expected an integer in [1, 10000], got 0"),
                         (True, "sweep seeds: expected an integer"), (2.5, "sweep seeds: expected an integer")):
        with pytest.raises(DataError) as e:
            check_config(TableConfig(seeds=(0,), sweep_seeds=bad))
        assert message in str(e.value) and "\n" not in str(e.value)
    with pytest.raises(DataError, match="past the largest seed"):
        check_config(TableConfig(seeds=(2**32 - 2,), sweep_seeds=5))
