"""Gaussian Mixture Regression and the PD dynamical system, batched over start points.

One loop serves every method (ALGORITHM.md section 4); a method is only its activation
rule (:mod:`hmmr_bullet.activation`). Per step, for N points and K states:

    v_hat = sum_i h_i [mu_i^v + S_i^{vx} (S_i^x)^-1 (x - mu_i^x)]
    x_hat = sum_i h_i [mu_i^x + S_i^{xv} (S_i^v)^-1 (v_hat - mu_i^v)]
    xddot = (v_hat - xdot) / tau + K^P (x_hat - x)
    xdot += tau xddot;  x += tau xdot            (semi-implicit Euler)

Every per-state matrix is precomputed once (:class:`GMR`); a step is a handful of batched
matmuls over arrays shaped (K, N, D) with no Python loop over states or points.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from threadpoolctl import threadpool_limits

from .activation import RULES
from .errors import DataError, ModelError


def gaussian_condition(mean: np.ndarray, cov: np.ndarray, given: np.ndarray, value: np.ndarray):
    """Condition one Gaussian on ``x[given] = value``: returns the mean and covariance of the rest.

    Closed form: ``mu_o + S_og S_gg^-1 (value - mu_g)`` and ``S_oo - S_og S_gg^-1 S_go``.
    """
    given = np.asarray(given)
    out = np.setdiff1d(np.arange(len(mean)), given)
    S_gg = cov[np.ix_(given, given)]
    S_og = cov[np.ix_(out, given)]
    gain = np.linalg.solve(S_gg, S_og.T).T
    return mean[out] + gain @ (np.asarray(value) - mean[given]), cov[np.ix_(out, out)] - gain @ S_og.T


@dataclass(frozen=True)
class GMR:
    """Per-state matrices of the regression, precomputed from ``means`` (K, 2D) and
    ``covars`` (K, 2D, 2D). Matrices are stored transposed for row-vector batches."""

    mu_x: np.ndarray  # (K, D)
    mu_v: np.ndarray  # (K, D)
    M: np.ndarray  # (K, D, 2D): x @ M[k] = [whitened x | velocity regression part]
    c: np.ndarray  # (K, 1, 2D): offsets for the same
    log_norm: np.ndarray  # (K,) log normalising constant of N(x; mu_x, S_x)
    Ax: np.ndarray  # (K, D, D): v @ Ax[k] = S^{xv} (S^v)^-1 v, transposed
    bx: np.ndarray  # (K, 1, D): mu_x - mu_v @ Ax[k]
    W: np.ndarray  # (K, D, D): adaptive stiffness per state (ALGORITHM.md 4)

    @classmethod
    def from_params(cls, means: np.ndarray, covars: np.ndarray, kp_min: float = 50.0,
                    kp_max: float = 200.0) -> "GMR":
        K, F = means.shape
        D = F // 2
        mu_x, mu_v = means[:, :D], means[:, D:]
        Sx, Sv = covars[:, :D, :D], covars[:, D:, D:]
        Sxv = covars[:, :D, D:]
        try:
            L = np.linalg.cholesky(Sx)
            np.linalg.cholesky(Sv)
        except np.linalg.LinAlgError:
            raise ModelError("a state covariance is not positive definite; refit with a larger covars_prior") from None
        Linv = np.linalg.inv(L)  # whitening: |Linv (x - mu)|^2 is the Mahalanobis distance
        Av = np.linalg.solve(Sx, Sxv).transpose(0, 2, 1)  # S^{vx} S_x^-1, (K, D, D)
        M = np.concatenate([Linv.transpose(0, 2, 1), Av.transpose(0, 2, 1)], axis=2)
        c = np.concatenate([-np.einsum("kd,kde->ke", mu_x, Linv.transpose(0, 2, 1)),
                            mu_v - np.einsum("kd,kde->ke", mu_x, Av.transpose(0, 2, 1))], axis=1)[:, None, :]
        log_norm = -np.log(np.diagonal(L, axis1=1, axis2=2)).sum(1) - 0.5 * D * math.log(2 * math.pi)
        Ax = np.linalg.solve(Sv, Sxv.transpose(0, 2, 1))  # (S^v)^-1 S^{vx} = (S^{xv} S_v^-1)^T
        bx = (mu_x - np.einsum("kd,kde->ke", mu_v, Ax))[:, None, :]
        # Stiff where demonstrations agree, soft where they vary: eigen-pairs of S_x^-1
        # rescaled linearly from [lambda_min, lambda_max] over all states to [kp_min, kp_max].
        lam, V = np.linalg.eigh(np.linalg.inv(Sx + 1e-6 * np.eye(D)))
        span = lam.max() - lam.min()
        k = kp_min + (kp_max - kp_min) * ((lam - lam.min()) / span if span > 0 else np.ones_like(lam))
        W = np.einsum("kij,kj,klj->kil", V, k, V)
        return cls(mu_x, mu_v, M, c, log_norm, Ax, bx, W)

    @property
    def n_dim(self) -> int:
        return self.mu_x.shape[1]

    def whitened_and_velocity(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """For ``x`` (N, D): log N_i(x) as (N, K) and each state's velocity estimate (K, N, D)."""
        D = self.n_dim
        y = np.matmul(x, self.M) + self.c  # (K, N, 2D)
        log_n = self.log_norm - 0.5 * np.square(y[..., :D]).sum(-1).T
        return log_n, y[..., D:]

    def log_density(self, x: np.ndarray) -> np.ndarray:
        """``log N(x; mu_i^x, S_i^x)`` for ``x`` (N, D): ``(N, K)``."""
        return self.whitened_and_velocity(x)[0]

    def predict(self, x: np.ndarray, h: np.ndarray, velocity: np.ndarray | None = None):
        """GMR: desired velocity ``v_hat`` (N, D) at positions ``x`` with activations ``h``
        (N, K), and desired position ``x_hat`` given ``velocity`` (default: ``v_hat``)."""
        return self.blend(h, self.whitened_and_velocity(x)[1], velocity)

    def blend(self, h: np.ndarray, v_k: np.ndarray, velocity: np.ndarray | None = None):
        """Activation-weighted sums: ``v_hat`` from per-state velocities ``v_k`` (K, N, D),
        then ``x_hat`` conditioned on ``velocity`` (default ``v_hat``)."""
        hT = h.T[:, :, None]
        v_hat = (hT * v_k).sum(0)
        v_in = v_hat if velocity is None else velocity
        x_hat = (hT * (np.matmul(v_in, self.Ax) + self.bx)).sum(0)
        return v_hat, x_hat


@dataclass
class Rollout:
    """A batch of reproductions: ``x`` and ``xdot`` (N, T, D), activations ``h`` (N, T, K),
    ``fallback_steps`` (N,) steps where every weight underflowed and ``gmm`` weights were used."""

    method: str
    tau: float
    x: np.ndarray
    xdot: np.ndarray
    h: np.ndarray
    fallback_steps: np.ndarray

    @property
    def t(self) -> np.ndarray:
        """Time of each step (s), ``(T,)``."""
        return np.arange(self.x.shape[1]) * self.tau


def _gmr_for(model, kp_min: float, kp_max: float) -> GMR:
    cache = getattr(model, "_gmr", None)
    key = (kp_min, kp_max)
    if cache is None or cache[0] != key:
        model._gmr = (key, GMR.from_params(model.means_, model.covars_, kp_min, kp_max))
    return model._gmr[1]


def rollout(model, start: np.ndarray, method: str = "hmmr", n_steps: int = 100, *, tau: float,
            gain: str = "adaptive", kp: float = 100.0, kp_min: float = 50.0, kp_max: float = 200.0,
            position_given: str = "estimated_velocity", bcf_gamma: float = 0.5,
            bcf_threshold: float = 0.01, record_h: bool = True) -> Rollout:
    """Integrate the dynamical system from rest at ``start`` ((D,) or (N, D)) for ``n_steps``.

    ``gain``: ``"adaptive"`` (K^P from the state covariances, in [kp_min, kp_max]) or
    ``"constant"`` (``kp``). ``position_given``: condition the desired position on the
    estimated velocity (this paper) or on the current velocity (Calinon 2010).
    """
    if method not in RULES:
        raise ModelError(f"unknown method '{method}' (known: {', '.join(RULES)})")
    if gain not in ("adaptive", "constant"):
        raise ModelError(f"unknown gain '{gain}' (known: adaptive, constant)")
    if position_given not in ("estimated_velocity", "current_velocity"):
        raise ModelError(f"unknown position_given '{position_given}' (known: estimated_velocity, current_velocity)")
    if int(n_steps) < 1:
        raise DataError(f"n_steps must be >= 1, got {n_steps}")
    x = np.array(start, dtype=float, ndmin=2)
    D = model.n_dim_
    if x.ndim != 2 or x.shape[1] != D:
        raise DataError(f"start points: expected shape ({D},) or (N, {D}), got {np.shape(start)}")
    if not np.all(np.isfinite(x)):
        raise DataError("start points contain NaN or inf")
    gmr = _gmr_for(model, kp_min, kp_max)
    rule = RULES[method](np.log(model.weights_), model.startprob_, model.transmat_,
                         bcf_gamma=bcf_gamma, bcf_threshold=bcf_threshold)
    N, K, T = len(x), len(model.weights_), int(n_steps)
    X = np.empty((N, T, D))
    Xd = np.empty((N, T, D))
    H = np.empty((N, T, K)) if record_h else None
    fallback = np.zeros(N, dtype=int)
    xdot = np.zeros_like(x)
    KP = np.eye(D) * kp
    log_w = rule.log_weights
    current = position_given == "current_velocity"
    log_h = None
    with threadpool_limits(limits=1, user_api="blas"):
        for t in range(T):
            X[:, t] = x
            Xd[:, t] = xdot
            log_n, v_k = gmr.whitened_and_velocity(x)
            a = rule.first(log_n) if log_h is None else rule.step(log_h, log_n)
            m = a.max(axis=1, keepdims=True)
            bad = ~np.isfinite(m[:, 0])
            if bad.any():  # every weight underflowed: use the gmm weights this step, and count it
                a[bad] = log_w + log_n[bad]
                m[bad] = a[bad].max(axis=1, keepdims=True)
                fallback += bad
            e = np.exp(a - m)
            s = e.sum(axis=1, keepdims=True)
            h = e / s
            log_h = a - m - np.log(s)
            if H is not None:
                H[:, t] = h
            v_hat, x_hat = gmr.blend(h, v_k, xdot if current else None)
            if gain == "adaptive":
                KP = np.tensordot(h, gmr.W, axes=1)  # (N, D, D)
                pull = np.matmul(KP, (x_hat - x)[:, :, None])[:, :, 0]
            else:
                pull = (x_hat - x) @ KP.T
            xdot = xdot + tau * ((v_hat - xdot) / tau + pull)
            x = x + tau * xdot
    return Rollout(method, tau, X, Xd, H, fallback)
