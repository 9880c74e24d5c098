"""The shared rollout loop: shapes, batching, what a path follows, the integration step
itself, and robustness far from the data."""

import numpy as np
import pytest
from scipy.stats import multivariate_normal

from hmmr_bullet import METHODS, DataError, ModelError, Scenario, TrajectoryModel, gaussian_condition
from hmmr_bullet.core import metrics
from hmmr_bullet.core.controller import REGRESSION_RADIUS

ENGINES = ("compiled", "numpy")
#: the engines run the same arithmetic in another order (tests/core/test_kernel.py)
AGREE = 1e-9


@pytest.fixture(scope="module")
def scenario(scenario_dir):
    return Scenario.load(scenario_dir / "v_shape.toml")


@pytest.fixture(scope="module")
def demos(scenario):
    return scenario.demonstrations(seed=0)


@pytest.fixture(scope="module")
def model(demos):
    d = demos
    return TrajectoryModel(10, random_state=0).fit(d.positions, dt=d.dt, velocities=d.velocities, labels=d.labels)


def far_starts(radius: float, n: int = 16) -> np.ndarray:
    """``n`` seeded start points ``radius`` units from the middle of the V (2, 4.5)."""
    angles = np.random.default_rng(7).uniform(0, 2 * np.pi, n)
    return np.array([2.0, 4.5]) + radius * np.stack([np.cos(angles), np.sin(angles)], axis=1)


def assert_engines_agree(model, starts, method, **kw):
    """Both engines from ``starts``: the same path, velocity, activations and fallback counts."""
    a, b = (model.reproduce(starts, method=method, engine=e, **kw) for e in ENGINES)
    np.testing.assert_allclose(a.x, b.x, rtol=AGREE, atol=AGREE * np.abs(b.x).max(), err_msg=method)
    np.testing.assert_allclose(a.xdot, b.xdot, rtol=AGREE, atol=AGREE * np.abs(b.xdot).max(), err_msg=method)
    np.testing.assert_allclose(a.h, b.h, rtol=AGREE, atol=AGREE, err_msg=method)
    np.testing.assert_array_equal(a.fallback_steps, b.fallback_steps, err_msg=method)
    return a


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
def test_from_a_biased_start_the_path_follows_its_type_closer_than_its_demonstrations_do(
        scenario, demos, model, method):
    # the tolerance is the data's own: the mean of the type's demonstrations (4, with iid
    # noise of variance 0.5) lies this far from the noise-free trajectory, RMS over time
    # from the mild starts (0.2 off the common start) gmm, whose weights depend on the
    # position alone, mixes both arms' states for a while (the paper's point): clear ones only
    starts = [s for s in scenario.starts if s.biased and (method != "gmm" or "clear" in s.name)]
    assert len(starts) == (2 if method == "gmm" else 4)
    for s in starts:
        k = scenario.type_index(s.expect)
        expected = scenario.expected(k)
        mean_demo = np.mean([x for x, lab in zip(demos.positions, demos.labels) if lab == k], axis=0)
        tol = metrics.rms(mean_demo, expected)
        assert 0.3 < tol < 0.7  # the data set this test was written for
        roll = assert_engines_agree(model, s.point, method, n_steps=scenario.n_steps)
        assert metrics.rms(roll.x[0], expected) < tol, (s.name, method)
        other = scenario.expected(1 - k)
        assert metrics.rms(roll.x[0], other) > 5 * tol, (s.name, method)  # the other arm of the V
        assert roll.fallback_steps[0] == 0


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("method", METHODS)
def test_position_steps_by_the_new_velocity_semi_implicit_euler(model, method, engine):
    # x_{t+1} = x_t + tau xdot_{t+1}, exactly but for the rounding of the one addition
    # (and of the shift by the state centres' mean that the loop works in)
    starts = np.vstack([[[2.0, 1.0], [1.5, 1.0]], far_starts(100.0, 4)])
    roll = model.reproduce(starts, method=method, n_steps=60, engine=engine)
    step = roll.x[:, 1:] - roll.x[:, :-1]
    ulp = np.finfo(float).eps * (np.abs(roll.x).max() + np.abs(model.means_[:, :2]).max())
    np.testing.assert_allclose(step, roll.tau * roll.xdot[:, 1:], rtol=0, atol=4 * ulp)
    assert np.abs(step).max() > 1e3 * ulp  # the path moves: the relation is not 0 = 0
    np.testing.assert_array_equal(roll.xdot[:, 0], 0.0)
    np.testing.assert_array_equal(roll.x[:, 0], starts)


@pytest.mark.parametrize("engine", ENGINES)
def test_every_step_is_the_controller_of_docs_algorithm_section_4(model, engine):
    # gmm weights with a constant gain, recomputed from the fitted states alone (scipy's
    # densities, the closed-form conditioning, the saturation of docs/algorithm.md section 4),
    # near the data and 100 units away
    kp, D = 80.0, model.n_dim_
    starts = np.vstack([[[2.0, 1.0], [1.5, 1.0], [2.5, 1.0]], far_starts(100.0, 3)])
    roll = model.reproduce(starts, method="gmm", n_steps=40, engine=engine, gain="constant", kp=kp)
    tau, pos, vel = roll.tau, np.arange(D), np.arange(D, 2 * D)
    X = roll.x.reshape(-1, D)
    log_p = np.log(model.weights_) + np.stack(
        [multivariate_normal(m[:D], c[:D, :D]).logpdf(X) for m, c in zip(model.means_, model.covars_)], axis=1)
    h = np.exp(log_p - log_p.max(axis=1, keepdims=True))
    h /= h.sum(axis=1, keepdims=True)
    np.testing.assert_allclose(roll.h.reshape(-1, len(h[0])), h, rtol=0, atol=1e-12)
    states = list(zip(model.means_, model.covars_))
    assert not roll.bound_steps.any()  # every start heads for the data: no step is stopped
    for n in range(len(starts)):
        for t in range(roll.x.shape[1] - 1):
            x, v, w = roll.x[n, t], roll.xdot[n, t], roll.h[n, t]
            # each state's regression term saturates at REGRESSION_RADIUS (Mahalanobis)
            s = [min(1.0, REGRESSION_RADIUS / np.sqrt((x - m[pos]) @ np.linalg.solve(c[:D, :D], x - m[pos])))
                 for m, c in states]
            v_hat = w @ [m[vel] + s_k * (gaussian_condition(m, c, pos, x)[0] - m[vel])
                         for s_k, (m, c) in zip(s, states)]
            x_hat = w @ [gaussian_condition(m, c, vel, v_hat)[0] for m, c in states]
            v_next = v + tau * ((v_hat - v) / tau + kp * (x_hat - x))
            x_next = x + tau * v_next
            scale = max(1.0, np.abs(v_next).max())
            np.testing.assert_allclose(roll.xdot[n, t + 1], v_next, rtol=0, atol=1e-11 * scale, err_msg=f"{n} {t}")
            np.testing.assert_allclose(roll.x[n, t + 1], x_next, rtol=0, atol=1e-12 * max(1.0, np.abs(x).max()))


@pytest.mark.parametrize("method", METHODS)
def test_starts_100_units_away_head_for_the_data_without_falling_back(model, demos, method):
    # every state's log density is below -745 there, where exp() underflows to 0: weights
    # normalised in the log domain stay a distribution, nothing falls back to gmm weights
    # (that takes a rule whose every weight is -inf: the tests below), and every step
    # brings the path closer to the demonstrations
    starts = far_starts(100.0)
    D = model.n_dim_
    log_n = np.stack([multivariate_normal(m[:D], c[:D, :D]).logpdf(starts)
                      for m, c in zip(model.means_, model.covars_)], axis=1)
    assert log_n.max() < -745
    roll = assert_engines_agree(model, starts, method, n_steps=100)
    assert np.all(np.isfinite(roll.x)) and np.all(np.isfinite(roll.xdot))
    assert np.all(roll.h >= 0) and np.allclose(roll.h.sum(-1), 1.0)
    np.testing.assert_array_equal(roll.fallback_steps, 0)
    dist = metrics.nearest_distance(roll.x, np.vstack(demos.positions))  # (N, T)
    assert np.all(np.diff(dist, axis=1) <= 1e-9) and np.all(dist[:, -1] < dist[:, 0] - 1.0)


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
    with pytest.raises(ModelError, match=r"tau must be a number in \[1e-06, 1\]"):
        model.reproduce(np.array([2.0, 1.0]), tau=0.0)
    with pytest.raises(DataError, match=r"^start points: 1e\+160 in sample 1, column 0; at most 1e\+06 \(rescale your units\)$"):
        model.reproduce(np.array([[2.0, 1.0], [1e160, 1e160]]), method="calinon")
    with pytest.raises(DataError, match="start points: expected numbers"):
        model.reproduce(np.array(["a", "b"]))
