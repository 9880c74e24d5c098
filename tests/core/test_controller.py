"""A rollout's controller: its settings from the model and the options, the bound, and the
longest stable time step."""

import numpy as np
import pytest

from hmmr_bullet.core.controller import (BOUND_GROWTH, REGRESSION_RADIUS, STABILITY_LIMIT, bound, make_controller,
                                         max_time_step)
from hmmr_bullet.core.rollout import rollout
from hmmr_bullet.errors import ModelError


def test_the_controller_holds_the_options_and_the_shifted_bound(fitted):
    _, _, model = fitted("v_shape", 0)
    o, ctl, acc = make_controller(model, "calinon", n_steps=5, tau=0.01, gain="constant", kp=30.0,
                                  position_given="current_velocity")
    assert acc is None and o.kp == 30.0 and ctl.rule.name == "calinon"
    assert ctl.tau == 0.01 and ctl.current and ctl.radius == REGRESSION_RADIUS
    np.testing.assert_array_equal(ctl.KP, 30.0 * np.eye(model.n_dim_))
    lo, hi = bound(model)
    np.testing.assert_array_equal(ctl.box[0], lo - ctl.gmr.origin)
    np.testing.assert_array_equal(ctl.box[1], hi - ctl.gmr.origin)
    _, adaptive, _ = make_controller(model, "hmmr", n_steps=5, tau=0.01)
    assert adaptive.KP is None and not adaptive.current


def test_the_bound_grows_the_demonstrations_box_by_its_largest_side(fitted):
    _, _, model = fitted("v_shape", 0)
    lo, hi = model.bounds_
    grow = BOUND_GROWTH * np.ptp(model.bounds_, axis=0).max()
    b_lo, b_hi = bound(model)
    np.testing.assert_allclose(b_lo, lo - grow, rtol=0, atol=1e-12)
    np.testing.assert_allclose(b_hi, hi + grow, rtol=0, atol=1e-12)
    assert grow > 0

    class Saved:  # a model saved before it kept its demonstrations' bounds
        bounds_ = None

    assert bound(Saved()) is None


def test_max_time_step_is_the_edge_of_stability(fitted):
    _, _, model = fitted("v_shape", 0)
    kp = 40.0
    edge = max_time_step(kp)
    assert edge**2 * kp == pytest.approx(STABILITY_LIMIT)
    start = model.means_[0, :model.n_dim_]
    run = rollout(model, start, "hmmr", n_steps=3, tau=0.999 * edge, gain="adaptive", kp_min=kp / 4, kp_max=kp)
    assert np.isfinite(run.x).all()
    with pytest.raises(ModelError, match="unstable gains"):
        rollout(model, start, "hmmr", n_steps=3, tau=1.001 * edge, gain="adaptive", kp_min=kp / 4, kp_max=kp)
    with pytest.raises(ModelError, match="unstable gains"):
        make_controller(model, "gmm", n_steps=3, tau=1.001 * edge, gain="constant", kp=kp)


def test_a_rule_is_given_every_option_of_the_rollout(fitted):
    """A rule of one's own may read any rollout option by name (bcf's two were the only ones
    passed): a new option is a row of core/params.py and its RolloutOptions field."""
    import dataclasses

    from hmmr_bullet.core.activation import RULES, Calinon, register
    from hmmr_bullet.core.params import RolloutOptions

    seen = {}

    class Recording(Calinon):
        name = "recording_test"

        def __init__(self, *args, **options):
            seen.update(options)
            super().__init__(*args, **options)

    register(Recording)
    try:
        sc, _, model = fitted("v_shape")
        rollout(model, model.means_[0, :model.n_dim_], "recording_test", n_steps=4, tau=sc.tau, kp_max=150.0,
                engine="numpy")
    finally:
        del RULES["recording_test"]
    assert {f.name for f in dataclasses.fields(RolloutOptions)} | {"state_types", "log_norm"} == set(seen)
    assert (seen["kp_max"], seen["n_steps"], seen["tau"]) == (150.0, 4, sc.tau)
