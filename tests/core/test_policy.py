"""The step-wise policy: fed its own output it is the rollout; a measured position moves it."""

import numpy as np
import pytest

from hmmr_bullet import METHODS, DataError, ModelError
from hmmr_bullet.core.policy import Policy


def closed_on_itself(policy, x0, n_steps):
    """Feed the policy its own output for ``n_steps`` positions: (positions, velocities)."""
    policy.reset(x0)
    x, xs, vs = np.asarray(x0, float), [np.asarray(x0, float)], [np.zeros(len(x0))]
    for _ in range(n_steps - 1):
        x, v = policy.step(x)
        xs.append(x)
        vs.append(v)
    return np.array(xs), np.array(vs)


@pytest.mark.parametrize("engine", ("compiled", "numpy"))
@pytest.mark.parametrize("method", METHODS)
def test_fed_its_own_output_it_is_the_rollout(fitted, method, engine):
    sc, _, model = fitted("s_shape", 0)
    for start in sc.starts:
        r = model.reproduce(start.point, method=method, engine=engine, n_steps=120, tau=sc.tau)
        p = model.policy(method, tau=sc.tau, engine=engine)
        xs, vs = closed_on_itself(p, start.point, 120)
        scale = np.abs(r.x).max()
        np.testing.assert_allclose(xs, r.x[0], rtol=0, atol=1e-12 * scale, err_msg=f"{method} {start.name}")
        np.testing.assert_allclose(vs, r.xdot[0], rtol=0, atol=1e-12 * np.abs(r.xdot).max())
        np.testing.assert_allclose(p.h, r.h[0, -2], rtol=0, atol=1e-12)  # the weights of its last step
        assert p.fallback_steps == r.fallback_steps[0] and p.bound_steps == r.bound_steps[0]
        # and the other engine, to the engines' agreement
        other = model.reproduce(start.point, method=method, n_steps=120, tau=sc.tau,
                                engine="numpy" if engine == "compiled" else "compiled")
        np.testing.assert_allclose(xs, other.x[0], rtol=1e-9, atol=1e-9 * scale)


def test_the_type_it_follows_and_its_weights(fitted):
    sc, _, model = fitted("v_shape", 0)
    p = model.policy("hmmr", tau=sc.tau)
    assert p.type_ is None and p.h is None  # before the first step
    for point, want in (([1.6, 1.0], 0), ([2.4, 1.0], 1)):
        p.reset(point)
        x = np.asarray(point, float)
        for _ in range(40):
            x, _ = p.step(x)
        np.testing.assert_allclose(p.h.sum(), 1.0)
        followed = int(np.argmax(p.h @ model.state_types_))
        assert followed == want and p.type_ in (want, sc.types[want].name)


def test_a_measurement_moves_it_from_where_the_arm_is(fitted):
    # the policy continues from the measured position, not from where it predicted the arm
    sc, _, model = fitted("s_shape", 0)
    p = model.policy("hmmr", tau=sc.tau).reset(sc.starts[0].point)
    x, _ = p.step(sc.starts[0].point)
    pushed = x + 0.5
    x_next, v = p.step(pushed)
    np.testing.assert_allclose(x_next, pushed + sc.tau * v, rtol=0, atol=1e-12)


def test_bad_measurements_and_calls_are_one_line_errors(fitted):
    sc, _, model = fitted("s_shape", 0)
    D = model.n_dim_
    p = model.policy("hmmr", tau=sc.tau)
    with pytest.raises(ModelError, match=r"call reset\(x0\) before step\(\)"):
        p.step(np.zeros(D))
    p.reset(sc.starts[0].point)
    with pytest.raises(ValueError, match=rf"measured position: expected shape \({D},\), got \({D + 1},\)"):
        p.step(np.zeros(D + 1))
    with pytest.raises(ValueError, match="measured position contains NaN or inf"):
        p.step(np.full(D, np.nan))
    for dt in (0.0, 1e-7, 1.5):  # the bounds of every time step (limits.py)
        with pytest.raises(DataError, match=rf"dt must be a time step in \[1e-06, 1\] s, got {dt}"):
            p.step(np.zeros(D), dt=dt)
    with pytest.raises(ModelError, match=r"dt = 0.5 is too long for K\^P up to"):
        p.step(np.zeros(D), dt=0.5)
    with pytest.raises(ModelError, match="a policy runs one step per call: it takes no n_steps"):
        model.policy("hmmr", n_steps=3)
    with pytest.raises(ModelError, match="unknown method 'nope'"):
        model.policy("nope")
    with pytest.raises(DataError, match="reset: expected one start point"):
        p.reset(np.zeros((2, D)))
    # a reading beyond every coordinate's bound is refused as reset's start is; it ran on, and
    # its weights, forgotten nowhere, sent the rest of the run to the other type
    with pytest.raises(DataError, match=r"^measured position: coordinates up to 1e\+300; at most 1e\+06$"):
        p.step(np.full(D, 1e300))
    with pytest.raises(DataError, match="measured position contains NaN or inf"):
        p.step(np.array([np.nan] + [1e300] * (D - 1)))
    p.reset(sc.starts[0].point).step(np.full(D, 9e5))  # each coordinate in its bound, however far the point
    for dt, message in ((np.array(0.01), r"got array\(0.01\) \(a ndarray; give float\(dt\)\)"),
                        (np.complex128(0.01), r"got .*\(a complex128\)"), ("0.01", r"got '0.01' \(a str\)")):
        with pytest.raises(DataError, match=r"^dt must be a number of seconds, " + message):
            p.step(np.zeros(D), dt=dt)
    assert np.all(np.isfinite(p.step(np.zeros(D), dt=np.float32(0.01))[0]))  # numpy's numbers are numbers
    for option in ("threads", "record_h", "foo"):  # a batch's options, or none
        with pytest.raises(ModelError, match=rf"^unknown policy option '{option}' \(known: tau, gain, kp,"):
            model.policy("hmmr", **{option: 1})
    with pytest.raises(ModelError, match=r"^unknown method \['hmmr'\] \(known: gmm,"):
        model.policy(["hmmr"])


def test_a_measurement_far_from_the_data_stays_bounded(fitted):
    sc, _, model = fitted("s_shape", 0)
    p = Policy(model, "calinon", tau=sc.tau).reset(sc.starts[0].point)
    far = model.bounds_[1] + 100 * np.ptp(model.bounds_, axis=0)
    x, v = p.step(far)
    assert np.all(np.isfinite(x)) and np.linalg.norm(x - far) >= 0
    dist = lambda y: np.linalg.norm(np.maximum(0, y - model.bounds_[1]))  # noqa: E731
    for _ in range(20):
        x_next, v = p.step(x)
        assert dist(x_next) <= dist(x) + 1e-9  # a step never takes it farther from the data
        x = x_next


def test_a_refit_of_its_model_leaves_a_policy_as_it_was(fitted):
    """The policy's controller is of the model when the policy was made: a refit of that
    model on other data (here 3-D) must not change what the policy reads (its dimension, its
    states' types), so its steps are those of the model it was made from."""
    import copy

    sc, _, fitted_model = fitted("v_shape", 0)
    model = copy.deepcopy(fitted_model)
    x0 = sc.starts[1].point
    before = model.policy("hmmr")
    before.reset(x0)
    want = [before.step(before.step(x0)[0])[0]]
    policy = model.policy("hmmr")
    _, d3, _ = fitted("s_shape", 0)
    model.fit(d3.positions, dt=d3.dt, velocities=d3.velocities, labels=d3.labels)
    assert model.n_dim_ == 3 and policy.model.n_dim_ == 2
    policy.reset(x0)
    got = [policy.step(policy.step(x0)[0])[0]]
    np.testing.assert_array_equal(got, want)
    assert policy.type_ == before.type_


def _steps(policy, x, n):
    """``n`` steps fed their own output: the positions, then the counters and the weights."""
    xs = []
    for _ in range(n):
        x, _ = policy.step(x)
        xs.append(x)
    return np.array(xs), policy.fallback_steps, policy.bound_steps, policy.h


def _mid_run(fitted, engine, case):
    """A policy mid-run, and where it is. ``"memory"``: hmmr on the fitted model, 45 steps
    from the unbiased start, at the crossing, where the forward variable decides the branch (from
    a uniform one the next 40 steps go up to 2.5 units elsewhere); ``"counters"``: a model
    whose transitions allow no state, so that every step falls back and the counters carry
    something."""
    import copy

    sc, _, model = fitted("s_shape", 0)
    if case == "counters":
        model = copy.deepcopy(model)
        model.transmat_ = np.zeros_like(model.transmat_)
    x = sc.starts[0].point
    p = model.policy("hmmr", tau=sc.tau, engine=engine).reset(x)
    for _ in range(45 if case == "memory" else 15):
        x, _ = p.step(x)
    assert (p.fallback_steps > 0) == (case == "counters")
    return p, x


@pytest.mark.parametrize("case", ("memory", "counters"))
@pytest.mark.parametrize("engine", ("compiled", "numpy"))
def test_a_pickled_or_deep_copied_policy_goes_on_where_it_was(fitted, engine, case):
    """A policy pickled or deep-copied mid-run carries its memory (the forward variable, the
    weights, the velocity, the counters): the copy's next steps, counters and weights are the
    original's, bit for bit."""
    import copy
    import pickle

    p, x = _mid_run(fitted, engine, case)
    copies = (pickle.loads(pickle.dumps(p)), copy.deepcopy(p))
    want = _steps(p, x, 40)
    for q in copies:
        got = _steps(q, x, 40)
        np.testing.assert_array_equal(got[0], want[0])
        assert got[1:3] == want[1:3]
        np.testing.assert_array_equal(got[3], want[3])


def test_a_compiled_policy_unpickled_in_another_process_goes_on(fitted, tmp_path, fresh_python):
    """Sent to a fresh interpreter, the compiled tick finds its machine code there and takes the
    steps the original takes."""
    import pickle

    p, x = _mid_run(fitted, "compiled", "memory")
    (tmp_path / "policy.pkl").write_bytes(pickle.dumps(p))
    np.save(tmp_path / "x.npy", x)
    want = _steps(p, x, 40)
    out = fresh_python(f"""
import pickle, numpy as np
p = pickle.loads(open({str(tmp_path / "policy.pkl")!r}, "rb").read())
x = np.load({str(tmp_path / "x.npy")!r})
for _ in range(40):
    x, _ = p.step(x)
print(repr(x.tolist()))
print(repr(p.h.tolist()))
""")
    assert out.splitlines() == [repr(want[0][-1].tolist()), repr(want[3].tolist())]
