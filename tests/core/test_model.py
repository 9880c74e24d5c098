"""Fitting: initialisation, pruning, honest reports, a lazily built HMM, bad data."""

from dataclasses import replace

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

import numpy as np
import pytest

from hmmr_bullet import DataError, Scenario, TrajectoryModel, savgol_velocity


@pytest.fixture(scope="module")
def v_fit(scenario_dir):
    sc = Scenario.load(scenario_dir / "v_shape.toml")
    demos = sc.demonstrations(seed=0)
    model = TrajectoryModel(10, random_state=0).fit(demos.positions, dt=demos.dt,
                                                     velocities=demos.velocities, labels=demos.labels)
    return sc, demos, model


def test_fit_shapes_and_probabilities(v_fit):
    sc, demos, m = v_fit
    K, D = m.n_states_, 2
    assert m.means_.shape == (K, 2 * D) and m.covars_.shape == (K, 2 * D, 2 * D)
    np.testing.assert_allclose(m.transmat_.sum(1), 1.0)
    np.testing.assert_allclose(m.startprob_.sum(), 1.0)
    np.testing.assert_allclose(m.weights_.sum(), 1.0)
    np.testing.assert_allclose(m.state_types_.sum(1), 1.0)
    assert np.all(np.diff(m.phase_[np.argsort(m.phase_)]) >= 0)
    assert m.dt_ == demos.dt


def test_states_separate_the_two_v_arms(v_fit):
    # most occupancy sits on states owned (> 90 %) by one type: the HMM encodes both arms
    _, _, m = v_fit
    owned = m.state_types_.max(1) > 0.9
    assert m.weights_[owned].sum() > 0.7


def test_fit_report_is_honest(v_fit, scenario_dir):
    _, demos, m = v_fit
    r = m.fit_report_
    assert r.n_iter == len(r.history) <= r.max_iter
    assert r.converged == (r.history[-1] - r.history[-2] < m.tol)
    # with one EM iteration the fit cannot claim convergence (hmmlearn's monitor would)
    one = TrajectoryModel(10, n_iter=1, random_state=0).fit(demos.positions, dt=demos.dt,
                                                            velocities=demos.velocities)
    assert one.fit_report_.n_iter == 1 and not one.fit_report_.converged
    # EM does not decrease the likelihood (beyond rounding)
    assert r.history[-1] >= r.history[0]
    assert np.isfinite(r.log_likelihood)


def test_score_uses_original_units(v_fit):
    _, demos, m = v_fit
    X = np.vstack(demos.features)
    assert m.score(X, lengths=[len(x) for x in demos.positions]) / len(X) == pytest.approx(m.fit_report_.log_likelihood, rel=1e-9)


def test_same_seed_same_model(v_fit):
    _, demos, m = v_fit
    again = TrajectoryModel(10, random_state=0).fit(demos.positions, dt=demos.dt, velocities=demos.velocities)
    np.testing.assert_array_equal(m.means_, again.means_)
    np.testing.assert_array_equal(m.transmat_, again.transmat_)


def test_dead_states_are_pruned():
    # two tight clusters of data and six states: states that own nothing must go
    rng = np.random.default_rng(1)
    t = np.linspace(0, 1, 60)[:, None]
    demos = [np.hstack([t, np.zeros_like(t)]) + rng.normal(0, 0.01, (60, 2)) for _ in range(3)]
    m = TrajectoryModel(40, random_state=0, prune_threshold=0.5).fit(demos, dt=0.01)
    r = m.fit_report_
    assert r.n_states_kept == m.n_states_ == 40 - len(r.pruned)
    assert len(r.pruned) > 0
    assert np.all(m.weights_ >= 0.5 / 40 - 1e-12)
    np.testing.assert_allclose(m.transmat_.sum(1), 1.0)


def test_savgol_velocity_beats_finite_differences_on_noisy_positions():
    rng = np.random.default_rng(2)
    dt = 0.01
    t = np.arange(100) * dt
    clean = np.stack([np.sin(2 * np.pi * t), t], axis=1)
    true_v = np.stack([2 * np.pi * np.cos(2 * np.pi * t), np.ones_like(t)], axis=1)
    noisy = clean + rng.normal(0, 0.01, clean.shape)
    err_sg = np.abs(savgol_velocity(noisy, dt) - true_v).mean()
    err_fd = np.abs(np.gradient(noisy, dt, axis=0) - true_v).mean()
    assert err_sg < 0.5 * err_fd  # measured 0.38 x on this seed


def test_fit_from_positions_only_estimates_velocities(scenario_dir):
    sc = Scenario.load(scenario_dir / "v_shape.toml")
    demos = sc.demonstrations(seed=0)
    m = TrajectoryModel(10, random_state=0).fit(demos.positions, dt=demos.dt)
    assert m.fit_report_.velocities.startswith("savgol")
    roll = m.reproduce(np.array([1.5, 1.0]), method="calinon", n_steps=100)
    assert np.all(np.isfinite(roll.x))


@pytest.mark.parametrize("make, match", [
    (lambda d: [d[0]] + [d[1][:3]], "3 samples, at least 5"),
    (lambda d: [d[0], np.where(np.arange(len(d[1]))[:, None] == 5, np.nan, d[1])], "NaN or inf"),
    (lambda d: [d[0], np.hstack([d[1], d[1][:, :1]])], r"expected shape \(T, 2\)"),
    (lambda d: [], "no demonstrations"),
])
def test_bad_demonstrations_are_rejected_with_a_clear_message(scenario_dir, make, match):
    demos = Scenario.load(scenario_dir / "v_shape.toml").demonstrations(seed=0)
    with pytest.raises(DataError, match=match):
        TrajectoryModel(4, random_state=0).fit(make(demos.positions), dt=0.01)


def test_mismatched_velocities_and_bad_dt(scenario_dir):
    demos = Scenario.load(scenario_dir / "v_shape.toml").demonstrations(seed=0)
    with pytest.raises(DataError, match="velocities have shape"):
        TrajectoryModel(4).fit(demos.positions, dt=0.01, velocities=[v[:-1] for v in demos.velocities])
    with pytest.raises(DataError, match=r"dt must be a time step in \[1e-06, 1\] s"):
        TrajectoryModel(4).fit(demos.positions, dt=float("nan"))
    with pytest.raises(DataError, match="at least"):
        TrajectoryModel(500).fit(demos.positions, dt=0.01)


def test_near_constant_features_do_not_break_the_fit(scenario_dir):
    # noise-free V: the y velocity is constant up to rounding (std ~1e-13)
    sc = Scenario.load(scenario_dir / "v_shape.toml")
    sc = sc.replace(demonstration=replace(sc.demonstration, variance=0.0))
    d = sc.demonstrations(seed=0)
    m = TrajectoryModel(6, random_state=0).fit(d.positions, dt=d.dt, velocities=d.velocities)
    assert np.all(np.isfinite(m.means_)) and np.all(np.linalg.eigvalsh(m.covars_) > 0)
    # planar data recorded in 3-D: z constant
    rng = np.random.default_rng(0)
    t = np.linspace(0, 1, 80)[:, None]
    demos = [np.hstack([t, np.sin(3 * t), np.full_like(t, 0.3)]) + np.hstack([rng.normal(0, 0.01, (80, 2)), np.zeros((80, 1))])
             for _ in range(3)]
    m3 = TrajectoryModel(5, random_state=0).fit(demos, dt=0.01)
    assert np.all(np.isfinite(m3.reproduce(demos[0][0], method="calinon").x))


def test_stopped_reason_matches_the_flag(v_fit):
    r = v_fit[2].fit_report_
    assert (r.stopped == "converged") == r.converged
    assert r.stopped in ("converged", "reached n_iter", "likelihood decreased")


def test_reproduce_defaults_to_the_demonstration_length(v_fit):
    _, demos, m = v_fit
    assert m.reproduce(np.array([2.0, 1.0])).x.shape[1] == len(demos.positions[0])


@pytest.mark.parametrize("kwargs, err, match", [
    ({"dt": "0.01"}, DataError, r"dt must be a time step in \[1e-06, 1\] s"),
    ({"dt": 0.01, "labels": [-1] + [0] * 7}, DataError, "labels: expected one integer >= 0"),
    ({"dt": 0.01, "lengths": [800, 0]}, DataError, "lengths must be positive"),
])
def test_bad_fit_arguments(v_fit, kwargs, err, match):
    _, demos, _ = v_fit
    X = np.vstack(demos.positions) if "lengths" in kwargs else demos.positions
    with pytest.raises(err, match=match):
        TrajectoryModel(4).fit(X, **kwargs)


def test_non_integer_number_of_states(v_fit):
    from hmmr_bullet import ModelError
    _, demos, _ = v_fit
    with pytest.raises(ModelError, match="n_states must be an integer"):
        TrajectoryModel(2.5).fit(demos.positions, dt=0.01)


def _goal_state_speeds(sc, models):
    """Per model and type: |mean velocity| of the state nearest the type's goal, over the
    mean speed of the expected trajectories."""
    D, out = sc.dim, []
    for model in models:
        for t in sc.types:
            i = np.argmin(np.linalg.norm(model.means_[:, :D] - t.at(np.array([1.0]))[0], axis=1))
            out.append(np.linalg.norm(model.means_[i, D:]) / sc.mean_speed)
    return np.array(out)


def _fit(sc, seed):
    demos = sc.demonstrations(seed)
    return TrajectoryModel(**sc.model.estimator_params(), random_state=seed).fit(
        demos.positions, dt=demos.dt, velocities=demos.velocities, labels=demos.labels)


@pytest.mark.parametrize("name", ["m_shape", "v_shape"])
def test_demonstrations_that_end_at_rest_give_a_resting_goal_state(scenario_dir, fitted, name):
    """With the ramp-and-rest end profile the state at the goal has almost no velocity, so
    the goal is an attractor; constant-speed demonstrations leave it at full speed.
    Measured (seeds 0-9): median 1.5 % (m), 3.1 % (V) of the mean speed; 90th percentile 18 %
    and 11 %: now and then a fit merges the rest into the last moving state."""
    sc = Scenario.load(scenario_dir / f"{name}.toml")
    assert np.median(_goal_state_speeds(sc, [fitted(name, seed)[2] for seed in range(6)])) < 0.05
    text = (scenario_dir / f"{name}.toml").read_text().replace('end = "ramp"', 'end = "none"')
    moving = Scenario.from_dict(tomllib.loads(text), source=f"{name}.toml")
    assert np.median(_goal_state_speeds(moving, [_fit(moving, seed) for seed in range(3)])) > 0.5


def test_a_loaded_or_unpickled_model_reproduces_without_hmmlearn(v_fit, tmp_path):
    """hmm_ is built on first use: loading a saved model, or unpickling one in a worker,
    does not import hmmlearn and scikit-learn (~1 s); score() then builds the same HMM."""
    import pickle
    import subprocess
    import sys

    _, _, m = v_fit
    m.save(tmp_path / "m.npz")
    (tmp_path / "m.pkl").write_bytes(pickle.dumps(m))
    code = ("import sys, pickle, numpy as np\n"
            "from hmmr_bullet.core.model import TrajectoryModel\n"
            "a = TrajectoryModel.load('m.npz')\n"
            "b = pickle.loads(open('m.pkl', 'rb').read())\n"
            "for name, k in (('a', a), ('b', b)):\n"
            "    np.save(name + '.npy', k.reproduce(np.array([[0.0, 8.0]]), method='hmmr').x)\n"
            "print('hmmlearn' in sys.modules, 'sklearn' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=tmp_path)
    assert out.stdout.split() == ["False", "False"]  # neither library was imported
    want = m.reproduce(np.array([[0.0, 8.0]]), method="hmmr").x
    for name in ("a", "b"):
        np.testing.assert_array_equal(np.load(tmp_path / f"{name}.npy"), want)
    b = pickle.loads((tmp_path / "m.pkl").read_bytes())
    X = np.random.default_rng(0).normal(size=(20, 4))
    assert b.score(X) == m.score(X)
