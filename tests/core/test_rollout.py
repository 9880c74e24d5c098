"""The shared rollout loop: shapes, batching, robustness far from the data."""

import numpy as np
import pytest

from hmmr_bullet import METHODS, DataError, ModelError, Scenario, TrajectoryModel


@pytest.fixture(scope="module")
def model(scenario_dir):
    sc = Scenario.load(scenario_dir / "v_shape.toml")
    d = sc.demonstrations(seed=0)
    return TrajectoryModel(10, random_state=0).fit(d.positions, dt=d.dt, velocities=d.velocities, labels=d.labels)


def test_shapes_for_one_and_many_starts(model):
    roll = model.reproduce(np.array([[1.9, 1.0], [2.1, 1.0]]), method="hmmr", n_steps=100)
    assert roll.x.shape == (2, 100, 2) and roll.xdot.shape == (2, 100, 2)
    assert roll.h.shape == (2, 100, model.n_states_)
    np.testing.assert_allclose(roll.h.sum(-1), 1.0)
    one = model.reproduce(np.array([1.9, 1.0]), method="hmmr", n_steps=100)
    assert one.x.shape == (1, 100, 2)
    np.testing.assert_allclose(one.x[0], roll.x[0], rtol=0, atol=1e-12)  # batching changes nothing
    np.testing.assert_array_equal(roll.x[:, 0], [[1.9, 1.0], [2.1, 1.0]])
    np.testing.assert_array_equal(roll.xdot[:, 0], 0.0)  # starts at rest


@pytest.mark.parametrize("method", METHODS)
def test_starts_30_units_away_give_finite_outputs(model, method):
    rng = np.random.default_rng(7)
    angles = rng.uniform(0, 2 * np.pi, 16)
    starts = np.array([2.0, 4.5]) + 30.0 * np.stack([np.cos(angles), np.sin(angles)], axis=1)
    roll = model.reproduce(starts, method=method, n_steps=100)
    assert np.all(np.isfinite(roll.x)) and np.all(np.isfinite(roll.xdot)) and np.all(np.isfinite(roll.h))


def test_underflow_falls_back_to_gmm_weights_and_is_counted(model):
    # A transition matrix with a dead row: hmmr_eq3 (the literal Eq. 3) from that state has no
    # successor, every weight is -inf, and the step must use gmm weights instead of emitting NaN.
    import copy
    m = copy.deepcopy(model)
    j = int(np.argmax(m.startprob_))
    m.transmat_ = m.transmat_.copy()
    m.transmat_[j] = 0.0
    start = m.means_[j, :2]
    roll = m.reproduce(start, method="hmmr_eq3", n_steps=20)
    assert roll.fallback_steps[0] >= 1
    assert np.all(np.isfinite(roll.x)) and np.all(np.isfinite(roll.h))
    assert model.reproduce(start, method="hmmr_eq3", n_steps=20).fallback_steps[0] == 0


def test_a_forward_variable_that_underflows_falls_back_and_is_counted(model):
    # with no transitions left (a degenerate model) the forward prediction is -inf for every
    # state after the first step: the forward variable that hmmr and hmmr_fwdstar carry
    # falls back to the gmm weights, counted once per step, and nothing is NaN
    import copy
    m = copy.deepcopy(model)
    m.transmat_ = np.zeros_like(m.transmat_)
    for method in ("hmmr", "hmmr_fwdstar"):
        roll = m.reproduce(np.array([2.0, 1.0]), method=method, n_steps=10)
        assert roll.fallback_steps[0] == 9, method
        assert np.all(np.isfinite(roll.h)) and np.allclose(roll.h.sum(-1), 1.0)
        assert model.reproduce(np.array([2.0, 1.0]), method=method, n_steps=10).fallback_steps[0] == 0


def test_bad_inputs(model):
    with pytest.raises(ModelError, match="unknown method 'viterbi'"):
        model.reproduce(np.array([2.0, 1.0]), method="viterbi")
    with pytest.raises(DataError, match=r"expected shape \(2,\) or \(N, 2\)"):
        model.reproduce(np.array([2.0, 1.0, 0.0]))
    with pytest.raises(DataError, match="NaN or inf"):
        model.reproduce(np.array([np.nan, 1.0]))
    with pytest.raises(ModelError, match="not fitted"):
        TrajectoryModel(3).reproduce(np.zeros(2))


def test_constant_gain_and_current_velocity_options_run(model):
    a = model.reproduce(np.array([1.5, 1.0]), method="calinon", gain="constant", kp=80.0)
    b = model.reproduce(np.array([1.5, 1.0]), method="calinon", position_given="current_velocity")
    c = model.reproduce(np.array([1.5, 1.0]), method="calinon")
    assert np.all(np.isfinite(a.x)) and np.all(np.isfinite(b.x))
    assert not np.allclose(a.x, c.x) and not np.allclose(b.x, c.x)


def test_unstable_gains_and_divergence_are_errors_not_nan(model):
    with pytest.raises(ModelError, match="unstable gains"):
        model.reproduce(np.array([2.0, 1.0]), gain="constant", kp=1e6)
    with pytest.raises(ModelError, match="kp_min = 300.0 exceeds kp_max"):
        model.reproduce(np.array([2.0, 1.0]), kp_min=300.0)
    with pytest.raises(ModelError, match="tau must be a finite number > 0"):
        model.reproduce(np.array([2.0, 1.0]), tau=0.0)
    with pytest.raises(DataError, match=r"start points: coordinates up to 1e\+160; at most 1e\+06"):
        model.reproduce(np.array([[2.0, 1.0], [1e160, 1e160]]), method="calinon")
    with pytest.raises(DataError, match="start points: expected numbers"):
        model.reproduce(np.array(["a", "b"]))
