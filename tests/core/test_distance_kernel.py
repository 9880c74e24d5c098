"""The compiled DTW and nearest-point distances (hmmr_bullet.core.distance_kernel, through
hmmr_bullet.core.metrics) against their numpy and k-d tree references."""

import numpy as np
import pytest

from hmmr_bullet.core import metrics


@pytest.mark.parametrize("n, m, D, integers", [(1, 1, 2, False), (1, 7, 3, False), (40, 25, 2, False),
                                               (100, 100, 3, False), (30, 30, 1, True), (12, 20, 2, True)])
def test_dtw_matches_the_numpy_version(n, m, D, integers):
    # integer-valued sequences make many equal costs: the ties must be broken the same way,
    # or the path length (the RMS's denominator) differs
    rng = np.random.default_rng(n * 1000 + m)
    a, b = rng.normal(size=(n, D)), rng.normal(size=(m, D))
    if integers:
        a, b = np.round(2 * a), np.round(2 * b)
    ref = metrics.dtw_rms_reference(a, b)
    assert metrics.dtw_rms(a, b) == pytest.approx(ref, rel=1e-12)
    assert metrics.dtw_rms(a, a) == 0.0


def test_dtw_rejects_mismatched_shapes():
    with pytest.raises(ValueError, match=r"dtw_rms: expected \(n, D\) and \(m, D\) arrays, got \(3, 2\) and \(3, 3\)"):
        metrics.dtw_rms(np.zeros((3, 2)), np.zeros((3, 3)))
    with pytest.raises(ValueError, match="dtw_rms"):
        metrics.dtw_rms(np.zeros((0, 2)), np.zeros((3, 2)))


@pytest.mark.parametrize("shape, ordered", [((1, 2), True), ((7, 3), True), ((1000, 3), True), ((400, 2), False),
                                            ((50, 1), True), ((33, 2), True)])
def test_nearest_distance_matches_the_k_d_tree(shape, ordered):
    # an ordered path (a curve: chunks are tight) and a shuffled one (chunks span everything:
    # slower, the same answer); queries near the path, far from it and on its points
    rng = np.random.default_rng(shape[0])
    n, D = shape
    path = np.cumsum(rng.normal(size=(n, D)), axis=0) * 0.1
    if not ordered:
        path = rng.permutation(path)
    x = np.vstack([path + rng.normal(scale=0.05, size=path.shape), rng.normal(scale=10.0, size=(20, D)), path[:5]])
    np.testing.assert_array_equal(metrics.nearest_distance(x, path), metrics.nearest_distance_reference(x, path))
    assert metrics.nearest_distance(path[:5], path).max() == 0.0
    trajectories = x[:10].reshape(2, 5, D)  # (N, T, D) in, (N, T) out
    assert metrics.nearest_distance(trajectories, path).shape == (2, 5)


def test_nearest_distance_rejects_mismatched_dimensions():
    with pytest.raises(ValueError, match=r"nearest_distance: expected \(\.\.\., D\) points and an \(M, D\) path"):
        metrics.nearest_distance(np.zeros((4, 2)), np.zeros((5, 3)))
