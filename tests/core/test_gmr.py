"""Gaussian conditioning and GMR against closed forms and against gmr (a peer check)."""

import numpy as np
import pytest
from gmr import GMM

from hmmr_bullet import GMR, gaussian_condition


def _random_spd(rng, n):
    a = rng.normal(size=(n, n))
    return a @ a.T + n * np.eye(n) * 0.1


def test_conditioning_equals_closed_form_2x2_blocks():
    rng = np.random.default_rng(0)
    mean = rng.normal(size=4)
    cov = _random_spd(rng, 4)
    x = rng.normal(size=2)
    mu, S = gaussian_condition(mean, cov, [0, 1], x)
    Sxx, Svx, Svv = cov[:2, :2], cov[2:, :2], cov[2:, 2:]
    np.testing.assert_allclose(mu, mean[2:] + Svx @ np.linalg.inv(Sxx) @ (x - mean[:2]), rtol=1e-12)
    np.testing.assert_allclose(S, Svv - Svx @ np.linalg.inv(Sxx) @ Svx.T, rtol=1e-12)


@pytest.mark.parametrize("D", [2, 3])
def test_gmr_velocity_equals_gmr_package_predict(D):
    rng = np.random.default_rng(D)
    K = 5
    means = rng.normal(size=(K, 2 * D)) * 2
    covs = np.stack([_random_spd(rng, 2 * D) for _ in range(K)])
    w = rng.dirichlet(np.ones(K))
    x = rng.normal(size=(50, D)) * 2
    g = GMR.from_params(means, covs)
    log_h = np.log(w) + g.log_density(x)
    h = np.exp(log_h - log_h.max(1, keepdims=True))
    h /= h.sum(1, keepdims=True)
    v_hat, _ = g.predict(x, h)
    peer = GMM(n_components=K, priors=w, means=means, covariances=covs).predict(np.arange(D), x)
    np.testing.assert_allclose(v_hat, peer, rtol=1e-9, atol=1e-9)
    # and the desired position given a velocity equals conditioning on the velocity block
    # with the same activations h
    v = rng.normal(size=(50, D))
    _, x_hat = g.predict(x, h, velocity=v)
    ref = np.array([sum(h[n, k] * gaussian_condition(means[k], covs[k], np.arange(D, 2 * D), v[n])[0]
                        for k in range(K)) for n in range(50)])
    np.testing.assert_allclose(x_hat, ref, rtol=1e-9, atol=1e-9)


def test_log_density_equals_scipy():
    from scipy.stats import multivariate_normal
    rng = np.random.default_rng(3)
    means = rng.normal(size=(3, 4))
    covs = np.stack([_random_spd(rng, 4) for _ in range(3)])
    x = rng.normal(size=(7, 2))
    got = GMR.from_params(means, covs).log_density(x)
    want = np.stack([multivariate_normal(means[k, :2], covs[k, :2, :2]).logpdf(x) for k in range(3)], axis=1)
    np.testing.assert_allclose(got, want, rtol=1e-10)


def test_adaptive_gain_is_stiff_where_demonstrations_agree():
    # state 0 is narrow along x, wide along y: its stiffness along x must be kp_max, along y lower
    means = np.zeros((2, 4))
    covs = np.stack([np.diag([0.01, 1.0, 1.0, 1.0]), np.diag([1.0, 1.0, 1.0, 1.0])])
    W = GMR.from_params(means, covs, kp_min=50, kp_max=200).W
    assert W[0, 0, 0] == pytest.approx(200, rel=1e-3)
    assert W[1, 0, 0] == pytest.approx(50, rel=1e-3)
    assert W[0, 1, 1] < W[0, 0, 0]
    np.testing.assert_allclose(W, W.transpose(0, 2, 1), atol=1e-12)
