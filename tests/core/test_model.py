"""Fitting: initialisation, pruning, honest reports, a lazily built HMM, bad data."""

import types
from dataclasses import replace

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

import numpy as np
import pytest

from hmmr_bullet import DataError, ModelError, Scenario, TrajectoryModel, savgol_velocity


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
    # plain Python numbers, so the report reads as numbers (numpy 2 shows np.float64(...))
    assert all(type(v) is float for v in [r.log_likelihood, *r.history, *r.restarts]), repr(r)[:200]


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
    from hmmr_bullet import FitWarning

    with pytest.warns(FitWarning, match="40 states have"):  # 40 states on 180 samples, on purpose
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


@pytest.mark.parametrize("window", [1, 2, 4, 200])
def test_a_velocity_window_is_odd_and_at_least_3(window):
    """One sample differentiates nothing (a window of 1 gave zero velocities), and an even
    window has no centre: each is one line, not a silent change."""
    x = np.stack([np.linspace(0, 1, 50)] * 2, axis=1)
    with pytest.raises(DataError, match=rf"^velocity window {window}: give an odd number of samples from 3"):
        savgol_velocity(x, 0.01, window)
    np.testing.assert_allclose(savgol_velocity(x, 0.01, 3), 1 / 49 / 0.01, rtol=1e-9)  # a line's slope


@pytest.mark.parametrize("window", [1, 4])
def test_the_window_rule_holds_wherever_a_window_is_given(scenario_dir, window):
    """The rule lives in the parameter table: ``fit`` refuses a bad window even when it would
    not use it (velocities given), as it refuses every other bad hyper-parameter, and a
    scenario file refuses it on load."""
    from hmmr_bullet import ScenarioError

    d = Scenario.load(scenario_dir / "v_shape.toml").demonstrations(seed=0)
    with pytest.raises(ModelError, match=rf"^velocity_window {window}: give an odd number of samples from 3"):
        TrajectoryModel(4, velocity_window=window).fit(d.positions, dt=d.dt, velocities=d.velocities)
    text = (scenario_dir / "v_shape.toml").read_text().replace("n_states = 10", f"n_states = 10\nvelocity_window = {window}")
    with pytest.raises(ScenarioError, match=r"^v\.toml: \[model\] velocity_window: give an odd number"):
        Scenario.from_dict(tomllib.loads(text), source="v.toml")


@pytest.mark.parametrize("x, dt, match", [
    (np.zeros((2, 2)), 0.01, r"positions: expected shape \(T, D\) with T >= 5, got \(2, 2\)"),
    (np.zeros(50), 0.01, r"positions: expected shape \(T, D\) with T >= 5, got \(50,\)"),
    (np.zeros((50, 2)), 0.0, "dt must be a positive number of seconds, got 0.0"),
    (np.zeros((50, 2)), -0.01, "dt must be a positive number of seconds, got -0.01"),
])
def test_savgol_velocity_refuses_what_it_cannot_differentiate(x, dt, match):
    """Two samples gave zero velocities and a negative step flipped their sign, silently."""
    with pytest.raises(DataError, match=match):
        savgol_velocity(x, dt)


def test_labels_number_the_types_from_0(scenario_dir):
    """A label is a type index: one past the number of demonstrations names a type no
    demonstration can have (a dataset's id as a label made fit allocate a matrix of that size)."""
    d = Scenario.load(scenario_dir / "v_shape.toml").demonstrations(seed=0)
    n = len(d.positions)
    labels = np.where(d.labels == 1, 10**6, 0)
    with pytest.raises(DataError, match=rf"^labels: type 1000000 among {n} demonstrations; number the types 0 to {n - 1}"):
        TrajectoryModel(4).fit(d.positions, dt=d.dt, labels=labels)
    m = TrajectoryModel(4, random_state=0).fit(d.positions, dt=d.dt, velocities=d.velocities,
                                               labels=np.where(d.labels == 1, 2, 0))  # a gap is a type without demos
    assert m.state_types_.shape == (4, 3) and np.all(m.state_types_[:, 1] == 0)


def test_lengths_must_agree_with_demonstrations_given_split(scenario_dir):
    """lengths splits one concatenated array; beside a list or a 3-D array it may only repeat
    what they hold (a contradicting one was ignored)."""
    d = Scenario.load(scenario_dir / "v_shape.toml").demonstrations(seed=0)
    n, T = len(d.positions), len(d.positions[0])
    with pytest.raises(DataError, match=rf"^positions: lengths \[60, 60, 60, 60, 60, 60, '...'\] disagree with "
                                         rf"the {n} arrays given"):
        TrajectoryModel(4).fit(d.positions, dt=d.dt, lengths=[60] * 2 * n)
    with pytest.raises(DataError, match=r"^positions: lengths \[7, 7, 7\] disagree"):
        TrajectoryModel(4).fit(np.stack(d.positions), dt=d.dt, lengths=[7] * 3)
    a = TrajectoryModel(4, random_state=0).fit(d.positions, dt=d.dt, velocities=d.velocities, lengths=[T] * n)
    b = TrajectoryModel(4, random_state=0).fit(d.positions, dt=d.dt, velocities=d.velocities)
    np.testing.assert_array_equal(a.means_, b.means_)


def test_fit_from_positions_only_estimates_velocities(scenario_dir):
    sc = Scenario.load(scenario_dir / "v_shape.toml")
    demos = sc.demonstrations(seed=0)
    m = TrajectoryModel(10, random_state=0).fit(demos.positions, dt=demos.dt)
    assert m.fit_report_.velocities.startswith("savgol")
    roll = m.reproduce(np.array([1.5, 1.0]), method="calinon", n_steps=100)
    assert np.all(np.isfinite(roll.x))


@pytest.mark.parametrize("n_states, n_features", [(1, 2), (7, 4), (60, 4), (12, 6)])
def test_free_parameters_are_hmmlearn_s_count_for_the_hmm_em_fits(n_states, n_features):
    # hmmlearn's own line on them is dropped (core/em.py): ours must count what it counted
    from hmmr_bullet.core.em import free_parameters, gaussian_hmm

    hmm = gaussian_hmm(n_components=n_states, covariance_type="full", params="stmc", init_params="")
    hmm.n_features = n_features
    per_param = hmm._get_n_fit_scalars_per_param()
    assert free_parameters(n_states, n_features) == sum(per_param[p] for p in hmm.params)


def test_more_free_parameters_than_numbers_is_one_fit_warning(caplog):
    """Two 2-D demonstrations of 20 samples hold 160 numbers of [x, xdot]: 7 full-covariance
    states have 146 free parameters, 8 have 175. The fit of 8 says so once, as our warning
    (not hmmlearn's log line once per EM run); the fit of 7 says nothing."""
    import logging
    import warnings

    from hmmr_bullet import FitWarning

    rng = np.random.default_rng(0)
    X = [np.cumsum(rng.normal(size=(20, 2)), 0) for _ in range(2)]
    V = [rng.normal(size=(20, 2)) for _ in range(2)]
    caplog.set_level(logging.WARNING, logger="hmmlearn")
    with pytest.warns(FitWarning) as said:
        TrajectoryModel(8, n_init=2, random_state=0).fit(X, dt=0.1, velocities=V)
    assert [str(w.message) for w in said if w.category is FitWarning] == [
        "8 states have 175 free parameters, more than the 160 numbers of the demonstrations (40 samples of 4): "
        "the states fit their noise; fewer states (n_states) or more demonstrations generalise better"]
    assert not [r for r in caplog.records if "free scalar parameters" in r.getMessage()]
    with warnings.catch_warnings():
        warnings.simplefilter("error", FitWarning)
        TrajectoryModel(7, random_state=0).fit(X, dt=0.1, velocities=V)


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


def test_a_held_direction_is_reported_and_widened_to_the_motion():
    # a planar task in a tilted plane of 3-D: the recordings never move along its normal n
    rng = np.random.default_rng(1)
    n = np.array([0.0, 0.6, 0.8])
    e1, e2 = np.array([1.0, 0.0, 0.0]), np.cross(n, [1.0, 0.0, 0.0])
    t = np.linspace(0, 1, 100)[:, None]
    demos = [0.2 * t * e1 + 0.05 * np.sin(3 * t + k) * e2 + 0.002 * k * n + rng.normal(0, 1e-3, (100, 1)) * e1
             for k in range(4)]
    m = TrajectoryModel(6, random_state=0).fit(demos, dt=0.01)
    u = np.asarray(m.fit_report_.held_directions)
    assert u.shape == (1, 3) and abs(u[0] @ n) > 1 - 1e-6
    assert m.fit_report_.held(["x", "y", "z"]) == ["(0.00, 0.60, 0.80)"]  # not an axis: named by its vector
    within = np.vstack([d - d.mean(0) for d in demos])
    motion = np.linalg.svd(within / np.sqrt(len(within)), compute_uv=False)[0]
    spread = np.einsum("i,kij,j->k", n, m.covars_[:, :3, :3], n)
    assert np.all(spread >= motion**2 * (1 - 1e-9))  # every state at least the motion's spread along n
    # in millimetres, the same direction and the same model in its own units
    mm = TrajectoryModel(6, random_state=0).fit([1000 * d for d in demos], dt=0.01)
    np.testing.assert_allclose(mm.fit_report_.held_directions, m.fit_report_.held_directions, atol=1e-9)
    np.testing.assert_allclose(mm.means_[:, :3], 1000 * m.means_[:, :3], rtol=1e-7, atol=1e-9)


# 1e-17: what a spline through still samples leaves; 3e-8: a compliant arm held still, recorded
@pytest.mark.parametrize("rounding", [0.0, 1e-17, 3e-8])
def test_positions_that_never_move_are_refused(rounding):
    rng = np.random.default_rng(0)
    still = [np.zeros((20, 2)) + [0.1, 0.2] + k + rounding * rng.standard_normal((20, 2)) for k in range(3)]
    with pytest.raises(DataError, match="the positions do not move within any demonstration"):
        TrajectoryModel(2, random_state=0).fit(still, dt=0.01)


def test_a_small_motion_far_from_the_origin_is_motion():
    """0.3 units 10^5 units out (what the CSVs' digits keep): fitted, not refused as still."""
    t = np.linspace(0, 1, 30)[:, None]
    demos = [1e5 + np.hstack([0.3 * t, 0.1 * k + 0.2 * t ** 2]) for k in range(3)]
    m = TrajectoryModel(2, random_state=0).fit(demos, dt=0.01)
    assert m.n_states_ >= 1 and np.all(np.abs(m.means_[:, :2] - 1e5) < 1)


def test_the_fit_records_the_demonstrations_box(v_fit):
    _, demos, model = v_fit
    pos = np.vstack(demos.positions)
    np.testing.assert_array_equal(model.bounds_, [pos.min(0), pos.max(0)])
    assert model.fit_report_.held_directions == []  # both axes of the V move


def test_stopped_reason_matches_the_flag(v_fit):
    r = v_fit[2].fit_report_
    assert (r.stopped == "converged") == r.converged
    assert r.stopped in ("converged", "reached n_iter", "likelihood decreased")


def test_state_distance_is_the_mahalanobis_distance_to_the_nearest_state(v_fit):
    _, _, m = v_fit
    D = m.n_dim_
    mu, S = m.means_[:, :D], m.covars_[:, :D, :D]
    X = np.vstack([mu, mu[0] + 3.0 * np.random.default_rng(0).normal(size=(20, D))])
    ref = np.array([min(np.sqrt((x - mu[k]) @ np.linalg.solve(S[k], x - mu[k])) for k in range(len(mu))) for x in X])
    np.testing.assert_allclose(m.state_distance(X), ref, rtol=1e-10, atol=1e-12)
    assert np.all(m.state_distance(mu) < 1e-12)  # each centre is its own state's


def test_reproduce_defaults_to_the_demonstration_length(v_fit):
    _, demos, m = v_fit
    assert m.reproduce(np.array([2.0, 1.0])).x.shape[1] == len(demos.positions[0])


def test_demonstrations_longer_than_a_reproduction_can_be_are_refused_with_the_step_that_fits(tmp_path):
    """6 s at 1 kHz: the default reproduction (the median length) would exceed the bound of
    steps, and no saved model could be loaded; the time step the message names fits."""
    from hmmr_bullet.limits import MAX_STEPS

    def arcs(dt):
        t = np.arange(0.0, 6.0 + dt / 2, dt)
        return [np.column_stack([np.cos(np.pi * t / 6), sign * np.sin(np.pi * t / 6)]) for sign in (1.0, -1.0)]

    with pytest.raises(DataError, match=r"median length is 6,001 samples at dt = 0\.001 s, .* at most 5,000 steps: "
                                        r"resample them to a time step of at least 0\.0013 s") as e:
        TrajectoryModel(3, random_state=0).fit(arcs(0.001), dt=0.001)
    assert "\n" not in str(e.value)
    m = TrajectoryModel(3, n_iter=10, random_state=0).fit(arcs(0.0013), dt=0.0013)
    assert m.n_steps_ <= MAX_STEPS
    m.save(tmp_path / "m.npz")
    assert TrajectoryModel.load(tmp_path / "m.npz").n_steps_ == m.n_steps_
    # 600 s at 10 Hz: the step that would fit is too coarse to integrate; shorter demonstrations
    slow = [np.column_stack([np.cos(t), np.sin(t)]) for t in [np.linspace(0, 3, 6001)] * 2]
    with pytest.raises(DataError, match=r"median length is 6,001 samples at dt = 0\.1 s, .*: cut them into "
                                        r"shorter demonstrations$"):
        TrajectoryModel(3, random_state=0).fit(slow, dt=0.1)


@pytest.mark.parametrize("kwargs, err, match", [
    ({"dt": "0.01"}, DataError, r"dt must be a number of seconds, got '0.01' \(a str\)"),
    ({"dt": 0.01, "labels": [-1] + [0] * 7}, DataError, "labels: expected one integer >= 0"),
    ({"dt": 0.01, "lengths": [800, 0]}, DataError, "lengths must be positive"),
])
def test_bad_fit_arguments(v_fit, kwargs, err, match):
    _, demos, _ = v_fit
    X = np.vstack(demos.positions) if "lengths" in kwargs else demos.positions
    with pytest.raises(err, match=match):
        TrajectoryModel(4).fit(X, **kwargs)


@pytest.mark.parametrize("call, match", [
    # lengths: whole numbers or refused, never cut (120.5 fitted as 120, silently)
    (lambda m, P, X: TrajectoryModel(4).fit(np.vstack(P), 0.01, lengths=[120.5] * 8),
     r"^positions: lengths must be a list of whole numbers of samples, got \[120.5, "),
    (lambda m, P, X: TrajectoryModel(4).fit(np.vstack(P), 0.01, lengths=[None, 960]), r"got \[None, 960\]$"),
    (lambda m, P, X: m.score(X, lengths=[120.7] * 8), r"^X \(\[x, xdot\] samples\): lengths must be a list of whole"),
    (lambda m, P, X: m.predict(X, lengths="abc"), r"lengths must be a list of whole numbers of samples, got 'abc'$"),
    (lambda m, P, X: m.score(X, lengths=[2**62] * 4 + [960]),  # the int64 sum wrapped to 960: 4 sequences of 0 rows
     r"lengths up to 4.61e\+18 samples; a demonstration has at most 10,000,000$"),
    (lambda m, P, X: m.score(X, lengths=["480", "480"]), r"lengths must be a list of whole numbers of samples, got \['480'"),
    (lambda m, P, X: m.score(X, lengths=[True] * 960), r"lengths must be a list of whole numbers of samples, got \[True"),
    # what is not a set of demonstrations
    (lambda m, P, X: TrajectoryModel(4).fit(None, 0.01),
     r"^positions: expected an \(n_samples, D\) array or a list of \(T, D\) arrays, got None$"),
    (lambda m, P, X: TrajectoryModel(4).fit(np.vstack(P)[:, 0], 0.01),
     r"got shape \(960,\) \(one coordinate is one column: X.reshape\(-1, 1\)\)$"),
    (lambda m, P, X: TrajectoryModel(4).fit([p[:, 0] for p in P], 0.01),
     r"^demonstration 0: expected shape \(T, D\), got \(120,\) \(one coordinate is one column"),
    (lambda m, P, X: TrajectoryModel(4).fit(P, np.complex128(0.01)), r"^dt must be a number of seconds, got"),
    (lambda m, P, X: TrajectoryModel(4).fit(P, 0.01, velocities=0.0),
     r"^velocities: expected an \(n_samples, D\) array or a list"),
    # arguments of another type
    (lambda m, P, X: m.reproduce(P[0][0], method=["hmmr"]), r"^unknown method \['hmmr'\] \(known: gmm,"),
    (lambda m, P, X: m.reproduce(P[0][0], record_h="no"), r"^record_h must be True or False, got 'no'$"),
    (lambda m, P, X: m.save(3), r"^save: expected a file path \(str or pathlib.Path\), got 3$"),
    (lambda m, P, X: TrajectoryModel.load(None), r"^load: expected a file path \(str or pathlib.Path\), got None$"),
], ids=["fit-lengths-half", "fit-lengths-none", "score-lengths", "predict-lengths", "score-lengths-huge",
        "score-lengths-strings", "score-lengths-bools", "fit-none", "fit-1d-array",
        "fit-1d-demos", "fit-complex-dt", "fit-velocities-number", "method-list", "record_h", "save-int", "load-none"])
def test_api_arguments_of_the_wrong_kind_are_one_line(v_fit, call, match):
    """Found by a read of the Python API: each was a raw TypeError from numpy or pathlib, a
    failure deep in hmmlearn, or silently truncated lengths."""
    _, demos, m = v_fit
    X = np.hstack([np.vstack(demos.positions), np.vstack(demos.velocities)])
    with pytest.raises((DataError, ModelError), match=match) as e:
        call(m, demos.positions, X)
    assert "\n" not in str(e.value)


def test_whole_lengths_given_as_floats_and_scikit_learns_checks(v_fit):
    """lengths of 120.0 are 120 samples (score and predict pass them to hmmlearn as integers);
    scikit-learn's own utilities know whether a model is fitted."""
    from sklearn.base import clone
    from sklearn.exceptions import NotFittedError as SklearnNotFitted
    from sklearn.utils.validation import check_is_fitted

    _, demos, m = v_fit
    X = np.hstack([np.vstack(demos.positions), np.vstack(demos.velocities)])
    lengths = [len(p) for p in demos.positions]
    assert m.score(X, lengths=[float(n) for n in lengths]) == m.score(X, lengths=lengths)
    np.testing.assert_array_equal(m.predict(X, lengths=np.array(lengths, float)), m.predict(X, lengths=lengths))
    check_is_fitted(m)
    with pytest.raises(SklearnNotFitted):
        check_is_fitted(clone(m))
    with pytest.raises(ModelError, match="not fitted"):  # and an AttributeError: hasattr says False
        clone(m).hmm_
    assert not hasattr(clone(m), "hmm_")


def test_the_fit_report_names_the_window_each_demonstration_got(v_fit):
    """A window longer than a demonstration is cut to it (the odd number below its length):
    the report says what was used, not what was asked."""
    _, demos, _ = v_fit
    P = demos.positions  # 120 samples each
    report = lambda **kw: TrajectoryModel(4, random_state=0, **kw).fit(P, demos.dt).fit_report_.velocities  # noqa: E731
    assert report(velocity_window=201) == "savgol(window=119)"
    assert report(velocity_window=11) == "savgol(window=11)"
    assert report() == "savgol(window=auto: 13)"
    short = TrajectoryModel(4, random_state=0).fit([P[0], P[1][:60]], demos.dt)
    assert short.fit_report_.velocities == "savgol(window=auto: 7-13)"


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
    does not import hmmlearn and scikit-learn (most of a worker's start-up, docs/performance.md);
    score() then builds the same HMM."""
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


# -- hyper-parameters: the table of hmmr_bullet.core.params -------------------------------
def test_the_signature_is_the_table():
    import inspect

    from hmmr_bullet.core.model import HYPER_PARAMETERS
    from hmmr_bullet.core.params import MODEL_PARAMS
    sig = inspect.signature(TrajectoryModel.__init__).parameters
    assert list(sig)[1:] == [p.name for p in MODEL_PARAMS] == list(HYPER_PARAMETERS)
    assert {n: sig[n].default for n in HYPER_PARAMETERS} == {p.name: p.default for p in MODEL_PARAMS}
    assert TrajectoryModel().get_params() == {p.name: p.default for p in MODEL_PARAMS}


def test_the_docstring_lists_the_table():
    from hmmr_bullet.core.params import MODEL_PARAMS, numpydoc
    doc = TrajectoryModel.__doc__
    pad = " " * (doc.index("Parameters") - doc.rfind("\n", 0, doc.index("Parameters")) - 1)  # 4, or 0 on 3.13
    assert f"Parameters\n{pad}----------\n" + numpydoc(MODEL_PARAMS, indent=len(pad)) + f"\n{pad}Attributes" in doc
    assert "rendered from" not in doc  # the placeholder was replaced


def test_get_and_set_params_as_in_scikit_learn():
    from sklearn.base import clone
    m = TrajectoryModel(4, tol=0.5, random_state=np.int64(3))
    assert m.get_params(deep=True) == m.get_params(deep=False)
    assert m.get_params()["tol"] == 0.5 and type(m.get_params()["random_state"]) is np.int64  # as given
    assert m.set_params(n_states=6, phase_weight=2.0) is m
    assert (m.n_states, m.phase_weight, m.tol) == (6, 2.0, 0.5)
    assert m.set_params() is m
    c = clone(m)
    assert c is not m and c.get_params() == m.get_params()
    assert repr(m) == f"TrajectoryModel(n_states=6, tol=0.5, phase_weight=2.0, random_state={np.int64(3)!r})"
    assert repr(TrajectoryModel()) == "TrajectoryModel()"


def test_set_params_refuses_an_unknown_name_and_sets_nothing():
    from hmmr_bullet import ModelError
    m = TrajectoryModel(4)
    with pytest.raises(ModelError, match=r"^unknown parameter 'n_state' of TrajectoryModel \(known: n_states, "):
        m.set_params(n_states=5, n_state=6)
    with pytest.raises(ValueError, match="unknown parameter 'n_states__x'"):  # scikit-learn's class, too
        m.set_params(n_states__x=1)
    assert m.n_states == 4


def test_set_params_changes_the_next_fit(v_fit):
    _, demos, _ = v_fit
    m = TrajectoryModel(10, random_state=0).set_params(n_states=3, n_iter=2)
    r = m.fit(demos.positions, dt=demos.dt, velocities=demos.velocities).fit_report_
    assert r.n_states_fitted == 3 and r.max_iter == 2 and r.n_iter <= 2


@pytest.mark.parametrize("params, match", [
    ({"n_states": 0}, r"^n_states must be an integer in \[1, 500\], got 0$"),
    ({"n_states": True}, r"^n_states must be an integer"),
    ({"n_iter": 0}, r"^n_iter must be an integer in \[1, 10000\], got 0$"),
    ({"n_init": 0}, r"^n_init must be an integer in \[1, 100\], got 0$"),
    ({"n_init": 2.0}, r"^n_init must be an integer in \[1, 100\], got 2.0$"),
    ({"tol": 0.0}, r"^tol must be a number in \(0, 1e\+06\], got 0.0$"),
    ({"covars_prior": -1e-3}, r"^covars_prior must be a number in \(0, 1000\], got -0.001$"),
    ({"prune_threshold": 1.5}, r"^prune_threshold must be a number in \[0, 1\], got 1.5$"),
    ({"phase_weight": float("nan")}, r"^phase_weight must be a number in \[0, 1000\], got nan$"),
    ({"velocity_window": 1000}, r"^velocity_window must be an integer in \[0, 201\], got 1000$"),
    ({"random_state": -1}, r"^random_state must be None or an integer in \[0, 4294967295\], got -1$"),
    ({"random_state": 1.0}, r"^random_state must be None or an integer"),
])
def test_fit_checks_every_hyper_parameter(v_fit, params, match):
    from hmmr_bullet import ModelError
    _, demos, _ = v_fit
    with pytest.raises(ModelError, match=match):
        TrajectoryModel(**{"n_states": 4, **params}).fit(demos.positions, dt=demos.dt, velocities=demos.velocities)


def test_one_state_is_one_gaussian(v_fit):
    """n_states >= 1 (core/params.py says why): a one-state model fits and every method
    reproduces the same path from it."""
    _, demos, _ = v_fit
    m = TrajectoryModel(1, random_state=0).fit(demos.positions, dt=demos.dt, velocities=demos.velocities)
    assert m.n_states_ == 1 and m.transmat_.shape == (1, 1)
    start = demos.positions[0][0]
    paths = [m.reproduce(start, method=k, n_steps=30).x for k in ("gmm", "calinon", "hmmr", "bcf")]
    assert np.abs(paths[0][0, -1] - start).max() > 0.1  # it moves
    for x in paths[1:]:
        np.testing.assert_array_equal(x, paths[0])


# -- EM restarts (n_init) -----------------------------------------------------------------
def _fit_v(demos, **params):
    return TrajectoryModel(10, random_state=0, **params).fit(demos.positions, dt=demos.dt,
                                                             velocities=demos.velocities, labels=demos.labels)


def test_restarts_keep_the_best_log_likelihood_and_list_every_one(v_fit):
    _, demos, one = v_fit
    m = _fit_v(demos, n_init=4)
    r = m.fit_report_
    assert len(r.restarts) == 4 and None not in r.restarts
    assert len(set(r.restarts)) == 4  # each run starts from its own initialisation
    assert r.best_restart == int(np.argmax(r.restarts)) and r.log_likelihood == max(r.restarts)
    # the first run is the fit without restarts, bit for bit
    assert r.restarts[0] == one.fit_report_.log_likelihood and one.fit_report_.restarts == [r.restarts[0]]
    # the kept model is the one the report describes
    X = np.vstack(demos.features)
    assert m.score(X, lengths=[len(x) for x in demos.positions]) / len(X) == pytest.approx(r.log_likelihood,
                                                                                          rel=1e-9)


def test_restarts_are_reproducible_and_seeded_from_random_state(v_fit):
    _, demos, _ = v_fit
    a, b = _fit_v(demos, n_init=3), _fit_v(demos, n_init=3)
    assert a.fit_report_.restarts == b.fit_report_.restarts
    np.testing.assert_array_equal(a.means_, b.means_)
    np.testing.assert_array_equal(a.transmat_, b.transmat_)
    # a prefix of the runs is the same runs: restart r's seed does not depend on n_init
    assert _fit_v(demos, n_init=2).fit_report_.restarts == a.fit_report_.restarts[:2]
    other = TrajectoryModel(10, random_state=1, n_init=3).fit(demos.positions, dt=demos.dt,
                                                               velocities=demos.velocities)
    assert not set(other.fit_report_.restarts) & set(a.fit_report_.restarts)


def test_a_failed_restart_is_skipped_and_listed_as_none(v_fit, monkeypatch):
    from hmmr_bullet import ModelError
    from hmmr_bullet.core import em

    _, demos, one = v_fit
    seeds = em.restart_seeds(0, 3)
    real = em.run_em

    def run_em(Z, lengths, init, *, random_state, **kw):
        if random_state != seeds[1]:
            raise ModelError(f"HMM fit failed (seed {random_state})")
        return real(Z, lengths, init, random_state=random_state, **kw)

    monkeypatch.setattr(em, "run_em", run_em)  # what one EM run calls
    r = _fit_v(demos, n_init=3).fit_report_
    assert r.restarts[0] is None and r.restarts[2] is None and r.best_restart == 1
    assert r.log_likelihood == r.restarts[1] != one.fit_report_.log_likelihood
    # when every run fails, the first failure is the error
    with pytest.raises(ModelError, match=rf"^HMM fit failed \(seed {seeds[0]}\)$"):
        _fit_v(demos, n_init=1)


def test_a_model_saved_before_restarts_loads_as_one_run(v_fit, tmp_path):
    import json

    _, demos, m = v_fit
    m.save(tmp_path / "m.npz")
    with np.load(tmp_path / "m.npz", allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    meta = json.loads(arrays.pop("metadata").item())
    del meta["params"]["n_init"]
    meta["fit_report"] = {k: v for k, v in meta["fit_report"].items() if k not in ("restarts", "best_restart")}
    np.savez(tmp_path / "old.npz", metadata=np.array(json.dumps(meta)), **arrays)
    old = TrajectoryModel.load(tmp_path / "old.npz")
    assert old.n_init == 1 and old.fit_report_.restarts == [] and old.fit_report_.best_restart == 0
    np.testing.assert_array_equal(old.reproduce(demos.positions[0][0], n_steps=20).x,
                                  m.reproduce(demos.positions[0][0], n_steps=20).x)
    loaded = TrajectoryModel.load(tmp_path / "m.npz")  # a new file keeps its runs
    assert loaded.fit_report_.restarts == m.fit_report_.restarts and loaded.n_init == m.n_init


def test_the_fit_time_is_the_fits_not_the_import_of_its_libraries(monkeypatch):
    """M4 times the EM and its initialisation: the libraries a fit runs on (hmmlearn and
    scikit-learn, over a second to import in a fresh process) load before the fit's clock
    starts. Checked by the order of the two calls, not by a duration."""
    from hmmr_bullet.core import model as model_module

    events, clock = [], model_module.time.perf_counter
    monkeypatch.setattr(model_module, "load_fit_libraries", lambda: events.append("load"))
    timed = types.SimpleNamespace(perf_counter=lambda: events.append("clock") or clock())
    monkeypatch.setattr(model_module, "time", timed)  # the module's clock only
    t = np.linspace(0, 1, 60)
    x = np.concatenate([np.sin(3 * t) for _ in range(3)])[:, None]
    TrajectoryModel(4, random_state=0).fit(x, dt=t[1] - t[0], lengths=[60] * 3)
    assert events[:2] == ["load", "clock"] and events.count("load") == 1


def test_an_unfitted_model_has_no_fitted_attributes_as_scikit_learn_s(tmp_path):
    """Not fitted is a ModelError and an AttributeError: hasattr() is False, as for a
    scikit-learn estimator, and each method says to fit first."""
    from hmmr_bullet import NotFittedError

    m = TrajectoryModel()
    assert not hasattr(m, "n_states_") and not hasattr(m, "means_")
    for call in (lambda: m.score(np.zeros((3, 4))), lambda: m.reproduce([0.0, 0.0]), lambda: m.policy(),
                 lambda: m.state_distance([0.0, 0.0]), lambda: m.save(tmp_path / "m.npz")):
        with pytest.raises(NotFittedError, match="not fitted yet; call fit"):
            call()


def test_score_predict_and_state_distance_refuse_what_they_would_misread(v_fit):
    """Positions where [x, xdot] is due, a transposed array, NaN, lengths that do not add
    up: each is one line (a transposed array was read as other points, NaN gave NaN)."""
    _, d, m = v_fit
    X = np.vstack([np.hstack([p, v]) for p, v in zip(d.positions, d.velocities)])
    lengths = [len(p) for p in d.positions]
    for call in (m.score, m.predict):
        for bad, match in ((np.vstack(d.positions), r": expected shape \(n_samples, 4\), got \(960, 2\)$"),
                           (X.T, r": expected shape \(n_samples, 4\), got \(4, 960\)$"),
                           (X[:0], r": expected shape \(n_samples, 4\), got \(0, 4\)$"),
                           (np.where(np.arange(len(X))[:, None] == 3, np.nan, X), " contain NaN or inf$")):
            with pytest.raises(DataError, match=r"^X \(\[x, xdot\] samples\)" + match):
                call(bad)
        with pytest.raises(DataError, match="lengths sum to 10, but there are 960 samples"):
            call(X, [5, 5])
    assert np.isfinite(m.score(X, lengths)) and m.predict(X, lengths).shape == (len(X),)
    pts = np.array([[2.0, 1.0], [0.0, 0.0], [5.0, 5.0]])
    np.testing.assert_array_equal(m.state_distance(pts[0]), m.state_distance(pts)[:1])
    with pytest.raises(DataError, match=r"^positions: expected shape \(2,\) or \(N, 2\), got \(2, 3\)"):
        m.state_distance(pts.T)
    with pytest.raises(DataError, match="^positions contain NaN or inf"):
        m.state_distance([np.nan, 1.0])


def test_save_refuses_a_file_load_would_refuse(v_fit, tmp_path):
    """A type name set by hand for a model of two types: the file is not written."""
    import copy

    _, _, m = v_fit
    m = copy.deepcopy(m)
    m.type_names_ = ("a",)
    with pytest.raises(ModelError, match=r"m\.npz: not saved, it would not load: metadata 'type_names': "
                                         r"expected 2 names"):
        m.save(tmp_path / "m.npz")
    assert not (tmp_path / "m.npz").exists()
    m.type_names_ = ("a", "b")
    assert TrajectoryModel.load(m.save(tmp_path / "m.npz")).type_names_ == ("a", "b")


def test_what_the_fitted_model_is_asked_is_bounded_and_checked(fitted):
    """score, predict and state_distance took 1e300 (hmmlearn overflowed to -inf, the states were
    picked by rounding); regression() took NaN and kp_min > kp_max; a fit on no coordinates was
    numpy's error from inside."""
    sc, d, model = fitted("v_shape")
    X = np.hstack([d.positions[0], d.velocities[0]])
    for call in (lambda: model.score(X + 1e300), lambda: model.predict(X * 1e200)):
        with pytest.raises(DataError, match=r"^X \(\[x, xdot\] samples\): .* in sample 0, column 0; at most 1e\+06 "):
            call()
    with pytest.raises(DataError, match=r"^positions: 1e\+300 in sample 0, column 0; at most 1e\+06"):
        model.state_distance(np.array([1e300, 0.0]))
    fast = X.copy()
    fast[0, 2] = 2e12  # a velocity past what a bounded coordinate and time step give
    with pytest.raises(DataError, match=r"column 2; at most 1e\+12"):
        model.score(fast)
    assert np.isfinite(model.score(X))
    for bounds, words in (((float("nan"), 1.0), "kp_min must be a number in"), ((100.0, 1.0), "kp_min = 100.0 exceeds"),
                          ((-5.0, -1.0), "kp_min must be a number in")):
        with pytest.raises(ModelError, match=words):
            model.regression(*bounds)
    with pytest.raises(DataError, match=r"^demonstrations: no coordinates \(shape \(T, 0\)\)"):
        TrajectoryModel(n_states=4).fit([np.zeros((120, 0))] * 2, dt=0.01)


def test_a_saved_model_records_the_hyper_parameters_it_was_fitted_with(fitted, tmp_path):
    """set_params after the fit changed what save wrote (the file misdescribed the fit), and a
    bad one made the fitted model unsavable."""
    import copy

    _, _, fitted_model = fitted("v_shape")
    model = copy.deepcopy(fitted_model)
    fitted_with = model.get_params()
    model.set_params(n_states=3, velocity_window=51)
    loaded = TrajectoryModel.load(model.save(tmp_path / "m.npz"))
    assert loaded.get_params() == fitted_with
    model.set_params(n_states=-1)
    assert TrajectoryModel.load(model.save(tmp_path / "m2.npz")).get_params() == fitted_with
