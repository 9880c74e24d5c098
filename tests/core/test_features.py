"""The features a model is fitted on and the scale-aware learning around them (the fit's own
behaviour with them is in test_model.py)."""

import numpy as np
import pytest

from hmmr_bullet.core.features import (SCALE_FLOOR, feature_scale, floor_covariances, held_directions, prepare,
                                       widen_along)
from hmmr_bullet.errors import DataError


def _random_covariances(rng, K, F):
    A = rng.normal(size=(K, F, F))
    return A @ A.transpose(0, 2, 1) + 0.1 * np.eye(F)


def test_the_scale_is_the_std_floored_by_its_block_and_a_held_axis_takes_the_largest():
    spread = np.array([4.0, 0.1, 2.0, 3.0, 0.0, 0.5])  # D = 3: positions, then velocities
    no_held = np.zeros((3, 0))
    np.testing.assert_array_equal(feature_scale(spread, 3, no_held),
                                  [4.0, SCALE_FLOOR * 4.0, 2.0, 3.0, SCALE_FLOOR * 3.0, 0.5])
    held_y = np.array([[0.0], [1.0], [0.0]])
    assert feature_scale(spread, 3, held_y)[1] == 4.0
    assert feature_scale(np.zeros(4), 2, np.zeros((2, 0))).tolist() == [1.0] * 4  # nothing moves


def test_floors_widen_only_the_narrow_axes_and_leave_the_rest_bit_for_bit():
    rng = np.random.default_rng(0)
    C = _random_covariances(rng, 3, 4)
    floor = np.full(4, np.diagonal(C, axis1=1, axis2=2).min() / 2)
    assert floor_covariances(C, floor) is C  # already wide enough: the same array
    floor[2] = 50.0
    out = floor_covariances(C, floor)
    np.testing.assert_array_equal(np.delete(out.reshape(3, -1), 2 * 4 + 2, axis=1),
                                  np.delete(C.reshape(3, -1), 2 * 4 + 2, axis=1))
    assert np.all(out[:, 2, 2] == 50.0)


def test_widening_along_a_direction_gives_at_least_the_spread_there_in_data_units():
    rng = np.random.default_rng(1)
    D = 3
    C = _random_covariances(rng, 4, 2 * D) * 1e-3
    std = np.array([2.0, 0.5, 1.0, 1.0, 1.0, 1.0])
    u = np.array([[1.0], [1.0], [0.0]]) / np.sqrt(2.0)
    out = widen_along(C, u, 0.7, std)
    s = std[:D]
    for c in out:
        cx = c[:D, :D] * np.outer(s, s)
        assert u[:, 0] @ cx @ u[:, 0] == pytest.approx(0.7**2)
        assert np.all(np.linalg.eigvalsh(c) > 0)
    np.testing.assert_array_equal(out[:, D:, :], C[:, D:, :])  # velocities untouched


def test_a_planar_task_in_3d_has_its_normal_held():
    rng = np.random.default_rng(2)
    t = np.linspace(0, 1, 60)[:, None]
    demos = [np.hstack([t * 3 + rng.normal(0, 0.01, (60, 1)), np.sin(3 * t) + k, np.full((60, 1), 0.2 * k)])
             for k in range(3)]  # each recording at its own height: z is offset, never moved along
    U, top = held_directions(prepare(demos, 0.01, None, None, None, 0))
    assert U.shape == (3, 1) and abs(U[2, 0]) > 0.999 and U[2, 0] > 0
    assert top > 0
    with pytest.raises(DataError, match="do not move"):
        held_directions(prepare([np.ones((30, 2))] * 2, 0.01, None, None, None, 0))
